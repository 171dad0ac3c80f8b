"""The equations of motion: ``derivatives(t, x, u, params, env)`` (pure) and one RK4 ``step``.

(M_RB + M_A)·ν̇ = F_H + F_F + F_P + F_D + F_C (+ contact)      (paper Eq. 4, §3.6)
ṗ_ned = R_nb·v_body,  q̇_nb = ½ q_nb ⊗ (0, ω)                 (kinematics, quaternion: no
                                                                 singularity at θ = ±90°)
State and input layouts: sitl/plant/state.py.

The equations are one compiled kernel (`model.equations_of_motion`, over the force-group kernels
and the packed vehicle and water of :mod:`sitl.plant.packing`), and the RK4 step another
(`model.rk4_kernel`: the arithmetic of `integrators.rk4_step`, tested against it over
`derivatives`; docs/performance.md). `evaluate`, `derivatives`, `step` and `step_with_evaluation`
only pack their arguments, so the forces logged from a step's first RK4 stage are bit for bit
those `evaluate` returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sitl.plant import actuators
from sitl.plant.environment import Environment
from sitl.plant.model import equations_of_motion, rk4_kernel, sensor_path as sensor_path_kernel, specific_force, \
    trajectory_kernel
from sitl.plant.packing import vehicle_kernel_args, water_kernel_args
from sitl.plant.params import VehicleParams

FORCE_GROUPS = ("hydrostatics", "fins", "propeller", "damping", "coriolis", "contact", "total")


@dataclass(frozen=True)
class ForceGroups:
    """Body-frame wrenches [X Y Z K M N] (N, N·m) about the CB, one per paper §3 group."""

    hydrostatics: np.ndarray
    fins: np.ndarray
    propeller: np.ndarray
    damping: np.ndarray
    coriolis: np.ndarray
    contact: np.ndarray
    total: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        return {g: getattr(self, g) for g in FORCE_GROUPS}


@dataclass(frozen=True)
class Evaluation:
    x_dot: np.ndarray        # (13,)
    accel_body: np.ndarray   # ν̇ (6,): u̇ v̇ ẇ ṗ q̇ ṙ in the body frame
    forces: ForceGroups


def _array(a: object) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def _evaluation(x_dot: np.ndarray, tau: np.ndarray) -> Evaluation:
    return Evaluation(x_dot, x_dot[7:13].copy(), ForceGroups(*tau))


def evaluate(t: float, x: np.ndarray, u: np.ndarray, params: VehicleParams, env: Environment) -> Evaluation:
    """Forces, accelerations and state derivative at (t, x) under applied actuators u."""
    return _evaluation(*equations_of_motion(_array(x), _array(u), vehicle_kernel_args(params), water_kernel_args(env)))


def derivatives(t: float, x: np.ndarray, u: np.ndarray, params: VehicleParams, env: Environment) -> np.ndarray:
    """ẋ = f(t, x, u): the pure state derivative (13,) for the integrator."""
    return equations_of_motion(_array(x), _array(u), vehicle_kernel_args(params), water_kernel_args(env))[0]


def specific_force_body(x: np.ndarray, x_dot: np.ndarray, env: Environment) -> np.ndarray:
    """What an ideal accelerometer at the CB reads (m/s², body FRD): the inertial acceleration of
    the CB minus gravity, ``v̇ + ω × v − R_nbᵀ g``; ≈ (0, 0, −g) at rest."""
    return specific_force(_array(x), _array(x_dot), float(env.g_m_s2))


def sensor_path(x: np.ndarray, u: np.ndarray, params: VehicleParams, env: Environment) -> tuple[np.ndarray, np.ndarray]:
    """(ẋ (13,), specific force (3,) m/s² body FRD) at (x, u) in one compiled call: the SITL
    loop's sensor path, bit for bit :func:`derivatives` then :func:`specific_force_body`."""
    return sensor_path_kernel(_array(x), _array(u), vehicle_kernel_args(params), water_kernel_args(env),
                              float(env.g_m_s2))


def step_with_evaluation(t: float, x: np.ndarray, u: np.ndarray, h: float, params: VehicleParams,
                         env: Environment) -> tuple[np.ndarray, Evaluation]:
    """:func:`step`, plus the `Evaluation` at (t, x, u) its first RK4 stage computed (equal to
    ``evaluate(t, x, u, params, env)`` bit for bit): the SITL loop logs it without re-evaluating."""
    x_next, k1, tau1 = rk4_kernel(_array(x), _array(u), float(h), vehicle_kernel_args(params), water_kernel_args(env))
    return x_next, _evaluation(k1, tau1)


def step(t: float, x: np.ndarray, u: np.ndarray, h: float, params: VehicleParams, env: Environment) -> np.ndarray:
    """One physics step: RK4 over h with u held (zero-order hold), then renormalise q_nb.

    Both the SITL loop and ``auv-sitl resim`` advance the state with exactly this kernel
    (the loop through :func:`step_with_evaluation`)."""
    return rk4_kernel(_array(x), _array(u), float(h), vehicle_kernel_args(params), water_kernel_args(env))[0]


@dataclass(frozen=True)
class Trajectory:
    """Records k = 0..n−1 of an open-loop run (`trajectory`): the state x_k at the start of step
    k, the u_k applied over it, and the first RK4 stage at (x_k, u_k) the log needs."""

    x: np.ndarray            # (n, 13)
    u_applied: np.ndarray    # (n, 5)
    x_dot: np.ndarray        # (n, 13): f(x_k, u_k)
    tau: np.ndarray          # (n, 7, 6): the wrenches of FORCE_GROUPS at (x_k, u_k)
    diverged: bool           # the run stopped because x_n would not be finite

    def evaluation(self, k: int) -> Evaluation:
        """Record k's `Evaluation`, equal bit for bit to ``evaluate(t_k, x[k], u_applied[k], ...)``."""
        return _evaluation(self.x_dot[k], self.tau[k])


def trajectory(x0: np.ndarray, u_cmd: np.ndarray, h: float, params: VehicleParams, env: Environment,
               u0: np.ndarray | None = None) -> Trajectory:
    """The open loop (paper §4.3) in one compiled call: N = len(u_cmd) − 1 physics steps of h s.

    For record k = 0..N, the actuators follow the commanded u_cmd[k] (RPM, fin rad; (N+1, 5))
    from the last applied u (``u0``, default 0, before record 0: `actuators.actuator_step`), and
    x_{k+1} = RK4 step of ẋ = f(x, u_k) (paper Eq. 4 with the kinematics above, §4.2) from x_k
    with u_k held, q_nb renormalised: exactly `step_with_evaluation` per step, in the same
    arithmetic. Record N is only evaluated. Stops after record k when x_{k+1} is not finite.
    """
    x0, u_cmd = _array(x0), _array(u_cmd)
    u_start = np.zeros(u_cmd.shape[1]) if u0 is None else _array(u0)
    records, xs, us, x_dots, taus = trajectory_kernel(x0, u_start, u_cmd, float(h), vehicle_kernel_args(params),
                                                      water_kernel_args(env), *actuators.channel_arrays(params))
    return Trajectory(xs[:records], us[:records], x_dots[:records], taus[:records], records < len(u_cmd))

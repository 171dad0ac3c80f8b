"""The equations of motion: ``derivatives(t, x, u, params, env)`` (pure) and one RK4 ``step``.

(M_RB + M_A)·ν̇ = F_H + F_F + F_P + F_D + F_C (+ contact)      (paper Eq. 4, §3.6)
ṗ_ned = R_nb·v_body,  q̇_nb = ½ q_nb ⊗ (0, ω)                 (kinematics, quaternion: no
                                                                 singularity at θ = ±90°)
State and input layouts: sitl/state.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sitl import forces, frames
from sitl.environment import Environment
from sitl.integrators import rk4_step
from sitl.params import VehicleParams
from sitl.state import NX, OMEGA, POS, QUAT, VEL

FORCE_GROUPS = ("hydrostatics", "fins", "propeller", "damping", "coriolis", "contact", "total")
_ZERO6 = np.zeros(6)
_ZERO6.setflags(write=False)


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


def evaluate(t: float, x: np.ndarray, u: np.ndarray, params: VehicleParams, env: Environment) -> Evaluation:
    """Forces, accelerations and state derivative at (t, x) under applied actuators u."""
    q = x[QUAT]
    R = frames.rotation_from_quat(q)
    nu = x[VEL.start:OMEGA.stop]
    depth = x[2]
    vel_ned = R @ x[VEL]

    current = env.current
    if current.is_zero:
        nu_r = nu
        vc_dot_b = None
    else:
        vc_b = R.T @ current.ned_at(depth)
        nu_r = nu.copy()
        nu_r[:3] -= vc_b
        p, qq, r = x[OMEGA]
        c = forces._cross(p, qq, r, *vc_b)
        vc_dot_b = -np.array(c) + R.T @ (current.gradient_at(depth) * vel_ned[2])

    F_h = forces.hydrostatics(R, depth, params)
    F_f = forces.fin_forces(nu_r, u[1:5], params, env.rho_kg_m3, R, depth)
    F_p = forces.propeller(u[0], nu_r[0], params)
    F_d = forces.damping(nu_r, params)
    F_c = forces.coriolis(nu, nu_r, vc_dot_b, params)
    F_contact = forces.seafloor_contact(R, depth, vel_ned, params, env)
    total = F_h + F_f + F_p + F_d + F_c
    if F_contact is None:
        F_contact = _ZERO6
    else:
        total = total + F_contact

    nu_dot = params.M_inv @ total
    x_dot = np.empty(NX)
    x_dot[POS] = vel_ned
    x_dot[QUAT] = frames.quat_derivative(q, x[OMEGA])
    x_dot[7:13] = nu_dot
    return Evaluation(x_dot, nu_dot, ForceGroups(F_h, F_f, F_p, F_d, F_c, F_contact, total))


def derivatives(t: float, x: np.ndarray, u: np.ndarray, params: VehicleParams, env: Environment) -> np.ndarray:
    """ẋ = f(t, x, u): the pure state derivative (13,) for the integrator."""
    return evaluate(t, x, u, params, env).x_dot


def specific_force_body(x: np.ndarray, x_dot: np.ndarray, env: Environment) -> np.ndarray:
    """What an ideal accelerometer at the CB reads (m/s², body FRD): the inertial acceleration of
    the CB minus gravity, ``v̇ + ω × v − R_nbᵀ g``; ≈ (0, 0, −g) at rest."""
    v = x[VEL]
    w = x[OMEGA]
    c = forces._cross(w[0], w[1], w[2], v[0], v[1], v[2])
    g_b = frames.rotation_from_quat(x[QUAT])[2] * env.g_m_s2
    return np.array([x_dot[7] + c[0] - g_b[0], x_dot[8] + c[1] - g_b[1], x_dot[9] + c[2] - g_b[2]])


def step(t: float, x: np.ndarray, u: np.ndarray, h: float, params: VehicleParams, env: Environment) -> np.ndarray:
    """One physics step: RK4 over h with u held (zero-order hold), then renormalise q_nb.

    Both the SITL loop and ``auv-sitl resim`` advance the state with exactly this function."""
    x_next = rk4_step(lambda tt, xx: derivatives(tt, xx, u, params, env), t, x, h)
    q = x_next[QUAT]
    x_next[QUAT] = q / np.sqrt(q @ q)
    return x_next

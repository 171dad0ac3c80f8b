"""The compiled kernels (sitl/plant/forces.py, dynamics.equations_of_motion, dynamics.rk4_kernel)
against the generic integrator over the public `derivatives`, and against numpy forms of the
paper's equations; the packed vehicle against the kernels' signatures and its cache."""

import dataclasses
import gc
import inspect

import numpy as np
import pytest

from sitl.plant import dynamics, forces, frames, packing
from sitl.plant.environment import CurrentProfile, Environment
from sitl.plant.integrators import rk4_step
from sitl.plant.params import with_fin_model
from sitl.plant.state import make_state

ENVS = {
    "still": Environment(),
    "current": Environment(current=CurrentProfile((0.0, 30.0), ((0.3, -0.2, 0.0), (0.1, 0.1, 0.02)))),
    "floor": Environment(seafloor_depth_m=10.1),
}


def random_states(rng, n):
    """States across attitudes, speeds, near-surface and near-floor depths."""
    for _ in range(n):
        yield make_state(pos_ned_m=(rng.normal(0, 50), rng.normal(0, 50), rng.choice([0.05, 0.2, 5.0, 10.0, 20.0])),
                         euler_rad=rng.uniform(-1.2, 1.2, 3), v_body_m_s=rng.normal(0, 1, 3) + (1.5, 0, 0),
                         omega_body_rad_s=rng.normal(0, 0.3, 3))


def random_inputs(rng, params):
    return np.concatenate(([rng.uniform(-1, 1) * params.propeller.max_rpm], rng.uniform(-0.3, 0.3, 4)))


@pytest.mark.parametrize("env_name", sorted(ENVS))
@pytest.mark.parametrize("inflow", ["local", "deflection"])
@pytest.mark.parametrize("lift", ["conventional", "paper"])
def test_compiled_step_equals_generic_rk4_over_derivatives(vehicle, env_name, inflow, lift, rng):
    params, env, h = with_fin_model(vehicle, lift, inflow), ENVS[env_name], 0.1
    for x in random_states(rng, 10):
        u = random_inputs(rng, params)
        ref = rk4_step(lambda tt, xx: dynamics.derivatives(tt, xx, u, params, env), 0.0, x, h)
        ref[3:7] /= np.sqrt(ref[3:7] @ ref[3:7])
        got = dynamics.step(0.0, x, u, h, params, env)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14 * max(1.0, np.abs(ref).max()))
        x_ev, ev = dynamics.step_with_evaluation(0.0, x, u, h, params, env)
        np.testing.assert_array_equal(x_ev, got)
        direct = dynamics.evaluate(0.0, x, u, params, env)
        np.testing.assert_array_equal(ev.x_dot, direct.x_dot)
        for g in dynamics.FORCE_GROUPS:
            np.testing.assert_array_equal(getattr(ev.forces, g), getattr(direct.forces, g))


@pytest.mark.parametrize("env_name", sorted(ENVS))
def test_evaluation_matches_numpy_matrix_forms(vehicle, env_name, rng):
    """ν̇ = M⁻¹ΣF, F_D = D_q(ν∘|ν|) + D_l ν + hull lift, F_C = −C_RB(ν)ν − C_A(ν_r)ν_r (+ M_A v̇_c),
    ṗ = R ν, q̇ = ½ q ⊗ ω, written with numpy matrices."""
    params, env = vehicle, ENVS[env_name]
    for x in random_states(rng, 10):
        u = random_inputs(rng, params)
        ev = dynamics.evaluate(0.0, x, u, params, env)
        f = ev.forces
        R = frames.rotation_from_quat(x[3:7])
        nu = x[7:13]
        nu_r = nu.copy()
        nu_r[:3] -= R.T @ env.current.ned_at(x[2])
        lift = np.zeros(6)
        c, xcp = params.body_lift_kg_m * abs(nu_r[0]), params.body_lift_x_cp_m
        lift[1], lift[2] = c * (nu_r[1] + xcp * nu_r[5]), c * (nu_r[2] - xcp * nu_r[4])
        lift[4], lift[5] = -xcp * lift[2], xcp * lift[1]
        D = params.D_q @ (nu_r * np.abs(nu_r)) + params.D_l @ nu_r + lift
        np.testing.assert_allclose(f.damping, D, rtol=1e-12, atol=1e-12)
        C = -forces.coriolis_matrix(params.M_rb, nu) @ nu - forces.coriolis_matrix(params.M_a, nu_r) @ nu_r
        if env_name != "current":
            np.testing.assert_allclose(f.coriolis, C, rtol=1e-10, atol=1e-10)
        total = f.hydrostatics + f.fins + f.propeller + f.damping + f.coriolis + f.contact
        np.testing.assert_allclose(f.total, total, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(ev.accel_body, params.M_inv @ f.total, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ev.x_dot[:3], R @ nu[:3], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(ev.x_dot[3:7], frames.quat_derivative(x[3:7], nu[3:]), rtol=1e-13, atol=1e-15)
        F_h = forces.hydrostatics(R, x[2], params)
        np.testing.assert_array_equal(f.hydrostatics, F_h)
        if x[2] + params.hull_radius_m > env.seafloor_depth_m:  # on the floor: it pushes up (NED), never down
            assert np.any(f.contact != 0.0) and (R @ f.contact[:3])[2] <= 1e-12


def test_packed_vehicle_follows_replaced_params_and_is_cached(etv):
    heavy = dataclasses.replace(etv, buoyancy_n=0.5 * etv.weight_n)
    assert packing.vehicle_arrays(heavy).hydrostatics.B == pytest.approx(0.5 * etv.weight_n)
    assert packing.vehicle_arrays(etv).hydrostatics.B == etv.buoyancy_n
    assert packing.vehicle_arrays(etv) is packing.vehicle_arrays(etv)
    x, u = make_state(pos_ned_m=(0, 0, 5)), np.zeros(5)
    assert dynamics.derivatives(0.0, x, u, heavy, Environment())[9] > 0.0  # sinks
    assert dynamics.derivatives(0.0, x, u, etv, Environment())[9] <= 1e-3


def test_the_cache_forgets_dead_objects(etv):
    gc.collect()   # earlier tests' garbage (vehicles in reference cycles) must not be counted in n
    n = len(packing.vehicle_arrays)
    packing.vehicle_arrays(dataclasses.replace(etv, buoyancy_n=etv.weight_n))
    gc.collect()
    assert len(packing.vehicle_arrays) == n


@pytest.mark.parametrize("group,kernel,skip", [
    (packing.Hydrostatics, forces.tau_hydrostatics, 3), (packing.Fins, forces.tau_fins, 6),
    (packing.Propeller, forces.tau_prop, 3), (packing.Damping, forces.tau_damping, 2),
    (packing.Contact, forces.tau_contact, 5)])
def test_each_group_tuple_is_its_kernels_trailing_arguments(group, kernel, skip):
    """The kernels are called as ``tau_x(…, *group)``: the fields must be the parameters, in order."""
    params = list(inspect.signature(kernel.py_func).parameters)
    assert params[skip:] == list(group._fields)


def test_public_wrappers_call_the_same_kernels_as_the_equations_of_motion(vehicle, rng):
    env = ENVS["current"]
    for x in random_states(rng, 5):
        u = random_inputs(rng, vehicle)
        f = dynamics.evaluate(0.0, x, u, vehicle, env).forces
        R = frames.rotation_from_quat(x[3:7])
        nu = x[7:13]
        v_c = R.T @ env.current.ned_at(x[2])
        nu_r = np.concatenate((nu[:3] - v_c, nu[3:]))
        np.testing.assert_allclose(forces.hydrostatics(R, x[2], vehicle), f.hydrostatics, rtol=0, atol=1e-12)
        np.testing.assert_allclose(forces.damping(nu_r, vehicle), f.damping, rtol=0, atol=1e-12)
        np.testing.assert_allclose(forces.fin_forces(nu_r, u[1:5], vehicle, env.rho_kg_m3, R, x[2]), f.fins,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(forces.propeller(u[0], nu_r[0], vehicle), f.propeller, rtol=0, atol=1e-12)


def test_bisect_is_pythons(rng):
    import bisect as py_bisect

    from sitl.plant.model import bisect

    grid = np.array([-3.0, -1.0, 0.0, 0.0, 2.5, 7.0])
    for x in [*rng.uniform(-5, 9, 50), *grid, -10.0, 10.0, np.nan]:
        assert bisect(grid, x, True) == py_bisect.bisect_right(grid.tolist(), x)
        assert bisect(grid, x, False) == py_bisect.bisect_left(grid.tolist(), x)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_state_gives_non_finite_derivatives_not_a_crash(etv, bad):
    x = make_state(pos_ned_m=(0, 0, 0.3), v_body_m_s=(1.5, 0.1, 0.0), omega_body_rad_s=(0.0, 0.1, 0.0))
    u = np.array([500.0, 0.1, -0.1, 0.05, 0.05])
    for i in (2, 3, 7, 11):
        xb = x.copy()
        xb[i] = bad
        assert not np.all(np.isfinite(dynamics.derivatives(0.0, xb, u, etv, ENVS["floor"])))
    assert not np.all(np.isfinite(dynamics.derivatives(0.0, x, np.full(5, bad), etv, ENVS["floor"])))


def test_a_zero_quaternion_gives_non_finite_results_not_a_zero_division(etv):
    """A float division by zero in a kernel is numpy's (±inf, NaN), not Python's exception: the
    callers' finiteness checks report it (e.g. `auv-sitl resim` of a corrupted log)."""
    x = make_state(pos_ned_m=(0, 0, 5.0), v_body_m_s=(1.5, 0.0, 0.0))
    x[3:7] = 0.0
    u = np.array([500.0, 0.1, -0.1, 0.05, 0.05])
    assert not np.all(np.isfinite(dynamics.derivatives(0.0, x, u, etv, ENVS["still"])))
    x_next, ev = dynamics.step_with_evaluation(0.0, x, u, 0.1, etv, ENVS["still"])
    assert not np.any(np.isfinite(x_next[3:7])) and not np.all(np.isfinite(ev.x_dot))
    assert not np.all(np.isfinite(frames.rotation_from_quat(x[3:7])))
    assert not np.all(np.isfinite(dynamics.trajectory(x, np.tile(u, (3, 1)), 0.1, etv, ENVS["still"]).x_dot))


def test_every_kernel_lives_in_the_model_module_which_imports_nothing_from_sitl():
    """numba's cache is invalidated by a change to the kernel's own file only, and it freezes the
    globals a kernel reads: kernels calling kernels (or reading constants) in another file could
    run stale machine code after an edit. So all of them, and what they read, are in model.py."""
    import ast
    import importlib
    import pkgutil
    from pathlib import Path

    from numba.extending import is_jitted

    import sitl

    elsewhere = []
    for info in pkgutil.walk_packages(sitl.__path__, "sitl."):
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if is_jitted(obj) and obj.py_func.__module__ != "sitl.plant.model":
                elsewhere.append(f"{obj.py_func.__module__}.{name}")
    assert elsewhere == []
    tree = ast.parse(Path(packing.__file__).with_name("model.py").read_text(encoding="utf-8"))
    imported = [n.module if isinstance(n, ast.ImportFrom) else a.name
                for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))
                for a in (n.names if isinstance(n, ast.Import) else [None])]
    assert not [m for m in imported if m and m.split(".")[0] == "sitl"]


_OPT_PROBE = """
import hashlib, json
import numpy as np
from sitl.plant import model, packing, state  # first: it sets numba's level unless the user did
import numba
from sitl.plant.environment import CurrentProfile, Environment
from sitl.plant.params import load_vehicle
steps = {steps}
out = {{"opt": int(numba.config.OPT)}}
if steps:
    p = load_vehicle("etv")
    env = Environment(current=CurrentProfile((0.0, 40.0), ((0.2, -0.1, 0.0), (-0.1, 0.3, 0.0))), seafloor_depth_m=20.1)
    x = state.make_state(pos_ned_m=(0, 0, 20), v_body_m_s=(1.5, 0.1, 0.05), omega_body_rad_s=(0.02, -0.03, 0.05))
    u = np.array([1200.0, 0.1, -0.05, 0.08, -0.12])
    V, W = packing.vehicle_kernel_args(p), packing.water_kernel_args(env)
    digest = hashlib.sha256()
    for _ in range(steps):
        x, k1, tau1 = model.rk4_kernel(x, u, 0.1, V, W)
        digest.update(x.tobytes() + k1.tobytes() + tau1.tobytes())
    out["sha256"] = digest.hexdigest()
print(json.dumps(out))
"""


def _probe(steps: int, tmp_path, **env: str) -> dict:
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    base = {k: v for k, v in os.environ.items() if k != "NUMBA_OPT"}
    done = subprocess.run([sys.executable, "-c", _OPT_PROBE.format(steps=steps)], capture_output=True, text=True,
                          check=True, env={**base, "PYTHONPATH": str(Path(__file__).resolve().parents[2]), **env})
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_kernels_compile_at_O1_unless_the_user_sets_numba_opt(tmp_path):
    assert _probe(0, tmp_path)["opt"] == 1
    assert _probe(0, tmp_path, NUMBA_OPT="3")["opt"] == 3


def test_O1_and_O3_give_the_same_bits(tmp_path):
    """The optimisation level is a compile-time choice only: 300 RK4 steps (every force group, a
    sheared current, the hull on the seafloor) compiled at -O1 and at -O3, each into its own empty
    cache, give the same state, derivative and wrenches bit for bit."""
    runs = [_probe(300, tmp_path, NUMBA_OPT=level, NUMBA_CACHE_DIR=str(tmp_path / f"cache{level}"))
            for level in ("1", "3")]
    assert [r["opt"] for r in runs] == [1, 3]
    assert runs[0]["sha256"] == runs[1]["sha256"]

"""``auv-sitl bench``: physics performance figures (RK4 steps per second, real-time factor).

Measures the ETV (or another vehicle) at h = 0.1 s cruising at 880 RPM with a turn and a dive
commanded, and splits one derivative evaluation into its force groups. Numbers, not assertions:
compare them release to release (docs/performance.md records them with the machine). Times are
CPU time of this process, so a busy shared machine changes them less than wall time would.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from sitl import dynamics, forces, frames, mixing, state
from sitl.environment import Environment
from sitl.flatparams import flat
from sitl.params import load_vehicle


def _rate(fn, min_time_s: float) -> float:
    """Calls per second of fn() over at least min_time_s (best of 3 batches), on this process's
    CPU time (`time.process_time`), so that other work on a shared machine does not count."""
    n = 1
    while True:
        t0 = time.process_time()
        for _ in range(n):
            fn()
        dt = time.process_time() - t0
        if dt >= min_time_s / 3:
            break
        n *= 2
    best = dt
    for _ in range(2):
        t0 = time.process_time()
        for _ in range(n):
            fn()
        best = min(best, time.process_time() - t0)
    return n / max(best, 1e-9)


def physics_figures(vehicle: str = "etv", h: float = 0.1, min_time_s: float = 1.0) -> dict[str, float]:
    params = load_vehicle(vehicle)
    env = Environment()
    x = state.make_state(pos_ned_m=(0, 0, 20), v_body_m_s=(2.0, 0.05, 0.02), omega_body_rad_s=(0.01, 0.02, 0.03))
    u = np.concatenate(([0.4 * params.propeller.max_rpm], mixing.mix(0.05, -0.03, 0.01)))
    box = {"x": x, "t": 0.0}

    def one_step() -> None:
        box["x"] = dynamics.step(box["t"], box["x"], u, h, params, env)
        box["t"] += h

    fp = flat(params)
    xs, us = x.tolist(), u.tolist()
    u_, v_, w_, p_, q_, r_ = xs[7:13]
    k0, k1, k2 = frames.rotation_from_quat(x[state.QUAT])[2].tolist()
    out = {
        "rk4_steps_per_s": _rate(one_step, min_time_s),
        "derivative_evals_per_s": _rate(lambda: dynamics.derivatives(0.0, x, u, params, env), min_time_s / 2),
    }
    out["real_time_factor"] = out["rk4_steps_per_s"] * h
    out["us_per_step"] = 1e6 / out["rk4_steps_per_s"]
    nu = tuple(xs[7:13])
    parts = {  # the float cores one derivative calls
        "hydrostatics": lambda: forces.hydrostatics_f(k0, k1, k2, 20.0, fp),
        "fins": lambda: forces.fin_forces_f(u_, v_, w_, p_, q_, r_, us[1:5], fp, env.rho_kg_m3, k0, k1, k2, 20.0),
        "propeller": lambda: forces.propeller_f(us[0], u_, fp),
        "damping": lambda: forces.damping_f(u_, v_, w_, p_, q_, r_, fp),
        "coriolis": lambda: forces.coriolis_f(nu, None, None, fp),
        "mass_inverse": lambda: fp.mass_inverse(*nu),
    }
    for name, fn in parts.items():
        out[f"us_{name}"] = 1e6 / _rate(fn, min_time_s / 6)
    return out


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("bench", help="print performance figures (physics steps/s, real-time factor)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--vehicle", default="etv")
    p.add_argument("--dt", type=float, default=0.1)
    p.add_argument("--time", type=float, default=1.0, help="seconds of measurement per figure (default 1)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    if not (args.dt > 0 and args.time > 0):
        raise ValueError("--dt and --time must be > 0")
    f = physics_figures(args.vehicle, args.dt, args.time)
    print(f"machine: {platform.machine()} {platform.processor() or ''} python {platform.python_version()} numpy {np.__version__}")
    print(f"physics ({args.vehicle}, h = {args.dt:g} s, RK4; CPU time of this process):")
    print(f"  RK4 steps/s            {f['rk4_steps_per_s']:10.0f}   ({f['us_per_step']:.1f} µs/step)")
    print(f"  real-time factor       {f['real_time_factor']:10.0f}×")
    print(f"  derivative evals/s     {f['derivative_evals_per_s']:10.0f}   ({1e6 / f['derivative_evals_per_s']:.1f} µs each, 4 per step)")
    print("  per force group (µs):  " + "  ".join(f"{k[3:]} {v:.1f}" for k, v in f.items() if k.startswith("us_") and k != "us_per_step"))
    return 0

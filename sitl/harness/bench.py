"""``auv-sitl bench``: physics performance figures (RK4 steps per second, real-time factor).

Measures the ETV (or another vehicle) at h = 0.1 s cruising at 880 RPM with a turn and a dive
commanded, and splits one derivative evaluation into its force groups; then the compile warm-up
of the numba kernels in a fresh process, without and with their on-disk cache. Numbers, not assertions:
compare them release to release (docs/performance.md records them with the machine). Times are
CPU time of this process, so a busy shared machine changes them less than wall time would.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from auvlink import mixing
from sitl.errors import UsageError
from sitl.harness.bench_commands import COMMANDS, compare, this_tree
from sitl.plant import dynamics, forces, frames, state
from sitl.plant.environment import Environment
from sitl.plant.params import load_vehicle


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
    box: dict[str, Any] = {"x": x, "t": 0.0}

    def one_step() -> None:
        box["x"] = dynamics.step(box["t"], box["x"], u, h, params, env)
        box["t"] += h

    dynamics.step(0.0, x, u, h, params, env)  # compiled (or loaded from the cache) before timing
    out = {
        "rk4_steps_per_s": _rate(one_step, min_time_s),
        "derivative_evals_per_s": _rate(lambda: dynamics.derivatives(0.0, x, u, params, env), min_time_s / 2),
    }
    out["real_time_factor"] = out["rk4_steps_per_s"] * h
    out["us_per_step"] = 1e6 / out["rk4_steps_per_s"]
    R = frames.rotation_from_quat(x[state.QUAT])
    nu = x[state.NU]
    parts = {  # the public wrapper of each group: packing look-up + one kernel call
        "hydrostatics": lambda: forces.hydrostatics(R, 20.0, params),
        "fins": lambda: forces.fin_forces(nu, u[1:5], params, env.rho_kg_m3, R, 20.0),
        "propeller": lambda: forces.propeller(u[0], nu[0], params),
        "damping": lambda: forces.damping(nu, params),
        "coriolis": lambda: forces.coriolis(nu, nu, None, params),
    }
    for name, fn in parts.items():
        out[f"us_{name}"] = 1e6 / _rate(fn, min_time_s / 6)
    return out


_WARMUP_PROBE = """
import json, resource, time
t0 = time.process_time()
import numpy as np
from sitl.plant import dynamics, state
from sitl.plant.environment import Environment
from sitl.plant.params import load_vehicle
t1 = time.process_time()
p, env = load_vehicle({vehicle!r}), Environment()
x = state.make_state(pos_ned_m=(0, 0, 20), v_body_m_s=(2.0, 0, 0))
t2 = time.process_time()
dynamics.step_with_evaluation(0.0, x, np.zeros(5), 0.1, p, env)
t3 = time.process_time()
s = dynamics.rk4_kernel.stats
print(json.dumps({{"import_s": t1 - t0, "first_step_s": t3 - t2,
                  "cache_hits": sum(s.cache_hits.values()), "cache_misses": sum(s.cache_misses.values()),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}))
"""


def warmup_figures(vehicle: str = "etv") -> dict[str, dict[str, float]]:
    """CPU seconds of a fresh process's imports and first physics step, and its peak memory, with
    an empty compile cache (``cold``: numba compiles every kernel) and again with the cache that
    run wrote (``cached``). Uses its own NUMBA_CACHE_DIR, so the installed cache is neither used nor changed."""
    import json
    import subprocess
    import sys
    import tempfile

    out = {}
    with tempfile.TemporaryDirectory(prefix="auv_sitl_numba_cache_") as cache_dir:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
        for name in ("cold", "cached"):
            done = subprocess.run([sys.executable, "-c", _WARMUP_PROBE.format(vehicle=vehicle)], env=env,
                                  capture_output=True, text=True, check=True)
            out[name] = json.loads(done.stdout.strip().splitlines()[-1])
    return out


def trajectory_log_us(path: Any, n: int = 20_000) -> float:
    """CPU µs per record of `RunLog.log_trajectory` (the open loop's batch: /sim/state with /tf
    and the track, /sim/forces, /sim/actuators) on random finite records, close included."""
    from sitl.log.writer import RunLog

    rng = np.random.default_rng(0)
    t = np.arange(n) * 0.1
    x = rng.normal(size=(n, 13))
    log = RunLog(path, metadata={"sitl.run": {"bench": "1"}})
    c0 = time.process_time()
    log.log_trajectory(t, x, rng.normal(size=(n, 6)), rng.normal(size=(n, 3)), x[:, 2], rng.normal(size=n),
                       rng.normal(size=n), rng.normal(size=(n, 3)), rng.normal(size=(n, 7, 6)),
                       rng.normal(size=(n, 5)), rng.normal(size=(n, 5)))
    log.close({"status": "bench"})
    return (time.process_time() - c0) / n * 1e6


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("bench", help="print every performance figure (physics, lockstep loop, logging, memory)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--vehicle", default="etv")
    p.add_argument("--dt", type=float, default=0.1)
    p.add_argument("--time", type=float, default=1.0, help="seconds of measurement per physics figure (default 1)")
    p.add_argument("--steps", type=int, default=2000, help="lockstep and log benchmark length in steps (default 2000)")
    p.add_argument("--physics-only", action="store_true", help="only the physics figures")
    p.add_argument("--no-warmup", action="store_true",
                   help="skip the compile warm-up figures (two fresh processes, one compiling the kernels: ~15 s)")
    p.add_argument("--against", action="append", type=Path, metavar="TREE",
                   help="time issue 11's whole commands (lawn-mower, quick_dive_turn, 2 h open loop) for this tree "
                        "and TREE, another checkout (repeatable), interleaved (sitl/harness/bench_commands.py)")
    p.add_argument("--only", action="append", choices=sorted(COMMANDS), help="with --against: one command (repeatable)")
    p.add_argument("--repeats", type=int, default=3, help="with --against: timed runs per tree (default 3)")
    p.add_argument("--cold", action="store_true", help="with --against: also one run after emptying the kernel cache")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    import resource
    import tempfile

    if not (args.dt > 0 and args.time > 0 and args.steps >= 10):
        raise UsageError("--dt and --time must be > 0 and --steps >= 10")
    if args.against:
        if args.repeats < 1:
            raise UsageError(f"--repeats {args.repeats}: must be >= 1")
        compare([this_tree(), *(t.resolve() for t in args.against)], args.only or sorted(COMMANDS), args.repeats,
                args.cold)
        return 0
    f = physics_figures(args.vehicle, args.dt, args.time)
    import numba  # after the plant, which sets NUMBA_OPT unless the user did (sitl/plant/model.py)

    print(f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cores, load "
          f"{os.getloadavg()[0]:.1f}; python {platform.python_version()}, numpy {np.__version__}, "
          f"numba {numba.__version__} (NUMBA_OPT={os.environ['NUMBA_OPT']})")
    print(f"physics ({args.vehicle}, h = {args.dt:g} s, RK4; CPU time of this process):")
    print(f"  RK4 steps/s            {f['rk4_steps_per_s']:10.0f}   ({f['us_per_step']:.1f} µs/step)")
    print(f"  real-time factor       {f['real_time_factor']:10.0f}×")
    print(f"  derivative evals/s     {f['derivative_evals_per_s']:10.0f}   ({1e6 / f['derivative_evals_per_s']:.1f} µs each, 4 per step)")
    print("  per force group (µs, public wrapper: packing look-up + one kernel call):  "
          + "  ".join(f"{k[3:]} {v:.1f}" for k, v in f.items() if k.startswith("us_") and k != "us_per_step"))
    warm: dict[str, dict[str, float]] = {} if args.no_warmup else warmup_figures(args.vehicle)
    for name, r in warm.items():
        print(f"  fresh process, {name:6s} compile cache: imports {r['import_s']:.2f} s, first step "
              f"{r['first_step_s']:.2f} s CPU (kernel cache hits {r['cache_hits']}, misses {r['cache_misses']}), "
              f"peak memory {r['peak_rss_mb']:.0f} MB")
    if args.physics_only:
        print(f"peak memory of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
        return 0

    from sitl.harness.bench_lockstep import handoff_us, in_process_us, lockstep_rate
    from sitl.log.tools.bench import bench_read, bench_write

    params = load_vehicle(args.vehicle)
    env = Environment()
    with tempfile.TemporaryDirectory(prefix="auv_sitl_bench_") as d:
        lockstep = lockstep_rate(params, env, args.steps, Path(d) / "lockstep.mcap")
        inproc = in_process_us(params, env, args.steps, Path(d) / "inproc.mcap")
        w = bench_write(Path(d) / "write.mcap", args.steps)
        raw, dec, n = bench_read(Path(d) / "write.mcap")
        batch = trajectory_log_us(Path(d) / "trajectory.mcap")
    print(f"lockstep loop (simulator + a minimal responder process over loopback UDP, full logging):")
    print(f"  {lockstep.steps_per_s:10.0f} steps/s   ×{lockstep.steps_per_s * args.dt:.0f} real time   "
          f"simulator CPU {lockstep.cpu_us:.0f} µs/step   (in-process, no sockets: {inproc:.0f} µs/step); "
          f"{lockstep.resends} resends (a stall of ≥ 2 ms)")
    for work in (0.0, 150.0):
        wall, beyond = handoff_us(work)
        print(f"  the floor: UDP round trip between two processes doing {work:.0f} µs of CPU work each: "
              f"{wall:.0f} µs wall ({beyond:.0f} µs beyond the work)")
    print(f"logging: {w.us_per_step:.0f} µs CPU/step (the caller's thread {w.caller_us_per_step:.0f}; in a run it "
          f"is spent while the simulator waits for the autopilot), {w.bytes_per_step:.0f} B/step "
          f"({w.bytes_per_step * 3600 / args.dt / 1e6:.1f} MB per simulated hour)")
    print(f"logging, open loop batch (RunLog.log_trajectory: state, /tf, track, forces, actuators): "
          f"{batch:.1f} µs CPU/record")
    print(f"log read: {raw / 1e3:.0f}k msg/s raw, {dec / 1e3:.0f}k msg/s decoded ({n} messages)")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory of this process: {peak:.0f} MB")
    print("(the full autopilot in the loop: `auv-sitl run missions/quick_dive_turn.csv` prints its real-time factor)")
    return 0

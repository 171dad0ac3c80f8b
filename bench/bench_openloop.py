"""Where ``auv-sitl openloop``'s CPU time goes, stage by stage (CPU seconds, this process).

    python bench/bench_openloop.py [--hours H] [--repeats N]

A 2 h event file like issue 11's (880 RPM, ±5° rudder, 2° elevator): imports, the first
trajectory call (vehicle packing with the fin tables' resampling, kernel cache load), the compiled
trajectory, the per-record bookkeeping (Euler angles, NED velocity, geodesy), the per-record
`RunLog` calls, the CSV and the PNG. The best of N repeats for each stage after the first two; the log's per-record calls are
"simulate with the log" less the kernel and the bookkeeping.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

EVENTS = "t,rpm,rudder_deg,elevator_deg\n0,880,0,0\n600,880,5,0\n1200,880,-5,2\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    t = time.process_time()
    from sitl.harness import openloop
    from sitl.harness.trajectory_files import write_csv
    from sitl.harness.eventfile import load_open_loop
    from sitl.harness.figures import trajectory_figure
    from sitl.log.writer import RunLog
    from sitl.plant import dynamics, state
    from sitl.plant.environment import Environment
    from sitl.plant.params import load_vehicle
    stages = {"imports": time.process_time() - t}

    def timed(name: str, f, *a):
        t0 = time.process_time()
        out = f(*a)
        stages[name] = min(stages.get(name, float("inf")), time.process_time() - t0)
        return out

    with tempfile.TemporaryDirectory() as tmp:
        events = Path(tmp) / "ol.csv"
        events.write_text(EVENTS)
        params, env, dt_s = load_vehicle("etv"), Environment(), 0.1
        schedule = load_open_loop(events, params)
        n = int(round(args.hours * 3600 / dt_s))
        x0 = state.make_state(pos_ned_m=(0.0, 0.0, 20.0))
        timed("first call (packing, fin tables, kernel cache)", dynamics.trajectory, x0,
              openloop.commanded_inputs(schedule, 1, dt_s), dt_s, params, env)
        for _ in range(args.repeats):
            u_cmd = timed("commanded inputs", openloop.commanded_inputs, schedule, n, dt_s)
            traj = timed("trajectory kernel", dynamics.trajectory, x0, u_cmd, dt_s, params, env)
            timed("Euler angles", lambda: [state.euler_rad(x) for x in traj.x])
            timed("NED velocity", lambda: [state.vel_ned(x) for x in traj.x])
            timed("geodesy", lambda: [env.ned_to_geodetic(x[state.POS]) for x in traj.x])
            log = RunLog(Path(tmp) / "ol.mcap", metadata={}, attachments=[])
            res = timed("simulate with the log (all of the above but imports)", openloop.simulate, schedule, params,
                        env, x0, n * dt_s, dt_s, log)
            timed("log close", log.close, {"status": res.status})
            timed("CSV", write_csv, res.arrays, Path(tmp) / "ol.csv")
            timed("PNG (matplotlib already imported)", trajectory_figure, res.t_s, res.x[:, 0:3], res.euler_deg,
                  Path(tmp) / "ol.png", "open loop")
    print(f"{n} steps, CPU s (best of {args.repeats}):")
    for name, s in stages.items():
        print(f"  {name:55s} {s:7.3f}")


if __name__ == "__main__":
    main()

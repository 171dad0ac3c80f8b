"""The run log's cost in the lockstep, on the simulator's thread and in the whole process.

    python bench/bench_log_thread.py [--steps N] [--rounds R]           # this tree
    PYTHONPATH=OLD python bench/bench_log_thread.py ...                  # another tree (same figures)

The simulator against the minimal responder process over loopback UDP
(`sitl.harness.bench_lockstep.lockstep_rate`), with the full MCAP log and without it, rounds
interleaved: wall µs per step, CPU µs per step of the simulator's process (all threads: the log's
writer thread in trees before fdb6943; later trees write the log in the lockstep's wait) and of
the thread that runs the loop (`time.thread_time` around `SitlRunner.run`). The log's cost is "log" less "no log" of the same round.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import sitl.harness.bench_lockstep as BL
from sitl.plant.environment import Environment
from sitl.plant.params import load_vehicle


class _TimedRunner(BL.SitlRunner):
    """The runner, with the CPU time of the thread that runs its loop kept."""

    thread_cpu_s = 0.0

    def run(self):  # type: ignore[no-untyped-def]
        c0 = time.thread_time()
        try:
            return super().run()
        finally:
            _TimedRunner.thread_cpu_s = time.thread_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    BL.SitlRunner = _TimedRunner   # lockstep_rate builds the runner by this name
    params, env = load_vehicle("etv"), Environment()
    with tempfile.TemporaryDirectory() as d:
        BL.lockstep_rate(params, env, 300, Path(d) / "warm.mcap")     # kernels and caches loaded first
        for r in range(args.rounds):
            for logged in (True, False):
                _, wall, cpu = BL.lockstep_rate(params, env, args.steps, Path(d) / "b.mcap" if logged else None)
                print(f"round {r + 1} {'log   ' if logged else 'no log'}: wall {wall:7.1f} µs/step, process CPU "
                      f"{cpu:6.1f}, simulator's thread {_TimedRunner.thread_cpu_s / args.steps * 1e6:6.1f}", flush=True)


if __name__ == "__main__":
    main()

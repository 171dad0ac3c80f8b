"""The timeline of one ``auv-sitl run`` (issue 11: the fixed cost of a run), from the system calls.

    python bench/bench_startup.py [--repeats N] [--cpu] [TREE]

Runs ``auv-sitl run missions/quick_dive_turn.csv --no-progress`` of TREE (default: this tree)
under ``strace -f`` (execve, exit_group, bind, openat, kill and the HIL socket's sendto/recvfrom)
and prints, in ms from the launcher's start, when each process reached each stage:
the children spawned, the vehicle file read, the fin tables resampled (scipy.interpolate loaded),
the kernel cache loaded (numba's ``.nbi`` files), the HIL socket bound, ``git rev-parse``, the
log opened, the first and last lockstep exchange, each process's exit, the launcher's reading of
the log (the report) and its exit. strace slows the system calls it stops at (the loop most: each
step's two), so compare stages between trees, not with an untraced run's wall time.
``--cpu`` prints instead each process's start-up CPU, untraced: the launcher's imports and
checks, and the simulator's and the autopilot's up to where each waits for the other.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from datetime import datetime
from pathlib import Path

LINE = re.compile(r"^(\d+) +(\d\d:\d\d:\d\d\.\d+) (.*)$")


def _t(stamp: str) -> float:
    return (datetime.strptime(stamp, "%H:%M:%S.%f") - datetime(1900, 1, 1)).total_seconds()


def trace(tree: Path, scratch: Path) -> list[tuple[int, float, str]]:
    """(pid, seconds, call) of one traced run."""
    out = scratch / "run.trace"
    log = scratch / "run.mcap"
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = ["strace", "--seccomp-bpf", "-f", "-tt", "-e", "signal=none", "-o", str(out),
           "-e", "trace=execve,exit_group,bind,openat,kill,sendto,recvfrom",
           sys.executable, "-c", "import sys; from sitl.cli import main; sys.exit(main())",
           "run", str(tree / "missions" / "quick_dive_turn.csv"), "--no-progress", "--log", str(log)]
    subprocess.run(cmd, env=env, cwd=scratch, capture_output=True, check=True)
    rows = []
    for line in out.read_text().splitlines():
        m = LINE.match(line)
        if m:
            rows.append((int(m[1]), _t(m[2]), m[3]))
    return rows


def stages(rows: list[tuple[int, float, str]]) -> dict[str, float]:
    """Stage → ms from the launcher's first system call."""
    t0 = rows[0][1]
    launcher = rows[0][0]
    sim = next(p for p, _, c in rows if c.startswith("execve(") and '"-m", "sitl"' in c)
    ap = next(p for p, _, c in rows if c.startswith("execve(") and '"-m", "autopilot"' in c)
    out: dict[str, float] = {}

    def first(name: str, pid: int, pred) -> None:
        for p, t, c in rows:
            if p == pid and pred(c):
                out.setdefault(name, 1000.0 * (t - t0))
                return

    def last(name: str, pid: int, pred) -> None:
        for p, t, c in reversed(rows):
            if p == pid and pred(c):
                out[name] = 1000.0 * (t - t0)
                return

    data = lambda c: (c.startswith("sendto(3") or c.startswith("recvfrom(3")) and "EAGAIN" not in c  # noqa: E731
    first("simulator spawned", sim, lambda c: c.startswith("execve("))
    first("autopilot spawned", ap, lambda c: c.startswith("execve("))
    first("sim: vehicle file read", sim, lambda c: c.startswith("openat(") and ".toml" in c and "ENOENT" not in c)
    first("sim: numba imported", sim, lambda c: "numba/__pycache__/__init__" in c and "ENOENT" not in c)
    first("sim: scipy.optimize imported (floating equilibrium)", sim,
          lambda c: "scipy/optimize/__pycache__/__init__" in c and "ENOENT" not in c)
    first("sim: scipy.interpolate imported (fin tables)", sim,
          lambda c: "scipy/interpolate/__pycache__/__init__" in c and "ENOENT" not in c)
    first("sim: foxglove imported (log writer)", sim, lambda c: "foxglove/__pycache__/__init__" in c)
    first("launcher: numba imported", launcher, lambda c: "numba/__pycache__/__init__" in c and "ENOENT" not in c)
    first("launcher: vehicle file read", launcher, lambda c: c.startswith("openat(") and ".toml" in c and "ENOENT" not in c)
    first("autopilot: numpy imported", ap, lambda c: "numpy/__pycache__/__init__" in c and "ENOENT" not in c)
    first("sim: first kernel loaded from the cache", sim, lambda c: ".nbi" in c and "ENOENT" not in c)
    first("sim: HIL socket bound", sim, lambda c: c.startswith("bind("))
    first("sim: git rev-parse", sim, lambda c: False)
    for p, t, c in rows:
        if c.startswith("execve(") and '"git"' in c:
            out.setdefault("sim: git rev-parse", 1000.0 * (t - t0))
    first("sim: log opened", sim, lambda c: c.startswith("openat(") and ".mcap" in c and "O_TRUNC" in c)
    last("sim: last kernel loaded from the cache", sim, lambda c: ".nbc" in c and "ENOENT" not in c)
    first("autopilot: HIL socket bound", ap, lambda c: c.startswith("bind("))
    first("first lockstep exchange", sim, data)
    last("last lockstep exchange", sim, data)
    last("simulator exited", sim, lambda c: c.startswith("exit_group("))
    first("launcher: stops the autopilot", launcher, lambda c: c.startswith("kill("))
    last("autopilot exited", ap, lambda c: c.startswith("exit_group("))
    first("launcher: reads the log", launcher,
          lambda c: c.startswith("openat(") and ".mcap" in c and "O_RDONLY" in c)
    last("launcher exited", launcher, lambda c: c.startswith("exit_group("))
    return dict(sorted(out.items(), key=lambda kv: kv[1]))


_LAUNCHER_CPU = """
import resource, sys, time
from sitl.harness import launcher
from sitl.cli import build_parser
try:
    parser = build_parser("run")
except TypeError:   # a tree whose parser mounts every command
    parser = build_parser()
args = parser.parse_args(["run", sys.argv[1], "--no-progress", "--log", sys.argv[2]])
o = launcher.MissionOptions(mission=args.mission, **launcher.options_from_args(args))
launcher._prepare(o)
r = resource.getrusage(resource.RUSAGE_SELF)
print(r.ru_utime + r.ru_stime)
"""


def _idle_cpu_s(argv: list[str], env: dict[str, str], settle_s: float = 0.3, limit_s: float = 60.0) -> float:
    """CPU seconds a process has used once it waits (its CPU time stops growing for ``settle_s``):
    its start-up, up to where it waits for its peer."""
    import time

    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    tick = os.sysconf("SC_CLK_TCK")
    try:
        last, since, deadline = -1.0, time.monotonic(), time.monotonic() + limit_s
        while time.monotonic() < deadline:
            fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            cpu = (int(fields[11]) + int(fields[12])) / tick     # utime + stime
            if cpu != last:
                last, since = cpu, time.monotonic()
            elif time.monotonic() - since >= settle_s:
                return cpu
            time.sleep(0.02)
        raise RuntimeError(f"{argv[:3]} never settled")
    finally:
        proc.kill()
        proc.wait()


def startup_cpu(tree: Path, scratch: Path) -> dict[str, float]:
    """CPU ms of each process's start-up: the launcher up to the children's start (imports and
    checks), the simulator and the autopilot up to where each waits for the other."""
    import socket

    env = {**os.environ, "PYTHONPATH": str(tree), "AUV_SITL_HIL_KEY": "00" * 32}
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    mission = str(tree / "missions" / "quick_dive_turn.csv")
    launcher = subprocess.run([sys.executable, "-c", _LAUNCHER_CPU, mission, str(scratch / "l.mcap")], env=env,
                              cwd=scratch, capture_output=True, text=True, check=True)
    sim = _idle_cpu_s([sys.executable, "-m", "sitl", "--vehicle", "etv", "--hil", f"udp:127.0.0.1:{port}",
                       "--duration", "490", "--log", str(scratch / "s.mcap"), "--connect-timeout", "60"], env)
    ap = _idle_cpu_s([sys.executable, "-m", "autopilot", "--hil", f"udp:127.0.0.1:{port + 1}", "--mission", mission,
                      "--auto-arm", "--max-rpm", "2200.0", "--fin-max-deg", "15.0", "--gcs", "none",
                      "--startup-timeout", "60"], env)
    return {"launcher, before the children start": 1000.0 * float(launcher.stdout.split()[-1]),
            "simulator, up to waiting for the autopilot": 1000.0 * sim,
            "autopilot, up to waiting for the simulator": 1000.0 * ap}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tree", nargs="?", type=Path, default=Path(__file__).resolve().parent.parent)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--cpu", action="store_true", help="instead: each process's start-up CPU (min of the repeats)")
    args = ap.parse_args()
    if args.cpu:
        cpus = []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as tmp:
                cpus.append(startup_cpu(args.tree.resolve(), Path(tmp)))
        for n in cpus[0]:
            print(f"{n:50s} {min(c[n] for c in cpus):7.0f} ms CPU (min of {len(cpus)}; "
                  f"median {statistics.median(c[n] for c in cpus):.0f})")
        return
    runs = []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            runs.append(stages(trace(args.tree.resolve(), Path(tmp))))
    names = sorted(runs[0], key=lambda n: statistics.median(r.get(n, 0.0) for r in runs))
    print(f"{'stage (ms from the launcher start; median of ' + str(len(runs)) + ')':64s} {'t':>7s} {'Δ':>7s}")
    prev = 0.0
    for n in names:
        t = statistics.median(r[n] for r in runs if n in r)
        print(f"{n:64s} {t:7.0f} {t - prev:+7.0f}")
        prev = t


if __name__ == "__main__":
    main()

"""The whole commands of issue 11's table, timed side by side for this tree and others.

    auv-sitl bench --against TREE [--against TREE ...] [--repeats N] [--only NAME]... [--cold]

Each TREE is a checkout of auv-sitl (e.g. the commit before a change, exported with
``git worktree add /tmp/before <commit>``); this tree is the one ``sitl`` is imported from. Every command runs with ``PYTHONPATH=TREE`` from a
scratch directory, so each tree's own code runs (the interpreter and packages are this venv's).
Runs are interleaved (tree A, tree B, tree A, …) so that machine load hits both alike; the table
gives min / median wall seconds and the child processes' peak RSS. One warm-up run of each tree
comes first and is not counted (it fills numba's cache: a first run after a fresh install is
timed separately by ``--cold``, which empties the tree's ``__pycache__`` kernels first).
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from sitl.errors import UsageError

COMMANDS: dict[str, list[str]] = {
    "lawnmower_2h": ["run", "{tree}/missions/lawnmower_2h.csv", "--gcs", "none", "--no-progress"],
    "quick_dive_turn": ["run", "{tree}/missions/quick_dive_turn.csv", "--no-progress"],
    "openloop_2h": ["openloop", "{events}", "--out", "{scratch}/ol.csv"],
}

OPENLOOP_2H = "t,rpm,rudder_deg,elevator_deg\n0,880,0,0\n600,880,5,0\n1200,880,-5,2\n1800,880,0,-2\n" \
              "# duration_s = 7200\n# initial_depth_m = 20\n"


def _argv(name: str, tree: Path, scratch: Path) -> list[str]:
    events = scratch / "openloop_2h.csv"
    events.write_text(OPENLOOP_2H)
    return [a.format(tree=tree, scratch=scratch, events=events) for a in COMMANDS[name]]


_WRAPPER = """
import resource, subprocess, sys, time
t0 = time.perf_counter()
rc = subprocess.run([sys.executable, "-c", "import sys; from sitl.cli import main; sys.exit(main())",
                     *sys.argv[1:]]).returncode
wall = time.perf_counter() - t0
r = resource.getrusage(resource.RUSAGE_CHILDREN)
print("BENCH", rc, wall, r.ru_utime + r.ru_stime, r.ru_maxrss)
"""


def _time(tree: Path, name: str) -> tuple[float, float, int]:
    """(wall s, children's user+sys CPU s, children's peak RSS KB) of one whole command."""
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp)
        env = {**_users_environment(), "PYTHONPATH": str(tree)}
        # a fresh wrapper process per run, so that its children's peak RSS is this run's alone
        p = subprocess.run([sys.executable, "-c", _WRAPPER, *_argv(name, tree, scratch)],
                           cwd=scratch, env=env, capture_output=True, text=True)
    *_, last = p.stdout.strip().splitlines() or [""]
    if not last.startswith("BENCH "):
        raise RuntimeError(f"{tree}: {name} failed:\n{p.stdout[-1000:]}\n{p.stderr[-2000:]}")
    _, rc, wall, cpu, rss = last.split()
    if int(rc) not in (0, 1):
        raise RuntimeError(f"{tree}: {name} exited {rc}:\n{p.stderr[-2000:]}")
    return float(wall), float(cpu), int(rss)


def _users_environment() -> dict[str, str]:
    """This process's environment less the NUMBA_OPT that importing the plant set (unless the user
    set it): each tree compiles as it would for the user."""
    from sitl.plant.model import USER_NUMBA_OPT

    env = {k: v for k, v in os.environ.items() if k != "NUMBA_OPT"}
    if USER_NUMBA_OPT is not None:
        env["NUMBA_OPT"] = USER_NUMBA_OPT
    return env


def _clear_kernel_cache(tree: Path) -> None:
    for cache in (tree / "sitl" / "plant" / "__pycache__",):
        if cache.is_dir():
            for f in cache.iterdir():
                if f.suffix in (".nbi", ".nbc") or f.name.startswith("stored."):   # and sitl/plant/stored.py's
                    f.unlink()
    user_cache = Path(os.environ.get("NUMBA_CACHE_DIR", "")) if os.environ.get("NUMBA_CACHE_DIR") else None
    if user_cache and user_cache.is_dir():
        shutil.rmtree(user_cache)


def this_tree() -> Path:
    """The checkout this ``sitl`` package was imported from."""
    import sitl

    return Path(sitl.__file__).resolve().parents[1]


def compare(trees: list[Path], names: list[str], repeats: int = 3, cold: bool = False) -> None:
    """Print each command's figures for each tree: runs interleaved, one warm-up run not counted."""
    for tree in trees:
        if not (tree / "sitl").is_dir() or not (tree / "missions").is_dir():
            raise UsageError(f"--against {tree}: not a checkout of auv-sitl (no sitl/ and missions/)")
    for name in names:
        if cold:
            for tree in trees:
                _clear_kernel_cache(tree)
                wall, cpu, _ = _time(tree, name)
                print(f"{name:16s} {tree.name:20s} cold (empty kernel cache): {wall:7.2f} s wall, {cpu:7.2f} s CPU")
        for tree in trees:
            _time(tree, name)        # warm-up, not counted
        samples: dict[Path, list[tuple[float, float, int]]] = {t: [] for t in trees}
        for _ in range(repeats):
            for tree in trees:
                samples[tree].append(_time(tree, name))
        for tree in trees:
            walls = [s[0] for s in samples[tree]]
            cpus = [s[1] for s in samples[tree]]
            print(f"{name:16s} {tree.name:20s} wall min {min(walls):7.2f} s, median {statistics.median(walls):7.2f} s; "
                  f"CPU (all processes) median {statistics.median(cpus):7.2f} s; "
                  f"peak RSS of a process {max(s[2] for s in samples[tree]) / 1024:6.0f} MB", flush=True)

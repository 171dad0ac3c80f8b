"""The autopilot's CPU per HIL step: in a real two-process run, and in process on a run's datagrams.

    python bench/bench_autopilot.py run [--repeats N] [--gcs default|none] [--mission M] TREE [TREE ...]
    python bench/bench_autopilot.py replay LOG [--repeats N] [--evict-mb MB]
    python bench/bench_autopilot.py compare REFERENCE.mcap NEW.mcap [TOPIC ...]

``run`` starts the simulator and the autopilot by hand, as ``auv-sitl run MISSION`` starts them
(same flags, a signed HIL link, the default GCS endpoints unless ``--gcs none``), each with
``PYTHONPATH=TREE``; trees are interleaved. The autopilot runs through this file (``--child``),
which wraps ``autopilot.app.run`` and prints the CPU time of the serving loop (so start-up and
imports are not counted) per simulated step (0.1 s), and the CPU inside
``handle_datagram``, ``HilSocket.send`` and the receives.

``replay`` feeds the simulator datagrams of an *unsigned* run's log (``/mavlink/hil/tx``; make
one with ``run --unsigned --log L``) to a fresh ``Vehicle`` in this process and prints the CPU
per ``handle_datagram``; every reply must equal the log's ``/mavlink/hil/rx`` (the autopilot is
deterministic given its input), else it says where they differ. ``--evict-mb`` touches that many
MB between datagrams, as the simulator's step does to the caches in a real run.

``compare`` checks two runs' logs record for record: payloads by ``repr`` (so NaN slots compare),
MAVLink frames without their signature (each run's HIL key is random) and without what depends on
wall-clock timing (HEARTBEATs: the idle ones before step 0 and the copies in late answers; a frame
seen again: a resend or a late copy of an answer).
"""

from __future__ import annotations

import argparse
import base64
import os
import resource
import secrets
import subprocess
import sys
import time
from pathlib import Path

from sitl.harness.launcher import free_udp_port

PY = sys.executable
AP_ARGS = ["--auto-arm", "--max-rpm", "2200.0", "--fin-max-deg", "14.999999999999998"]   # etv, as the launcher
GCS_DEFAULT = ["--gcs", "udpout:127.0.0.1:14550", "--gcs", "udpout:127.0.0.1:14540"]
MARK = "AUTOPILOT-LOOP"


def _cpu(ru: resource.struct_rusage) -> float:
    return ru.ru_utime + ru.ru_stime


def run_trees(trees: list[Path], repeats: int, gcs: str, mission: str, unsigned: bool, log: str) -> None:
    for r in range(repeats):
        for tree in trees:
            env = dict(os.environ, PYTHONPATH=str(tree), PYTHONUNBUFFERED="1")
            if unsigned:
                env.pop("AUV_SITL_HIL_KEY", None)
            else:
                env["AUV_SITL_HIL_KEY"] = secrets.token_hex(16)
            hil = f"udp:127.0.0.1:{free_udp_port()}"
            sim = [PY, "-m", "sitl", "--vehicle", "etv", "--hil", hil, "--dt", "0.1", "--duration", "490.0",
                   "--log", log, "--seed", "0", "--noise", "on", "--quiet"]
            ap = [PY, __file__, "--child", "--hil", hil, "--mission", str(tree / mission), *AP_ARGS,
                  *(GCS_DEFAULT if gcs == "default" else ["--gcs", "none"])]
            t0 = time.monotonic()
            s = subprocess.Popen(sim, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            a = subprocess.Popen(ap, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            _, s_status, s_ru = os.wait4(s.pid, 0)
            wall = time.monotonic() - t0
            a.terminate()
            _, _, a_ru = os.wait4(a.pid, 0)
            assert a.stderr is not None
            loop = [line for line in a.stderr.read().splitlines() if line.startswith(MARK)]
            print(f"{tree} round {r}: wall {wall:.2f} s, simulator CPU {_cpu(s_ru):.2f} s (exit {s_status >> 8}), "
                  f"autopilot CPU {_cpu(a_ru):.2f} s, load {os.getloadavg()[0]:.1f}", flush=True)
            print("   ", *(loop or ["(no loop figures)"]), flush=True)


def child(argv: list[str]) -> int:
    """The autopilot (``python -m autopilot ARGS``) with its serving loop's CPU on stderr."""
    import autopilot.app as app
    from autopilot.cli import main

    serve = app.run
    clock = time.process_time

    def timed(owner: object, name: str, acc: list[float]) -> None:
        call = getattr(owner, name)

        def wrapper(*args):
            t0 = clock()
            try:
                return call(*args)
            finally:
                acc[0] += clock() - t0
                acc[1] += 1
        setattr(owner, name, wrapper)

    def run(vehicle, link, *args, **kwargs):
        parts = {name: [0.0, 0] for name in ("handle_datagram", "send", "recv", "recv_nowait")}
        timed(vehicle, "handle_datagram", parts["handle_datagram"])
        for name in ("send", "recv", "recv_nowait"):
            timed(link, name, parts[name])
        r0, t0 = resource.getrusage(resource.RUSAGE_SELF), clock()
        try:
            return serve(vehicle, link, *args, **kwargs)
        finally:
            total, r1 = clock() - t0, resource.getrusage(resource.RUSAGE_SELF)
            n = max(int(parts["handle_datagram"][1]), 1)
            steps = 1 + round(vehicle.estimate.time_usec * 1e-5) if vehicle.estimate is not None else 0
            print(f"{MARK}: {total / max(steps, 1) * 1e6:.1f} µs CPU per step ({steps} steps of 0.1 s, "
                  f"{n} datagrams with the resends; loop {total:.3f} s, "
                  f"user {r1.ru_utime - r0.ru_utime:.3f}, sys {r1.ru_stime - r0.ru_stime:.3f}); of which "
                  + ", ".join(f"{k} {v[0] / max(steps, 1) * 1e6:.1f} µs ({int(v[1])} calls)" for k, v in parts.items()),
                  file=sys.stderr, flush=True)

    app.run = run
    return main(argv)


def _datagrams(messages: list, topic: str) -> list[bytes]:
    """A log's frames of `topic` joined back into datagrams (a datagram's frames are numbered from 0)."""
    out: list[bytes] = []
    frames: list[bytes] = []
    for m in messages:
        if m.topic != topic:
            continue
        if m.data["index"] == 0 and frames:
            out.append(b"".join(frames))
            frames = []
        frames.append(base64.b64decode(m.data["frame"]))
    if frames:
        out.append(b"".join(frames))
    return out


def replay(log: str, repeats: int, evict_mb: int, mission: str) -> None:
    import numpy as np

    from autopilot.app import Vehicle
    from autopilot.cli import configure
    from sitl.log.reader import read_messages

    messages, _ = read_messages(log, ["/mavlink/hil/tx", "/mavlink/hil/rx"])
    tx, rx = _datagrams(messages, "/mavlink/hil/tx"), _datagrams(messages, "/mavlink/hil/rx")
    del messages
    rx = rx[len(rx) - len(tx):]          # the idle HEARTBEATs before step 0 (each its own datagram)
    evict = np.ones(evict_mb * 131072) if evict_mb else None
    argv = ["--hil", "udp:127.0.0.1:9", "--mission", mission, *AP_ARGS, "--gcs", "none"]
    for _ in range(repeats):
        args, params, events, items = configure(argv)
        vehicle = Vehicle(params, events, auto_arm=args.auto_arm, origin=args.origin, waypoints=items,
                          log=lambda line: None)
        replies, cpu_s = [], 0.0
        for d in tx:
            if evict is not None:
                evict += 1.0
            t0 = time.process_time()
            replies.append(vehicle.handle_datagram(d))
            cpu_s += time.process_time() - t0
        diff = next((i for i, (a, b) in enumerate(zip(replies, rx)) if a != b), None)
        same = diff is None and len(replies) == len(rx)
        print(f"{cpu_s / len(tx) * 1e6:.1f} µs CPU per handle_datagram ({len(tx)} datagrams"
              f"{f', {evict_mb} MB touched between them' if evict_mb else ''}); replies "
              + ("IDENTICAL to the log's" if same else f"DIFFERENT from the log's (first at datagram {diff})"),
              flush=True)


TOPICS = ["/sim/state", "/sim/sensors", "/sim/actuators", "/sim/forces", "/autopilot/status",
          "/mavlink/hil/rx", "/mavlink/hil/tx"]


def _records(path: str, topics: list[str]) -> dict[str, list[str]]:
    from sitl.log.reader import read_messages

    messages, _ = read_messages(path, topics)
    out: dict[str, list[str]] = {t: [] for t in topics}
    seen: set[tuple[str, bytes]] = set()
    for m in messages:
        data = dict(m.data)
        if m.topic.startswith("/mavlink/"):
            if data["msgname"] == "HEARTBEAT":
                continue
            frame = base64.b64decode(data["frame"])
            frame = frame[:-13] if frame[0] == 0xFD and frame[2] & 0x01 else frame   # the signature
            if (m.topic, frame) in seen:
                continue
            seen.add((m.topic, frame))
            data["frame"] = frame
        out[m.topic].append(f"{m.log_time_ns} {data!r}")
    return out


def compare(reference: str, new: str, topics: list[str]) -> bool:
    a, b = _records(reference, topics), _records(new, topics)
    same_all = True
    for t in topics:
        same = a[t] == b[t]
        same_all &= same
        print(f"{t}: {len(a[t])} / {len(b[t])} records, {'IDENTICAL' if same else 'DIFFERENT'}")
        if not same:
            i = next((k for k, (x, y) in enumerate(zip(a[t], b[t])) if x != y), min(len(a[t]), len(b[t])))
            print(f"    first difference at record {i}")
    return same_all


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        raise SystemExit(child(sys.argv[2:]))
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("trees", nargs="+", type=lambda t: Path(t).resolve())
    r.add_argument("--repeats", type=int, default=2)
    r.add_argument("--gcs", choices=["default", "none"], default="default")
    r.add_argument("--mission", default="missions/quick_dive_turn.csv")
    r.add_argument("--unsigned", action="store_true", help="no HIL key (a log `replay` can read)")
    r.add_argument("--log", default="/tmp/bench_autopilot.mcap")
    q = sub.add_parser("replay")
    q.add_argument("log")
    q.add_argument("--repeats", type=int, default=3)
    q.add_argument("--evict-mb", type=int, default=0)
    q.add_argument("--mission", default="missions/quick_dive_turn.csv")
    c = sub.add_parser("compare")
    c.add_argument("reference")
    c.add_argument("new")
    c.add_argument("topics", nargs="*", default=TOPICS)
    a = p.parse_args()
    if a.cmd == "compare":
        raise SystemExit(0 if compare(a.reference, a.new, a.topics) else 1)
    if a.cmd == "run":
        run_trees(a.trees, a.repeats, a.gcs, a.mission, a.unsigned, a.log)
    else:
        replay(a.log, a.repeats, a.evict_mb, a.mission)


if __name__ == "__main__":
    main()

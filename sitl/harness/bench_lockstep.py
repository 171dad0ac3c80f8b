"""Lockstep benchmark: steps/s against a minimal responder process, and the per-step cost of
physics, sensors, MAVLink and logging measured separately.

    python bench/bench_lockstep.py [--steps 2000] [--vehicle etv]     (or: auv-sitl bench)

The responder is a separate process (plain socket + one MAVLink object) that answers each step
datagram with HIL_ACTUATOR_CONTROLS + AP_STATUS echoing time_usec, caching answers to resends.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import socket
import sys
import struct
import tempfile
import time
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from auvlink.status import decode_ap_status
from sitl.plant import actuators, dynamics
from sitl import clock
from sitl.plant import state as st
from sitl.plant.environment import Environment
from sitl.sim.hil import codec
from sitl.sim.hil.transport import Datagram, UdpTransport
from sitl.log.mavframes import split_frames
from sitl.log.writer import RunLog
from sitl.plant.params import load_vehicle
from sitl.sim.runner import NullLog, RunConfig, RunLogLike, SitlRunner, run_metadata
from sitl.plant.sensors import SensorParams, SensorRngs, initial_sensor_state, sample_sensors

CONTROLS = [0.4, 0.05, 0.05, -0.1, -0.1]


HIL_SENSOR_ID = 107


def _step_time_usec(datagram: bytes) -> int | None:
    """time_usec of the step datagram's HIL_SENSOR, read from the raw frame (no CRC check: the
    cheapest possible autopilot, so that the figures show the simulator's own cost)."""
    for f in split_frames(datagram):
        if f.msgid == HIL_SENSOR_ID:
            return struct.unpack_from("<Q", f.data[10:10 + f.payload_len].ljust(8, b"\0"))[0]
    return None


def _decoded_time_usec(datagram: bytes, rx) -> int | None:
    frame, _ = codec.decode_step(datagram, rx)
    return None if frame is None else frame.time_usec


def responder(address: tuple[str, int], ready: "mp.synchronize.Event", fast: bool = True) -> None:
    """Answer every step datagram until the simulator stops sending (2 s of silence).
    ``fast=False`` decodes the whole datagram with pymavlink as a real autopilot would."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    tx, rx = codec.make_mav(1, 1), codec.make_mav(1, 1)
    status = [0.0] * 58
    sock.sendto(codec.encode_autopilot_heartbeat(tx), address)
    ready.set()
    sock.settimeout(2.0)
    cache: dict[int, bytes] = {}
    while True:
        try:
            data, src = sock.recvfrom(65535)
        except socket.timeout:
            break
        time_usec = _step_time_usec(data) if fast else _decoded_time_usec(data, rx)
        if time_usec is None:
            continue
        answer = cache.get(time_usec)
        if answer is None:
            answer = codec.encode_reply(time_usec, CONTROLS, tx, ap_status=status)
            cache = {time_usec: answer}
        sock.sendto(answer, src)
    sock.close()


class LockstepFigures(NamedTuple):
    """One lockstep run against the responder process."""

    steps_per_s: float
    wall_us: float      # wall µs per step
    cpu_us: float       # the simulator's CPU µs per step (this process only: other load hardly moves it)
    resends: int        # steps sent again after the adaptive timeout (scheduling stalls of ≥ 2 ms)


def lockstep_rate(params, env: Environment, steps: int, log_path: Path | None,
                  fast_responder: bool = True) -> LockstepFigures:
    """A full lockstep run against the responder process. The runner's per-event warnings
    (resends, stale replies) are counted, not printed: the figures say how many."""
    transport = UdpTransport("127.0.0.1", 0)
    config = RunConfig(dt_s=0.1, duration_s=steps * 0.1, connect_timeout_s=10.0)
    sp = SensorParams()
    x0 = st.make_state(pos_ned_m=(0, 0, 10.0))
    log = (RunLog(log_path, metadata={"sitl.run": run_metadata(params, env, sp, config, x0, "udp:bench")},
                  now_fn=clock.monotonic) if log_path else NullLog())
    ready = mp.Event()
    proc = mp.Process(target=responder, args=(transport.address, ready, fast_responder), daemon=True)
    proc.start()
    ready.wait(10.0)
    t0, c0 = clock.monotonic(), time.process_time()
    result = SitlRunner(params, env, sp, config, transport, log, x0=x0, warn=_ignore).run()
    wall, cpu = clock.monotonic() - t0, time.process_time() - c0
    proc.join(5.0)
    transport.close()
    if result.steps != steps:
        print(f"warning: run stopped early: {result.status.value}: {result.reason}", file=sys.stderr)
    n = max(1, result.steps)
    return LockstepFigures(result.steps / wall, wall / n * 1e6, cpu / n * 1e6, result.stats.resends)


def _ignore(message: str) -> None:
    """A runner warning in a benchmark: counted in `LinkStats`, not printed."""


def _busy(cpu_s: float) -> None:
    """Spend `cpu_s` of this process's CPU time (a stand-in for a step's work)."""
    end = time.process_time() + cpu_s
    while time.process_time() < end:
        pass


def _echo(address: tuple[str, int], n: int, work_s: float, ready: "mp.synchronize.Event") -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(address)
    ready.set()
    sock.settimeout(5.0)
    try:
        for _ in range(n):
            data, src = sock.recvfrom(65535)
            _busy(work_s)
            sock.sendto(data[:300], src)
    except socket.timeout:
        pass
    sock.close()


def handoff_us(work_us: float, n: int = 2000) -> tuple[float, float]:
    """The lockstep's floor on this machine: (wall µs per round trip, wall µs beyond the work) of
    two processes answering each other over loopback UDP with blocking receives, each spending
    `work_us` of CPU per turn (the simulator after its send, the answer before its send) — the
    simulator's overlap window and the autopilot's step. What is beyond the work is the two
    wake-ups and what the scheduler makes of them (docs/performance.md, "The floor")."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    address = probe.getsockname()
    probe.close()
    ready = mp.Event()
    proc = mp.Process(target=_echo, args=(address, n, work_us * 1e-6, ready), daemon=True)
    proc.start()
    ready.wait(10.0)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(address)
    sock.settimeout(5.0)
    payload = bytes(600)
    t0 = clock.monotonic()
    done = 0
    try:
        for done in range(1, n + 1):
            sock.send(payload)
            _busy(work_us * 1e-6)
            sock.recv(65535)
    except (socket.timeout, ConnectionRefusedError):
        done -= 1
    wall_us = (clock.monotonic() - t0) / max(1, done) * 1e6
    sock.close()
    proc.join(5.0)
    return wall_us, wall_us - work_us


class LoopTransport:
    """An in-process stand-in for `UdpTransport` and the responder: each step datagram is answered
    at once (no sockets, no second process), so a run measures the simulator's own CPU per step."""

    def __init__(self) -> None:
        self.address = ("127.0.0.1", 0)
        self.peer: tuple[str, int] | None = ("127.0.0.1", 9)
        self._tx = codec.make_mav(1, 1)
        self._pending = [codec.encode_autopilot_heartbeat(self._tx)]
        self._status = [0.0] * 58
        self.responder_cpu_s = 0.0   # CPU spent answering (the responder's share of a run)

    def set_peer(self, addr: tuple[str, int]) -> None:
        self.peer = addr

    def send(self, data: bytes) -> bool:
        c0 = time.process_time()
        t_us = _step_time_usec(data)
        if t_us is not None:
            self._pending.append(codec.encode_reply(t_us, CONTROLS, self._tx, ap_status=self._status))
        self.responder_cpu_s += time.process_time() - c0
        return True

    def has_datagram(self) -> bool:
        return bool(self._pending)

    def recv(self, timeout_s: float) -> Datagram | None:
        return Datagram(self._pending.pop(0), ("127.0.0.1", 9)) if self._pending else None

    def close(self) -> None:
        pass


def in_process_us(params, env: Environment, steps: int, log_path: Path | None) -> float:
    """CPU µs per step of a lockstep run against `LoopTransport` (includes its reply encoding)."""
    return in_process_split_us(params, env, steps, log_path)[0]


def in_process_split_us(params, env: Environment, steps: int, log_path: Path | None) -> tuple[float, float]:
    """(CPU µs per step of a lockstep run against `LoopTransport`, of which its answering)."""
    config = RunConfig(dt_s=0.1, duration_s=steps * 0.1)
    sp = SensorParams()
    x0 = st.make_state(pos_ned_m=(0, 0, 10.0))
    log = (RunLog(log_path, metadata={"sitl.run": run_metadata(params, env, sp, config, x0, "udp:bench")},
                  now_fn=clock.monotonic) if log_path else NullLog())
    transport = LoopTransport()
    c0 = time.process_time()
    # SitlRunner's `transport` is annotated as the concrete UdpTransport (sitl/sim/runner.py);
    # LoopTransport has its interface. warn_unused_ignores flags this once runner.py takes a Protocol.
    result = SitlRunner(params, env, sp, config, transport, log, x0=x0, warn=_ignore).run()  # type: ignore[arg-type]
    n = max(1, result.steps)
    return (time.process_time() - c0) / n * 1e6, transport.responder_cpu_s / n * 1e6


def per_call_us(fn: Callable[[], object], n: int) -> float:
    """CPU µs per call (process time, best of 3: robust on a shared machine)."""
    for _ in range(min(50, n)):
        fn()
    best = float("inf")
    for _ in range(3):
        t0 = time.process_time()
        for _ in range(n):
            fn()
        best = min(best, (time.process_time() - t0) / n * 1e6)
    return best


def component_costs(params, env: Environment, n: int) -> dict[str, float]:
    """µs per step of each stage of the loop body, in isolation (best of 3)."""
    h = 0.1
    x = st.make_state(pos_ned_m=(0, 0, 10.0), v_body_m_s=(1.5, 0, 0))
    u = np.array([1000.0, 0.02, 0.02, -0.03, -0.03])
    sp = SensorParams()
    rngs = SensorRngs.from_seed(0)
    s_state = initial_sensor_state(sp, rngs)
    ev = dynamics.evaluate(0.0, x, u, params, env)
    f_body = dynamics.specific_force_body(x, ev.x_dot, env)
    frame, _ = sample_sensors(0, 0.0, h, x, f_body, env, sp, s_state, rngs)
    lat, lon, _ = env.ned_to_geodetic(x[st.POS])
    truth = codec.Truth(x[st.QUAT], x[st.OMEGA], lat, lon, -10.0, st.vel_ned(x), 1.5, f_body)
    sim_tx, sim_rx, ap = codec.make_mav(), codec.make_mav(), codec.make_mav(1, 1)
    step_bytes = codec.encode_step(frame, truth, sim_tx, heartbeat=False)
    reply_bytes = codec.encode_reply(0, CONTROLS, ap, ap_status=[0.0] * 58)
    out: dict[str, float] = {}
    out["physics: sensor-path derivative"] = per_call_us(lambda: dynamics.sensor_path(x, u, params, env), n)
    out["physics: RK4 step + its evaluation"] = per_call_us(
        lambda: dynamics.step_with_evaluation(0.0, x, u, h, params, env), n)
    out["actuators"] = per_call_us(lambda: actuators.actuator_step(u, actuators.commanded_from_normalized(
        CONTROLS, params), h, params), n)
    out["sensors"] = per_call_us(lambda: sample_sensors(5, 0.5, h, x, f_body, env, sp, s_state, rngs), n)
    out["mavlink: encode step datagram"] = per_call_us(lambda: codec.encode_step(frame, truth, sim_tx,
                                                                                  heartbeat=False), n)
    out["mavlink: decode reply datagram"] = per_call_us(lambda: codec.decode_reply(reply_bytes, sim_rx), n)
    reply, _ = codec.decode_reply(reply_bytes, sim_rx)
    assert reply is not None and reply.ap_status is not None
    with tempfile.TemporaryDirectory() as tmp:
        log: RunLogLike = RunLog(Path(tmp) / "b.mcap", metadata={"sitl.run": {"bench": "1"}}, now_fn=clock.monotonic)
        counter = [0]
        log_frame = frame.to_log()
        status = decode_ap_status(reply.ap_status)

        def log_step() -> None:
            k = counter[0]
            counter[0] += 1
            t = k * h
            log.log_state(k, t, x, ev.accel_body, st.euler_rad(x), 10.0, lat, lon, st.vel_ned(x))
            log.log_forces(k, t, ev.forces)
            log.log_actuators(k, t, reply.controls, reply.mode, reply.flags, u, u)
            log.log_sensors(k, t, log_frame)
            log.log_mavlink(t, "tx", "hil", step_bytes)
            log.log_mavlink(t, "rx", "hil", reply_bytes)
            log.log_autopilot_status(k, t, status)

        out["logging: all topics of one step"] = per_call_us(log_step, n)
        out["logging: sensors to_log()"] = per_call_us(frame.to_log, n)
        log.close({"status": "bench"})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--vehicle", default="etv")
    ap.add_argument("--calls", type=int, default=500, help="calls per component timing")
    ap.add_argument("--pymavlink-responder", action="store_true",
                    help="the responder decodes each step datagram with pymavlink (slower, like a real autopilot)")
    args = ap.parse_args(argv)
    params = load_vehicle(args.vehicle)
    env = Environment()
    print(f"vehicle {params.name}, dt 0.1 s, {args.steps} lockstep steps, responder in a separate process "
          f"({'pymavlink decoding' if args.pymavlink_responder else 'minimal raw-frame responder'})")
    costs = component_costs(params, env, args.calls)
    with tempfile.TemporaryDirectory() as tmp:
        fast = not args.pymavlink_responder
        logged = lockstep_rate(params, env, args.steps, Path(tmp) / "bench.mcap", fast)
        size = (Path(tmp) / "bench.mcap").stat().st_size
    bare = lockstep_rate(params, env, args.steps, None, fast)
    print(f"lockstep, full MCAP logging : {logged.steps_per_s:8.0f} steps/s  ({logged.wall_us:7.1f} µs/step wall, "
          f"×{logged.steps_per_s * 0.1:.0f} real time at dt 0.1 s; simulator CPU {logged.cpu_us:.1f} µs/step; "
          f"log {size / args.steps:.0f} B/step; {logged.resends} resends)")
    print(f"lockstep, no logging        : {bare.steps_per_s:8.0f} steps/s  ({bare.wall_us:7.1f} µs/step wall; "
          f"simulator CPU {bare.cpu_us:.1f} µs/step; {bare.resends} resends)")
    with tempfile.TemporaryDirectory() as tmp:
        inproc_log, answer_log = in_process_split_us(params, env, args.steps, Path(tmp) / "inproc.mcap")
    inproc_nolog, answer_nolog = in_process_split_us(params, env, args.steps, None)
    print(f"in-process lockstep (no sockets): {inproc_log:7.1f} µs/step CPU with logging, {inproc_nolog:7.1f} "
          f"without  (2 h = 72,000 steps: {72000 * inproc_log * 1e-6:.0f} s of simulator CPU); of which the "
          f"in-process responder {answer_log:.1f} / {answer_nolog:.1f}")
    for work in (0.0, 150.0):
        wall, beyond = handoff_us(work)
        print(f"UDP round trip between two processes, {work:3.0f} µs CPU each side: {wall:7.1f} µs wall "
              f"({beyond:.1f} µs beyond the work)")
    print("per-step CPU cost of each stage (µs, best of 3):")
    for name, us in costs.items():
        print(f"  {name:36s} {us:8.1f}")
    loop = sum(v for k, v in costs.items() if not k.startswith("logging: sensors"))
    print(f"  {'sum of stages':36s} {loop:8.1f}   (rest of a lockstep step: UDP round trip + responder)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

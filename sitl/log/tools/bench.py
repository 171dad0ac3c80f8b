"""`python -m sitl.log.tools.bench` (`auv-sitl logbench`): logging cost per step, read rate
(messages/s) and replay pacing error at ×1, ×10, ×100 on loopback UDP (a few seconds)."""

from __future__ import annotations

import argparse
import itertools
import socket
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from sitl import clock
from sitl.log import reader as R
from sitl.log.tools import replay
from sitl.log.tools._common import EXIT_OK, guarded, standalone_main
from sitl.log.writer import RunLog

FORCE_GROUPS = ("hydrostatics", "fins", "propeller", "damping", "coriolis", "contact", "total")


def _status_columns() -> tuple[str, ...]:
    """The AP_STATUS slots the report keeps; none in a tree before the report columns (the
    before/after comparison), where any names do."""
    try:
        from sitl.log.columns import STATUS_COLUMNS
    except ImportError:
        return ()
    return STATUS_COLUMNS


@dataclass(frozen=True)
class WriteBench:
    writer: str
    steps: int
    messages: int
    us_per_step: float           # CPU of the whole process (all threads), median of the repeats
    us_per_step_min: float
    bytes_per_step: float
    caller_us_per_step: float    # CPU of the calling thread alone (the simulator's), median


class McapSink:
    """The `mcap` package's public `Writer` behind `RunLog` (for comparison with the default
    `SdkSink`): zstd chunks, protobuf channels registered with their FileDescriptorSets."""

    def __init__(self, dest: str | BinaryIO, chunk_size: int) -> None:
        from mcap.writer import CompressionType, Writer

        self._stream: BinaryIO = open(dest, "wb") if isinstance(dest, str) else dest
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="auv-sitl logbench")

    def channel(self, topic: str, schema_name: str, schema_data: bytes) -> Callable[..., None]:
        sid = self._writer.register_schema(schema_name, "protobuf", schema_data)
        cid = self._writer.register_channel(topic, "protobuf", sid)
        sequence = itertools.count(1)
        add = self._writer.add_message

        def log(data: bytes, *, log_time: int) -> None:
            add(cid, log_time, data, log_time, next(sequence))

        return log

    def metadata(self, name: str, values: dict[str, str]) -> None:
        self._writer.add_metadata(name, dict(values))

    def attachment(self, name: str, media_type: str, data: bytes) -> None:
        self._writer.add_attachment(0, 0, name, media_type, data)

    def flush(self) -> None:
        self._writer.flush()

    def finish(self) -> None:
        self._writer.finish()
        self._stream.close()


def sensor_record(x: np.ndarray) -> dict[str, object]:
    """A `/sim/sensors` record shaped like `SensorFrame.to_log()` (IMU, magnetometer, barometer,
    DVL; no GPS fix under water), Python floats as the sensor model gives them."""
    v = x.tolist()
    return {
        "imu": {"accel_m_s2": v[0:3], "gyro_rad_s": v[3:6], "accel_bias_m_s2": v[6:9], "gyro_bias_rad_s": v[9:12],
                "updated": True},
        "mag": {"field_gauss": v[1:4], "updated": True},
        "baro": {"abs_pressure_hpa": 1013.25 + v[0], "pressure_alt_m": -v[1], "temperature_c": 12.0, "updated": True},
        "fields_updated": 0x1BFF,
        "gps": {"valid": False},
        "dvl": {"valid": True, "v_body_m_s": v[4:7], "sigma_m_s": 0.01, "altitude_m": 20.0},
        "altimeter": {"valid": False},
        "noise": {"accel_m_s2": v[0:3], "gyro_rad_s": v[3:6], "mag_gauss": v[6:9], "abs_pressure_hpa": v[9:10]},
    }


def _step_inputs(steps: int, seed: int) -> list[tuple[Any, ...]]:
    """Per step: the arguments of each `log_*` call, made before timing."""
    from pymavlink.dialects.v20 import common as m2

    rng = np.random.default_rng(seed)
    mav = m2.MAVLink(None, srcSystem=1, srcComponent=51)
    tx = (m2.MAVLink_hil_state_quaternion_message(0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0).pack(mav)
          + m2.MAVLink_hil_sensor_message(0, 0, 0, -9.81, 0, 0, 0, 0.2, 0, 0.4, 1013, 0, 0, 10, 0x1BFF, 0).pack(mav))
    rx = m2.MAVLink_hil_actuator_controls_message(0, [0.5] * 16, 129, 1).pack(mav)
    xs = rng.normal(size=(steps, 13))
    small = rng.normal(size=(steps, 6))
    # AP_STATUS has 58 slots, among them the ones the report keeps
    kept = _status_columns()
    names = (*kept, *(f"slot_{i}" for i in range(58 - len(kept))))
    status = {name: float(i) for i, name in enumerate(names)}
    return [(k * 0.1, tx, rx, xs[k], small[k], xs[k, :3], xs[k, 7:10], {g: small[k] for g in FORCE_GROUPS},
             [0.5] * 16, small[k, :5], sensor_record(xs[k]), status) for k in range(steps)]


def _write_once(path: Path, inputs: list[tuple[Any, ...]], sink: object | None) -> tuple[float, float, int]:
    """(process CPU s, calling thread's CPU s, messages) of one run, with the runner's clock."""
    kwargs: dict[str, Any] = {"sink": sink} if sink is not None else {}
    log = RunLog(path, metadata={"sitl.run": {"bench": "1"}}, now_fn=clock.monotonic, **kwargs)
    t0, c0 = time.process_time(), time.thread_time()
    for k, (t, tx, rx, x, small, euler, vel_ned, forces, controls, u, sensors, status) in enumerate(inputs):
        log.log_mavlink(t, "tx", "hil", tx)
        log.log_mavlink(t, "rx", "hil", rx)
        log.log_state(k, t, x, small, euler, 1.0, 47.6, -122.3, vel_ned)
        log.log_forces(k, t, forces)
        log.log_actuators(k, t, controls, 129, 1, u, u)
        log.log_sensors(k, t, sensors)
        log.log_autopilot_status(k, t, status)
    log.close({"status": "bench"})
    return time.process_time() - t0, time.thread_time() - c0, sum(log.message_counts.values())


def writers() -> dict[str, object | None]:
    """The MCAP writers this tree's RunLog can use, by name (None: its only one)."""
    import inspect

    if "sink" not in inspect.signature(RunLog).parameters:
        return {"RunLog": None}
    from sitl.log.writer import SdkSink

    return {"foxglove-sdk": SdkSink, "mcap Writer": McapSink}


def bench_write(path: Path, steps: int, seed: int = 1, repeats: int = 3,
                writer: str | None = None) -> WriteBench:
    """A per-step bundle like the runner's (state, forces, actuators, sensors, AP status, one HIL
    datagram each way) with values made beforehand, so only logging is timed (CPU time of the
    process, which includes the writer's own threads, and of the calling thread); median and
    minimum of `repeats` runs, close included."""
    inputs = _step_inputs(steps, seed)
    name, sink = next(iter(writers().items())) if writer is None else (writer, writers()[writer])
    runs = [_write_once(path, inputs, sink) for _ in range(max(1, repeats))]
    cpu = sorted(r[0] for r in runs)
    caller = sorted(r[1] for r in runs)
    return WriteBench(name, steps, runs[0][2], cpu[len(cpu) // 2] / steps * 1e6, cpu[0] / steps * 1e6,
                      path.stat().st_size / steps, caller[len(caller) // 2] / steps * 1e6)


def bench_read(path: Path) -> tuple[float, float, int]:
    """(raw iterate msg/s, iterate + decode msg/s, messages), wall time."""
    t0 = time.perf_counter()
    s = R.scan(path, lambda *a: None)
    raw = time.perf_counter() - t0
    t0 = time.perf_counter()
    msgs, _ = R.read_messages(path)
    dec = time.perf_counter() - t0
    return s.messages / raw, len(msgs) / dec, s.messages


def bench_pacing(speed: float, sim_s: float, rate_hz: float = 20.0) -> replay.ReplayStats:
    """Replay `sim_s` of frames at `rate_hz` sim to a loopback socket at ×speed."""
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sink.bind(("127.0.0.1", 0))
    n = int(sim_s * rate_hz) + 1
    frames = [replay.Frame(int(i / rate_hz * 1e9), b"\xfd" + bytes(40)) for i in range(n)]
    try:
        with replay.UdpSender(*sink.getsockname()) as send:
            return replay.replay(frames, send, speed=speed)
    finally:
        sink.close()


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("logbench", help="benchmark log writing, reading and replay pacing")
    p.add_argument("--steps", type=int, default=3000, help="steps in the write/read benchmark (default 3000)")
    p.add_argument("--repeats", type=int, default=3, help="write runs per writer; median and min shown (default 3)")
    p.add_argument("--pacing-wall-s", type=float, default=1.0, help="wall seconds per pacing run (default 1)")
    p.set_defaults(func=run)
    return p


@guarded
def run(args: argparse.Namespace) -> int:
    """Run the benchmarks and print a table."""
    out = sys.stdout
    with tempfile.TemporaryDirectory(prefix="auv_sitl_logbench_") as d:
        path = Path(d) / "bench.mcap"
        for name in writers():
            w = bench_write(path, max(args.steps, 10), repeats=args.repeats, writer=name)
            print(f"write ({w.writer}): {w.steps} steps, {w.messages} messages, {w.us_per_step:.1f} µs CPU/step "
                  f"(min {w.us_per_step_min:.1f}; the caller's thread {w.caller_us_per_step:.1f}), "
                  f"{w.bytes_per_step:.0f} B/step "
                  f"({w.bytes_per_step * 36000 / 1e6:.1f} MB/h at 10 Hz)", file=out)
        bench_write(path, max(args.steps, 10), repeats=1)      # the default writer's file, for reading
        raw, dec, n = bench_read(path)
        print(f"read:  {n} messages, {raw / 1e3:.0f}k msg/s raw, {dec / 1e3:.0f}k msg/s decoded", file=out)
    print("replay pacing (loopback UDP, 20 frames per sim second):", file=out)
    for speed in (1.0, 10.0, 100.0):
        s = bench_pacing(speed, args.pacing_wall_s * speed)
        print(f"  ×{speed:<5g} {s.frames_sent:5d} frames in {s.wall_s:.3f} s: achieved ×{s.achieved_speed:.3f}, "
              f"lateness p50 {s.lateness_percentile_ms(50):.3f} ms, p99 {s.lateness_percentile_ms(99):.3f} ms, "
              f"max {max(s.lateness_s) * 1e3:.3f} ms", file=out)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    return standalone_main("logbench", add_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())

"""`RunLog`: one MCAP file per SITL run, on the simulation-time axis (docs/logging.md).

Every message is protobuf: our own `auv_sitl.*` messages (`sitl.log.schemas`, the fixed-width
physics ones encoded by `sitl.log.wire`) and Foxglove's well-known ones with the schemas
`foxglove-sdk` ships. The file is written by `foxglove-sdk`'s MCAP writer (Rust, public API;
`SdkSink`), zstd chunks closed periodically (`flush`) so a crash loses at most one flush
interval. `log_time = round(t_s * 1e9)` ns of simulation time, so two runs with the same inputs
write identical files. Non-finite physics values are never written: the message is dropped and
an ERROR goes to `/log`. The report's columns (`sitl.log.columns`) are attached in blocks.
"""

from __future__ import annotations

import atexit
import collections
import math
import os
import platform
import re
import struct
import subprocess
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from functools import lru_cache
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any, BinaryIO, Protocol

import numpy as np

from sitl.errors import SitlError
from sitl.log import columns as C
from sitl.log import schemas as S
from sitl.log import block, viz, wire
from sitl.log.mavframes import msg_name, split_frames
from sitl.plant.params import VehicleParams

DEFAULT_CHUNK_SIZE = 1024 * 1024
DEFAULT_FLUSH_EVERY_STEPS = 50
TRACK_MAX_POSES = 300
NS_PER_S = 1_000_000_000
TRAJECTORY_BLOCK_ROWS = 4096   # rows `log_trajectory` encodes at once
BLOCK_MAX_STEPS = 256          # with a clock: steps queued before their block is handed over
BLOCK_INTERVAL_S = 0.2         # ... or this much wall time: the live view's latency
MAX_WAITING_BLOCKS = 2         # blocks handed over and not yet written (`write_until`)
VECTOR_MIN_ROWS = 16           # fewer rows of a topic in a block: encoded row by row (numpy's set-up costs more)
_ARMED_FLAG = block.ARMED_FLAG
N_CONTROLS = block.N_CONTROLS

_SQRT_HALF = math.sqrt(0.5)
# enu -> ned: 180 deg about (1, 1, 0)/sqrt(2); NED (1, 2, 3) is ENU (2, 1, -3).
_ENU_TO_NED = {
    "parent_frame_id": "enu",
    "child_frame_id": "ned",
    "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
    "rotation": {"x": _SQRT_HALF, "y": _SQRT_HALF, "z": 0.0, "w": 0.0},
}


class LogWriteError(SitlError, OSError):
    """The log file could not be written (one-line message naming the file)."""


def sim_time_ns(t_s: float) -> int:
    """MCAP log time of sim time `t_s`: integer nanoseconds, `round(t_s * 1e9)`."""
    return int(round(t_s * 1e9))


@lru_cache(maxsize=1)
def _git_sha() -> str:
    env = os.environ.get("AUV_SITL_GIT_SHA")
    if env:
        return env.strip()
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
            text=True, timeout=2.0, check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    sha = out.stdout.strip()
    return sha if out.returncode == 0 and len(sha) == 40 else "unknown"


def _dist_version(name: str) -> str:
    try:
        return importlib_metadata.version(name)
    except importlib_metadata.PackageNotFoundError:
        return "not installed"


@lru_cache(maxsize=1)
def versions_metadata() -> dict[str, str]:
    """`sitl.versions`: interpreter, library and package versions and the git commit."""
    out = {"python": platform.python_version(), "os": f"{platform.system()} {platform.machine()}"}
    for dist in ("auv-sitl", "numpy", "scipy", "pymavlink", "foxglove-sdk", "protobuf", "mcap"):
        out[dist] = _dist_version(dist)
    out["git_sha"] = _git_sha()
    return out


def _nonfinite_paths(names: Sequence[str], values: Sequence[float]) -> list[str]:
    return [n for n, v in zip(names, values) if not math.isfinite(v)]


def _all_finite(values: list[float]) -> bool:
    """True when every value is finite. A NaN or ±inf makes the sum non-finite; a finite sum
    that overflows is told apart by the element-wise test."""
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


def _floats(v: Any, n: int) -> list[float]:
    """`v` as a list of `n` Python floats (numpy float64 arrays without a copy through numpy)."""
    if type(v) is np.ndarray and v.dtype == np.float64 and v.shape == (n,):
        return v.tolist()
    return np.asarray(v, dtype=float).reshape(n).tolist()


def _groups(forces: Any) -> list[float]:
    """The seven (6,) wrenches of a ForceGroups (attributes) or a mapping, concatenated."""
    get = forces.__getitem__ if isinstance(forces, Mapping) else forces.__getattribute__
    flat = np.concatenate([get(g) for g in S.FORCE_GROUPS])
    if flat.shape != (len(S.FORCE_GROUPS) * 6,):
        raise ValueError(f"forces: expected seven (6,) wrenches, got {flat.size} values of shape {flat.shape}")
    return flat.astype(float, copy=False).tolist()


class Sink(Protocol):
    """Where the MCAP records go (the writer library behind `RunLog`). `channel` registers a
    protobuf channel and returns its `log(data, *, log_time)` (integer ns)."""

    def channel(self, topic: str, schema_name: str, schema_data: bytes) -> Callable[..., None]: ...
    def metadata(self, name: str, values: Mapping[str, str]) -> None: ...
    def attachment(self, name: str, media_type: str, data: bytes) -> None: ...
    def flush(self) -> None: ...
    def finish(self) -> None: ...


class SdkSink:
    """`foxglove-sdk`'s MCAP writer on a context of its own (so each log has its own channels;
    a live server can join the same context). zstd single-threaded: deterministic bytes."""

    def __init__(self, dest: str | BinaryIO, chunk_size: int) -> None:
        import foxglove
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        self._foxglove = foxglove
        self.context = foxglove.Context()
        options = MCAPWriteOptions(compression=MCAPCompression.Zstd, chunk_size=chunk_size, compression_threads=0,
                                   compression_level=1)
        self._writer = foxglove.open_mcap(dest, allow_overwrite=True, context=self.context, writer_options=options)
        self._channels: list[Any] = []

    def channel(self, topic: str, schema_name: str, schema_data: bytes) -> Callable[..., None]:
        schema = self._foxglove.Schema(name=schema_name, encoding="protobuf", data=schema_data)
        ch = self._foxglove.Channel(topic, schema=schema, message_encoding="protobuf", context=self.context)
        self._channels.append(ch)
        return ch.log

    def metadata(self, name: str, values: Mapping[str, str]) -> None:
        self._writer.write_metadata(name, dict(values))

    def attachment(self, name: str, media_type: str, data: bytes) -> None:
        self._writer.attach(log_time=0, create_time=0, name=name, media_type=media_type, data=data)

    def flush(self) -> None:
        self._writer.flush()

    def finish(self) -> None:
        self._writer.close()
        for ch in self._channels:
            ch.close()


SinkFactory = Callable[[Any, int], Sink]


class _Encoders:
    """The fixed-width layouts of the per-step messages (built once per process)."""

    def __init__(self) -> None:
        self.state = wire.FixedLayout(S.own_descriptor("State"))
        self.forces = wire.FixedLayout(S.own_descriptor("Forces"))
        self.actuators = wire.FixedLayout(S.own_descriptor("Actuators"), {"controls": N_CONTROLS})
        self.actuators_no_controls = wire.FixedLayout(S.own_descriptor("Actuators"))
        self.sensors = S.own_type("Sensors")


@lru_cache(maxsize=1)
def _encoders() -> _Encoders:
    return _Encoders()


def _foxglove_schema(name: str) -> tuple[str, bytes]:
    """(schema name, FileDescriptorSet) of a Foxglove well-known message, from foxglove-sdk."""
    from foxglove import messages

    schema = getattr(messages, name).get_schema()
    return schema.name, bytes(schema.data)


_FIELD_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")   # a protobuf field name
_FOXGLOVE_TOPICS = {"/tf": "FrameTransforms", "/viz/track": "SceneUpdate", "/location": "LocationFix", "/log": "Log"}
# Registered when first written: the body needs the vehicle, the estimate an autopilot (sitl.log.viz).
_FOXGLOVE_LATER = {"/viz/vehicle": "SceneUpdate", "/viz/vehicle_estimate": "SceneUpdate",
                   "/viz/estimate": "FrameTransform"}


class _TfEncoder:
    """/tf (`foxglove.FrameTransforms`): the static `enu -> ned` and `ned -> base_link` at the
    state's pose, both stamped with the log time. One message is kept and only its changing
    fields are set each step (5 µs less than building it anew); `encode_rows` writes the same
    bytes for a whole trajectory."""

    def __init__(self, cls: Any) -> None:
        self._msg = cls(transforms=[_ENU_TO_NED, {"parent_frame_id": "ned", "child_frame_id": "base_link"}])
        static, pose = self._msg.transforms
        self._stamps = (static.timestamp, pose.timestamp)
        self._translation, self._rotation = pose.translation, pose.rotation
        # The same bytes for many rows (`encode_rows`): FrameTransforms.transforms, the static
        # transform then the pose, each its timestamp (field 1, set: written even when zero),
        # its constant fields, then (the pose) translation and rotation.
        transform = type(static)
        d = transform.DESCRIPTOR.fields_by_name

        def sub(name: str, leaves: dict[str, tuple[str, str]]) -> wire.Part:
            f = d[name].message_type.fields_by_name
            return ("message", d[name].number, sorted(((kind, f[leaf].number, column) for leaf, (kind, column)
                                                       in leaves.items()), key=lambda p: p[1]))

        stamp = sub("timestamp", {"seconds": ("varint", "seconds"), "nanos": ("varint", "nanos")})
        assert d["timestamp"].number < min(f.number for f in transform.DESCRIPTOR.fields if f.name != "timestamp")
        assert d["translation"].number < d["rotation"].number
        pose_frames = transform(parent_frame_id="ned", child_frame_id="base_link").SerializeToString()
        self._rows_parts: list[wire.Part] = [
            ("message", 1, [stamp, ("const", transform(**_ENU_TO_NED).SerializeToString())]),
            ("message", 1, [stamp, ("const", pose_frames),
                            sub("translation", {k: ("double", k) for k in "xyz"}),
                            sub("rotation", {k: ("double", f"q{k}") for k in "xyzw"})]),
        ]

    def encode_rows(self, ns: np.ndarray, x: np.ndarray) -> list[bytes]:
        """`encode` of many rows at once (`wire.encode_implicit_rows`): log times (n,), states (n, 13)."""
        sec, nsec = np.divmod(np.asarray(ns, dtype=np.int64), NS_PER_S)
        cols = {"seconds": sec, "nanos": nsec, "x": x[:, 0], "y": x[:, 1], "z": x[:, 2],
                "qw": x[:, 3], "qx": x[:, 4], "qy": x[:, 5], "qz": x[:, 6]}
        return wire.encode_implicit_rows(self._rows_parts, cols, len(sec))

    def encode(self, ns: int, xs: list[float]) -> bytes:
        sec, nsec = divmod(ns, NS_PER_S)
        for stamp in self._stamps:
            stamp.seconds, stamp.nanos = sec, nsec
        tr, rot = self._translation, self._rotation
        tr.x, tr.y, tr.z = xs[0:3]
        rot.w, rot.x, rot.y, rot.z = xs[3:7]
        return self._msg.SerializeToString()


class _MavlinkEncoder:
    """`auv_sitl.MavlinkFrame` of one topic: the fixed-width header fields in one pack, then the
    topic's constant `link` and `direction`, the message name and the frame bytes as LEN fields."""

    HEADER = ("t_s", "index", "version", "seq", "sysid", "compid", "msgid", "len")

    def __init__(self, link: str, direction: str) -> None:
        d = S.own_descriptor(S.MAVLINK_MESSAGE)
        number = {f.name: f.number for f in d.fields}
        self._header = wire.FixedLayout(d, only=self.HEADER)
        self._constant = (wire.length_delimited(number["link"], link.encode())
                          + wire.length_delimited(number["direction"], direction.encode()))
        self._name_number, self._frame_number = number["msgname"], number["frame"]
        self._names: dict[int, bytes] = {}

    def encode(self, t_s: float, index: int, f: Any) -> bytes:
        name = self._names.get(f.msgid)
        if name is None:
            name = self._names[f.msgid] = self._constant + wire.length_delimited(self._name_number,
                                                                                 msg_name(f.msgid).encode())
        header = self._header.encode((t_s, index, f.version, f.seq, f.sysid, f.compid, f.msgid, f.payload_len))
        return header + name + wire.length_delimited(self._frame_number, f.data)


QueuedCall = tuple[block.Kind, tuple[Any, ...]]


class _Backlog:
    """The blocks handed over and not yet written, written in order by the caller in its waits
    (`write_until`), one record at a time. When more than `MAX_WAITING_BLOCKS` wait, a hand-over
    writes them first (a slower writer slows the run instead of holding more unwritten steps)."""

    def __init__(self, records: Callable[[list[QueuedCall], bool], Iterator[None]]) -> None:
        self._records = records          # a block's work, a record per `next`
        self._blocks: collections.deque[tuple[list[QueuedCall], bool]] = collections.deque()
        self._current: Iterator[None] | None = None

    def put(self, calls: list[QueuedCall], close_chunk: bool) -> None:
        self._blocks.append((calls, close_chunk))
        if len(self._blocks) > MAX_WAITING_BLOCKS:
            self.drain()

    def write_until(self, busy: Callable[[], bool]) -> bool:
        """Write records until `busy()` is true (asked before each) or nothing is left; True when
        it wrote any."""
        wrote = False
        while self._current is not None or self._blocks:
            if busy():
                return wrote
            wrote = True
            if self._current is None:
                self._current = self._records(*self._blocks.popleft())
            try:
                next(self._current)
            except StopIteration:
                self._current = None
            except BaseException:
                self._current = None    # the block's remaining records are lost with the error
                raise
        return wrote

    def drain(self) -> None:
        """Write every block handed over."""
        self.write_until(_never_busy)


def _never_busy() -> bool:
    return False


class RunLog:
    """The MCAP log of one run. Call the `log_*` methods per step, then `close(result)`.

    `metadata` maps record names (`sitl.run`, ...) to str -> str dicts; `attachments` are
    (name, media_type, bytes). `now_fn` is an injected wall clock (seconds) for the periodic
    flush every `flush_interval_s`; without it the log flushes every `flush_every_steps` steps.
    `sink` chooses the MCAP writer library (default `SdkSink`; the benchmark compares others).

    The per-step calls are queued (`sitl.log.block`) and written a block of steps at a time,
    before a step's state: without a clock every `flush_every_steps` steps, on the caller's
    thread (then the chunk is closed: deterministic chunks); with one, every `BLOCK_INTERVAL_S`
    of wall time or `BLOCK_MAX_STEPS` steps, into a backlog that the caller writes while it
    waits (`write_until`), or that is written when more than `MAX_WAITING_BLOCKS` are in it, at
    `sync`, `flush` and `close`. Numpy arrays passed in are
    copied; mappings, lists and frames are read when the block is written, so pass ones that are
    not changed afterwards (the runner's are new each step). A value the writer cannot encode
    raises from the call that writes its block (`write_until`, a hand-over, `sync`, `flush` or
    `close`).
    """

    def __init__(
        self,
        path: Path | str | BinaryIO,
        *,
        metadata: Mapping[str, Mapping[str, str]],
        attachments: Sequence[tuple[str, str, bytes]] = (),
        now_fn: Callable[[], float] | None = None,
        flush_interval_s: float = 2.0,
        flush_every_steps: int = DEFAULT_FLUSH_EVERY_STEPS,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        track_max_poses: int = TRACK_MAX_POSES,
        sink: SinkFactory = SdkSink,
        vehicle: VehicleParams | None = None,
    ) -> None:
        if not (flush_interval_s > 0) or flush_every_steps < 1 or chunk_size < 1 or track_max_poses < 2:
            raise ValueError("flush_interval_s > 0, flush_every_steps >= 1, chunk_size >= 1, track_max_poses >= 2")
        meta = {name: dict(values) for name, values in metadata.items()}
        for name, values in meta.items():
            for k, v in values.items():
                if not isinstance(k, str) or not isinstance(v, str):
                    raise TypeError(f"metadata {name!r} key {k!r}: keys and values must be str, got {type(v).__name__}")
        meta["sitl.versions"] = {**versions_metadata(), **meta.get("sitl.versions", {})}
        meta["sitl.log"] = {
            "schema_version": S.SCHEMA_VERSION,
            "encoding": "protobuf (auv_sitl.* and foxglove.* schemas as FileDescriptorSets)",
            "time_base": "log_time = publish_time = round(t_s * 1e9) ns of simulation time from the run start",
            "frames": "world NED, body FRD, quaternion w-first Hamilton body->NED; Foxglove display frame 'enu'",
            "sequence": "the writer's per-channel counter; the physics step is the messages' step field",
            "report_columns": f"attachments {C.REPORT_PREFIX}*.pb, the last one final",
        }

        self._owns_stream = not hasattr(path, "write")
        if self._owns_stream:
            self.path = Path(path)  # type: ignore[arg-type]
            dest: Any = str(self.path)
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                open(self.path, "wb").close()     # the OS's one-line reason if it cannot be created
            except OSError as e:
                raise LogWriteError(f"{self.path}: cannot create log: {e.strerror or e}") from None
        else:
            stream_name = getattr(path, "name", None)
            self.path = Path(stream_name) if isinstance(stream_name, str) else Path("<stream>")
            dest = path

        self._now_fn = now_fn
        self._flush_interval_s = float(flush_interval_s)
        self._flush_every_steps = int(flush_every_steps)
        self._track_max = int(track_max_poses)
        self._closed = False
        self._counts: dict[str, int] = collections.defaultdict(int)
        self._channels: dict[str, Any] = {}
        self._steps_since_flush = 0
        self._open_chunk_max_ns = 0
        self._last_flush_wall = now_fn() if now_fn is not None else 0.0
        self._queue: list[QueuedCall] = []
        self._queued_steps = 0
        self._block_start_wall = self._last_flush_wall
        self._block_interval_s = min(BLOCK_INTERVAL_S, self._flush_interval_s / 4)
        # a record waits at most a block interval in the queue and MAX_WAITING_BLOCKS more in the
        # backlog, then at most this in the open chunk: flush_interval_s in all
        self._chunk_interval_s = self._flush_interval_s - (1 + MAX_WAITING_BLOCKS) * self._block_interval_s
        self._backlog: _Backlog | None = None
        self._last_second = -1
        self._vehicle = vehicle
        self._again: dict[str, bytes] = {}     # topic -> the message repeated (the bodies)
        self._estimate: viz.EstimateTransform | None = None
        self._next_estimate_ns = 0
        self._warned: set[str] = set()
        self._last_step = -1
        self._enc = _encoders()
        self._status_fields: tuple[str, ...] | None = None
        self._status_layout: wire.FixedLayout | None = None
        self._columns = C.ColumnStore()
        self._column_blocks = 0
        self._fox = {}
        for topic, message in _FOXGLOVE_TOPICS.items():
            schema_name, fds = _foxglove_schema(message)
            self._fox[topic] = S.message_type(fds, schema_name)
        self._tf = _TfEncoder(self._fox["/tf"])
        self._track = viz.TrackLine(self._fox["/viz/track"], self._track_max)
        self._mavlink: dict[str, _MavlinkEncoder] = {}

        try:
            self._sink = sink(dest, chunk_size)
            for name, values in meta.items():
                self._sink.metadata(name, values)
            for name, media_type, data in attachments:
                self._sink.attachment(name, media_type, bytes(data))
            own = S.file_descriptor_set(S.AUV_SITL_FILE)
            for topic, msg in S.TOPIC_MESSAGES.items():
                self._channels[topic] = self._sink.channel(topic, f"{S.PACKAGE}.{msg}", own)
            for topic, name in _FOXGLOVE_TOPICS.items():
                self._channels[topic] = self._sink.channel(topic, *_foxglove_schema(name))
            if vehicle is not None:
                self._write_body("/viz/vehicle", 0, viz.vehicle_scene(vehicle))
            if now_fn is not None:
                self._backlog = _Backlog(self._block_records)
        except OSError as e:
            raise LogWriteError(f"{self.path}: cannot write log: {e.strerror or e}") from None
        except Exception as e:  # noqa: BLE001 - the SDK's own errors (e.g. FoxgloveError) in one line
            raise LogWriteError(f"{self.path}: cannot write log: {e}") from None
        atexit.register(self._atexit)

    # --- plumbing ---------------------------------------------------------------------------
    def _write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        if self._closed:
            raise RuntimeError(f"{self.path}: log already closed")
        self._channels[topic](data, log_time=log_time_ns)
        self._counts[topic] += 1
        if log_time_ns > self._open_chunk_max_ns:
            self._open_chunk_max_ns = log_time_ns

    def _write_dict(self, topic: str, log_time_ns: int, payload: Mapping[str, Any]) -> None:
        self._write(topic, log_time_ns, self._fox[topic](**payload).SerializeToString())

    def _later_channel(self, topic: str) -> Any:
        """The message class of a `_FOXGLOVE_LATER` topic, its channel registered on first use."""
        if topic not in self._channels:
            schema_name, fds = _foxglove_schema(_FOXGLOVE_LATER[topic])
            self._fox[topic] = S.message_type(fds, schema_name)
            self._channels[topic] = self._sink.channel(topic, schema_name, fds)
        return self._fox[topic]

    def _write_body(self, topic: str, log_time_ns: int, scene: Mapping[str, Any]) -> None:
        """A body's SceneUpdate, written again every `viz.TRACK_HISTORY_EVERY_S` (for live clients
        that join later)."""
        data = self._later_channel(topic)(**scene).SerializeToString()
        self._write(topic, log_time_ns, data)
        self._again[topic] = data

    def _error(self, t_s: float, text: str) -> None:
        self._put_event(t_s, "error", text)

    def _warn_once(self, key: str, t_s: float, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self._put_event(t_s, "warning", text)

    def _maybe_flush(self) -> None:
        """Close the chunk when due (`_clock_due`), or every `flush_every_steps` steps without a clock."""
        # Never close a chunk holding only log_time 0: its start/end 0 could read as "empty".
        if self._open_chunk_max_ns == 0:
            return
        if self._clock_due() if self._now_fn is not None else self._steps_since_flush >= self._flush_every_steps:
            self._flush_chunk()

    def _clock_due(self) -> bool:
        """True (and the interval restarted) when the chunk interval (`flush_interval_s` less the
        queue's and the backlog's block intervals) has passed since the last flush."""
        assert self._now_fn is not None
        now = self._now_fn()
        if now - self._last_flush_wall < self._chunk_interval_s:
            return False
        self._last_flush_wall = now
        return True

    # --- the step block ---------------------------------------------------------------------
    def _enqueue(self, kind: block.Kind, args: tuple[Any, ...]) -> None:
        if self._closed:
            raise RuntimeError(f"{self.path}: log already closed")
        self._queue.append((kind, args))

    def _block_due(self) -> bool:
        """With a clock every `BLOCK_INTERVAL_S` of wall time or `BLOCK_MAX_STEPS` steps (the
        fixed-width topics are encoded for a block at once); without one every
        `flush_every_steps` steps."""
        if self._queued_steps == 0:
            return False
        if self._backlog is None:
            return self._queued_steps >= self._flush_every_steps
        assert self._now_fn is not None   # a backlog is made with a clock
        return (self._queued_steps >= BLOCK_MAX_STEPS
                or self._now_fn() - self._block_start_wall >= self._block_interval_s)

    def _hand_over(self) -> None:
        """The queued calls to the backlog, with whether to close the chunk after them (the
        clock is read now, when the block is made); without a clock, written now."""
        calls, self._queue = self._queue, []
        self._queued_steps = 0
        if self._backlog is not None:
            assert self._now_fn is not None
            self._block_start_wall = self._now_fn()
            self._backlog.put(calls, self._clock_due())
        else:
            for _ in self._calls_written(calls):
                pass
            self._maybe_flush()

    def _drain(self) -> None:
        """Every call so far written."""
        self._hand_over()
        if self._backlog is not None:
            self._backlog.drain()

    def write_until(self, busy: Callable[[], bool]) -> bool:
        """Write the steps handed over so far, a record at a time, until `busy()` is true (asked
        before each record) or all are written; True when it wrote any. The simulator calls it
        while it waits for the autopilot's answer, with "a datagram has arrived or the wait is
        over" as `busy`: the log is written in the lockstep's wait on the simulator's own thread
        (docs/logging.md "Writing in blocks"). Without a clock (blocks written when made) there
        is nothing to write."""
        return self._backlog is not None and not self._closed and self._backlog.write_until(busy)

    def _block_records(self, calls: list[QueuedCall], close_chunk: bool) -> Iterator[None]:
        """A block's work, a record per step of the iterator: the calls, then the chunk closed
        when the block said so."""
        yield from self._calls_written(calls)
        if close_chunk and self._open_chunk_max_ns != 0:
            self._flush_chunk()

    def _calls_written(self, queue: list[QueuedCall]) -> Iterator[None]:
        """Every queued call written, in order, one per step of the iterator: the fixed-width
        topics encoded for the whole block in the first step."""
        if not queue:
            return
        encoded = self._encode_block(queue)
        yield
        put: dict[block.Kind, Callable[..., None]] = {
            block.Kind.MAVLINK: self._put_mavlink, block.Kind.STATE: self._put_state,
            block.Kind.FORCES: self._put_forces, block.Kind.ACTUATORS: self._put_actuators,
            block.Kind.SENSORS: self._put_sensors, block.Kind.STATUS: self._put_status,
            block.Kind.EVENT: self._put_event}
        at = dict.fromkeys(encoded, 0)
        for kind, args in queue:
            if kind in encoded:
                i = at[kind]
                at[kind] = i + 1
                self._put_encoded(kind, args, encoded[kind][i])
            else:
                put[kind](*args)
            yield

    def _encode_block(self, queue: list[QueuedCall]) -> dict[block.Kind, list[Any]]:
        rows: dict[block.Kind, list[tuple[Any, ...]]] = {k: [] for k in (
            block.Kind.STATE, block.Kind.FORCES, block.Kind.ACTUATORS, block.Kind.STATUS)}
        for kind, args in queue:
            if kind in rows:
                rows[kind].append(args)
        enc = self._enc
        out: dict[block.Kind, list[Any]] = {}
        if len(rows[block.Kind.STATE]) < VECTOR_MIN_ROWS:
            return out
        if rows[block.Kind.STATE]:
            out[block.Kind.STATE] = block.states(enc.state, rows[block.Kind.STATE])
        if rows[block.Kind.FORCES]:
            out[block.Kind.FORCES] = block.forces(enc.forces, rows[block.Kind.FORCES])
        if rows[block.Kind.ACTUATORS]:
            out[block.Kind.ACTUATORS] = block.actuators(enc.actuators, enc.actuators_no_controls,
                                                        rows[block.Kind.ACTUATORS])
        statuses = rows[block.Kind.STATUS]
        if statuses:
            layout = self._status_layout or self._status_channel(statuses[0][2])
            assert self._status_fields is not None
            out[block.Kind.STATUS] = block.statuses(layout, self._status_fields, statuses)
        return out

    def _put_encoded(self, kind: block.Kind, args: tuple[Any, ...], data: Any) -> None:
        """One queued call of a fixed-width topic: its block-encoded bytes, or (None) the per-record path."""
        if kind is block.Kind.STATE:
            if data is None:
                self._put_state(*args)
            else:
                values = data[1]
                self._state_record(int(args[0]), values[0], data[0], values[1:14], values[14:17], values[26:29])
        elif kind is block.Kind.FORCES:
            if data is None:
                self._put_forces(*args)
            else:
                self._write("/sim/forces", sim_time_ns(args[1]), data)
        elif kind is block.Kind.ACTUATORS:
            if data is None:
                self._put_actuators(*args)
            else:
                self._write("/sim/actuators", sim_time_ns(args[1]), data)
        else:
            step, t_s, fields = args
            self._put_status(step, t_s, fields, data)

    def sync(self) -> None:
        """Write every call so far; the open chunk closes only when its flush is due, as it would
        have without the call."""
        if not self._closed:
            self._drain()

    def flush(self) -> None:
        """Write the queued steps, close the open chunk and flush the file (bounded crash loss)."""
        if self._closed:
            return
        self._drain()
        self._flush_chunk()

    def _flush_chunk(self) -> None:
        try:
            self._sink.flush()
        except Exception as e:  # noqa: BLE001 - OSError or the SDK's error, in one line
            raise LogWriteError(f"{self.path}: cannot write log: {getattr(e, 'strerror', None) or e}") from None
        self._steps_since_flush = 0
        self._open_chunk_max_ns = 0
        if self._columns.rows >= C.BLOCK_ROWS:
            self._write_columns(final=False)

    def _write_columns(self, final: bool) -> None:
        """The report columns kept since the last block, as the next attachment."""
        self._sink.attachment(C.block_name(self._column_blocks), C.REPORT_MEDIA_TYPE, self._columns.take_block(final))
        self._column_blocks += 1

    # --- per-step topics -----------------------------------------------------------------------
    def log_state(
        self, step: int, t_s: float, x: np.ndarray, accel_body: np.ndarray, euler_rad: Sequence[float],
        depth_m: float, lat_deg: float, lon_deg: float, vel_ned: np.ndarray,
    ) -> None:
        """Truth state x_k at the start of step k, plus derived quantities; also /tf, and at
        each new simulated second /viz/track and /location."""
        # The block before step k's state, so a block (and a chunk) ends after whole steps.
        if self._block_due():
            self._hand_over()
        self._enqueue(block.Kind.STATE, (step, t_s, block.own(x), block.own(accel_body), block.own(euler_rad),
                                         depth_m, lat_deg, lon_deg, block.own(vel_ned)))
        self._queued_steps += 1
        self._last_step = int(step)

    def _put_state(
        self, step: int, t_s: float, x: np.ndarray, accel_body: np.ndarray, euler_rad: Sequence[float],
        depth_m: float, lat_deg: float, lon_deg: float, vel_ned: np.ndarray,
    ) -> None:
        step, t_s = int(step), float(t_s)
        xs = _floats(x, 13)
        euler = _floats(euler_rad, 3)
        values = [step, t_s, *xs, *euler, *_floats(vel_ned, 3), *_floats(accel_body, 6),
                  float(depth_m), float(lat_deg), float(lon_deg)]
        if not _all_finite(values):
            bad = _nonfinite_paths(self._enc.state.leaf_names[1:], values[1:])
            self._error(t_s, f"non-finite /sim/state at step {step} not logged: {', '.join(bad)}")
            return
        self._state_record(step, t_s, self._enc.state.encode(values), xs, euler, values[-3:])

    def _state_record(self, step: int, t_s: float, data: bytes, xs: list[float], euler: list[float],
                      depth_lat_lon: list[float]) -> None:
        """An encoded /sim/state, its report columns, /tf and (each new second) the track."""
        ns = sim_time_ns(t_s)
        if self._write_state(step, ns, t_s, data, self._tf.encode(ns, xs), euler, depth_lat_lon[0]):
            self._log_second(ns, xs, euler[2], depth_lat_lon)

    def _write_state(self, step: int, ns: int, t_s: float, data: bytes, tf: bytes, euler: Sequence[float],
                     depth_m: float) -> bool:
        """/sim/state and /tf (encoded), the report columns; True when the state begins a new
        simulated second (then `_log_second` is due, before the step's other records)."""
        self._write("/sim/state", ns, data)
        self._columns.add_state(step, t_s, depth_m, *euler)
        self._write("/tf", ns, tf)
        self._steps_since_flush += 1
        return ns // NS_PER_S != self._last_second

    def _log_second(self, ns: int, xs: list[float], yaw: float, depth_lat_lon: list[float]) -> None:
        """The first state of a new simulated second: /viz/track, the bodies every
        `viz.TRACK_HISTORY_EVERY_S`, /location."""
        second = self._last_second = ns // NS_PER_S
        stamp = viz.timestamp(ns)
        self._write("/viz/track", ns, self._track.add(second, ns, xs))
        if second and second % viz.TRACK_HISTORY_EVERY_S == 0:
            for topic, data in self._again.items():
                self._write(topic, ns, data)
        depth, lat, lon = depth_lat_lon
        self._write_dict("/location", ns, {
            "timestamp": stamp, "frame_id": "base_link", "latitude": lat, "longitude": lon, "altitude": -depth,
            "position_covariance": [0.0] * 9, "position_covariance_type": 0, "heading": yaw % (2.0 * math.pi),
        })

    def log_forces(self, step: int, t_s: float, forces: Any) -> None:
        """The seven force groups (body FRD wrenches) of step k."""
        self._enqueue(block.Kind.FORCES, (step, t_s, forces))

    def _put_forces(self, step: int, t_s: float, forces: Any) -> None:
        step, t_s = int(step), float(t_s)
        every = _groups(forces)
        if not _all_finite(every):
            bad = _nonfinite_paths(self._enc.forces.leaf_names[2:], every)
            self._error(t_s, f"non-finite /sim/forces at step {step} not logged: {', '.join(bad)}")
            return
        self._write("/sim/forces", sim_time_ns(t_s), self._enc.forces.encode([step, t_s, *every]))

    def log_actuators(
        self, step: int, t_s: float, controls: Sequence[float] | None, mode: int, flags: int,
        commanded: np.ndarray, applied: np.ndarray,
    ) -> None:
        """HIL controls received for step k (None: none yet), and the commanded and applied
        actuators; `applied` is the u held over step k (what resim feeds the dynamics)."""
        self._enqueue(block.Kind.ACTUATORS, (step, t_s, block.own(controls), mode, flags, block.own(commanded),
                                             block.own(applied)))

    def _put_actuators(
        self, step: int, t_s: float, controls: Sequence[float] | None, mode: int, flags: int,
        commanded: np.ndarray, applied: np.ndarray,
    ) -> None:
        step, t_s, mode = int(step), float(t_s), int(mode)
        act = [*_floats(commanded, 5), *_floats(applied, 5)]
        if not _all_finite(act):
            names = [f"{w}.{a}" for w in ("commanded", "applied") for a in S.ACTUATORS]
            bad = _nonfinite_paths(names, act)
            self._error(t_s, f"non-finite /sim/actuators at step {step} not logged: {', '.join(bad)}")
            return
        tail = [mode, int(flags), bool(mode & _ARMED_FLAG), *act]
        if controls is None:
            data = self._enc.actuators_no_controls.encode([step, t_s, False, *tail])
        else:
            ctl = _floats(controls, len(controls))
            if len(ctl) == N_CONTROLS:
                data = self._enc.actuators.encode([step, t_s, True, *ctl, *tail])
            else:
                layout = wire.FixedLayout(S.own_descriptor("Actuators"), {"controls": len(ctl)})
                data = layout.encode([step, t_s, True, *ctl, *tail])
        self._write("/sim/actuators", sim_time_ns(t_s), data)

    def log_trajectory(
        self, t_s: np.ndarray, x: np.ndarray, accel_body: np.ndarray, euler_rad: np.ndarray, depth_m: np.ndarray,
        lat_deg: np.ndarray, lon_deg: np.ndarray, vel_ned: np.ndarray, forces: np.ndarray, commanded: np.ndarray,
        applied: np.ndarray,
    ) -> None:
        """Records 0..n−1 of a run without HIL controls (the open loop) at once: the messages,
        bytes and order of `log_state`, `log_forces` and `log_actuators` (no controls, mode 0,
        flags 0) per record. Rows of shape (n,) or (n, k): x 13, accel_body 6, euler_rad 3,
        vel_ned 3, forces (n, 7, 6) in FORCE_GROUPS order, commanded and applied 5. The
        fixed-width messages are encoded for all rows in one go (`FixedLayout.encode_rows`);
        a record with a non-finite value goes through the per-record methods (their errors)."""
        self._drain()
        for start in range(0, len(t_s), TRAJECTORY_BLOCK_ROWS):     # bounded memory on long runs
            rows = slice(start, start + TRAJECTORY_BLOCK_ROWS)
            self._log_trajectory_block(start, t_s[rows], x[rows], accel_body[rows], euler_rad[rows], depth_m[rows],
                                       lat_deg[rows], lon_deg[rows], vel_ned[rows], forces[rows], commanded[rows],
                                       applied[rows])

    def _log_trajectory_block(
        self, first_step: int, t_s: np.ndarray, x: np.ndarray, accel_body: np.ndarray, euler_rad: np.ndarray,
        depth_m: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray, vel_ned: np.ndarray, forces: np.ndarray,
        commanded: np.ndarray, applied: np.ndarray,
    ) -> None:
        n = len(t_s)
        steps, t = np.arange(first_step, first_step + n), np.asarray(t_s, dtype=float)
        depth_lat_lon = np.column_stack((depth_m, lat_deg, lon_deg)).astype(float)
        state = np.column_stack((t, x, euler_rad, vel_ned, accel_body, depth_lat_lon)).astype(float)
        wrenches = np.asarray(forces, dtype=float).reshape(n, len(S.FORCE_GROUPS) * 6)
        act = np.column_stack((commanded, applied)).astype(float)
        finite = np.isfinite(state).all(axis=1) & np.isfinite(wrenches).all(axis=1) & np.isfinite(act).all(axis=1)
        zeros = np.zeros(n, dtype=int)
        state_data = self._enc.state.encode_rows([steps, *state.T])
        forces_data = self._enc.forces.encode_rows([steps, t, *wrenches.T])
        act_data = self._enc.actuators_no_controls.encode_rows([steps, t, zeros, zeros, zeros, zeros, *act.T])
        xf = np.asarray(x, dtype=float)
        euler, depths, times = np.asarray(euler_rad, dtype=float).tolist(), depth_lat_lon[:, 0].tolist(), t.tolist()
        stamps_ns = np.rint(t * 1e9).astype(np.int64)            # sim_time_ns of each: round() is rint
        stamps = stamps_ns.tolist()
        tf_data = self._tf.encode_rows(stamps_ns, xf)
        for i, (k, ok) in enumerate(zip(range(first_step, first_step + n), finite.tolist())):
            self._maybe_flush()
            self._last_step = k
            if not ok:
                self._put_state(k, times[i], x[i], accel_body[i], euler_rad[i], depth_m[i], lat_deg[i], lon_deg[i],
                                vel_ned[i])
                self._put_forces(k, times[i], dict(zip(S.FORCE_GROUPS, wrenches[i].reshape(-1, 6))))
                self._put_actuators(k, times[i], None, 0, 0, commanded[i], applied[i])
                continue
            ns, euler_i = stamps[i], euler[i]
            if self._write_state(k, ns, times[i], state_data[i], tf_data[i], euler_i, depths[i]):
                self._log_second(ns, xf[i].tolist(), euler_i[2], depth_lat_lon[i].tolist())
            self._write("/sim/forces", ns, forces_data[i])
            self._write("/sim/actuators", ns, act_data[i])

    def log_sensors(self, step: int, t_s: float, sensors: Mapping[str, Any] | block.ToLog) -> None:
        """Values sent at step k, one entry per sensor (`SensorFrame.to_log()`'s fields; numpy
        arrays allowed; NaN is kept), or the frame itself (its `to_log()` is called when the block
        is written, in the caller's wait). Fields the schema does not know are dropped with a
        warning."""
        self._enqueue(block.Kind.SENSORS, (step, t_s, sensors))

    def _put_sensors(self, step: int, t_s: float, sensors: Mapping[str, Any] | block.ToLog) -> None:
        if not isinstance(sensors, Mapping):
            sensors = sensors.to_log()
        step, t_s = int(step), float(t_s)
        cls = self._enc.sensors
        try:
            msg = cls(step=step, t_s=t_s, **sensors)
        except (TypeError, ValueError, AttributeError):
            msg = cls(step=step, t_s=t_s)
            for path in _fill(msg, sensors):
                self._warn_once(f"/sim/sensors:{path}", t_s,
                                f"/sim/sensors field {path} is not in {S.PACKAGE}.Sensors or not of its type: not logged")
        self._write("/sim/sensors", sim_time_ns(t_s), msg.SerializeToString())

    def log_autopilot_status(self, step: int, t_s: float, fields: Mapping[str, float]) -> None:
        """The autopilot's AP_STATUS fields answering step k (NaN kept: "no value"). The message
        has the field names of the run's first status; later unknown names are dropped with a
        warning, missing ones logged as NaN."""
        self._enqueue(block.Kind.STATUS, (step, t_s, fields))

    def _status_channel(self, fields: Mapping[str, float]) -> wire.FixedLayout:
        """The run's status message, named after its first status's fields, and its channel."""
        self._status_fields = tuple(k for k in fields if k not in ("step", "t_s") and _FIELD_NAME.fullmatch(str(k)))
        fdp = S.autopilot_status_file(self._status_fields)
        fds = S.file_descriptor_set(fdp)
        self._status_layout = wire.FixedLayout(S.message_type(fds, f"{S.PACKAGE}.{S.AUTOPILOT_STATUS}").DESCRIPTOR)
        self._channels["/autopilot/status"] = self._sink.channel("/autopilot/status",
                                                                 f"{S.PACKAGE}.{S.AUTOPILOT_STATUS}", fds)
        return self._status_layout

    def _put_status(self, step: int, t_s: float, fields: Mapping[str, float], data: bytes | None = None) -> None:
        """One status: `data` encoded with the block, else encoded here."""
        step, t_s = int(step), float(t_s)
        layout = self._status_layout or self._status_channel(fields)
        names = self._status_fields
        assert names is not None
        if data is None:
            data = self._encode_status(layout, names, step, t_s, fields)
        ns = sim_time_ns(t_s)
        self._write("/autopilot/status", ns, data)
        self._columns.add_status(step, fields)
        if ns >= self._next_estimate_ns:
            self._log_estimate(ns, fields)

    def _encode_status(self, layout: wire.FixedLayout, names: tuple[str, ...], step: int, t_s: float,
                       fields: Mapping[str, float]) -> bytes:
        if tuple(fields) == names:
            values = list(fields.values())
        else:
            for extra in sorted(map(str, set(fields) - set(names) - {"step", "t_s"})):
                self._warn_once(f"/autopilot/status:{extra}", t_s,
                                f"/autopilot/status field {extra!r} is not a field of this run's status message "
                                "(its first status's names): not logged")
            values = [C.status_value(fields, n) if n in fields else math.nan for n in names]
        try:
            return layout.encode([step, t_s, *values])
        except struct.error:   # a None or a string: the general conversion
            return layout.encode([step, t_s, *(C.status_value(fields, n) for n in names)])

    def _log_estimate(self, ns: int, fields: Mapping[str, float]) -> None:
        """/viz/estimate (≤ 2 Hz of sim time) and, the first time, the estimate's body."""
        self._next_estimate_ns = (ns // viz.ESTIMATE_PERIOD_NS + 1) * viz.ESTIMATE_PERIOD_NS
        if self._estimate is None:
            schema_name, fds = _foxglove_schema(_FOXGLOVE_LATER["/viz/estimate"])
            self._estimate = viz.EstimateTransform(S.message_type(fds, schema_name))
        data = self._estimate.encode(ns, fields)
        if data is None:                       # no estimate in this status: try the next half second
            return
        if self._vehicle is not None and "/viz/vehicle_estimate" not in self._channels:
            self._write_body("/viz/vehicle_estimate", ns, viz.vehicle_scene(self._vehicle, estimate=True))
        self._later_channel("/viz/estimate")
        self._write("/viz/estimate", ns, data)

    def log_mavlink(self, t_s: float, direction: str, link: str, datagram: bytes) -> None:
        """Every frame of one datagram sent (`tx`) or received (`rx`) on `link` (`hil`/`gcs`),
        as /mavlink/<link>/<direction>, one message per frame."""
        if direction not in ("tx", "rx"):
            raise ValueError(f"direction must be 'tx' or 'rx', got {direction!r}")
        if not link or not link.isidentifier():
            raise ValueError(f"link must be a simple name such as 'hil' or 'gcs', got {link!r}")
        self._enqueue(block.Kind.MAVLINK, (t_s, direction, link, bytes(datagram)))

    def _put_mavlink(self, t_s: float, direction: str, link: str, datagram: bytes) -> None:
        topic = f"/mavlink/{link}/{direction}"
        enc = self._mavlink.get(topic)
        if enc is None:
            enc = self._mavlink[topic] = _MavlinkEncoder(link, direction)
            self._channels[topic] = self._sink.channel(topic, f"{S.PACKAGE}.{S.MAVLINK_MESSAGE}",
                                                       S.file_descriptor_set(S.AUV_SITL_FILE))
        ns = sim_time_ns(t_s)
        t_s = float(t_s)
        for index, f in enumerate(split_frames(datagram)):
            self._write(topic, ns, enc.encode(t_s, index, f))

    def log_event(self, t_s: float, level: str, text: str) -> None:
        """A foxglove.Log line on /log (level: debug, info, warning, error, fatal)."""
        self._enqueue(block.Kind.EVENT, (t_s, level, text))

    def _put_event(self, t_s: float, level: str, text: str) -> None:
        ns = sim_time_ns(t_s) if math.isfinite(t_s) else 0
        self._write_dict("/log", ns, {
            "timestamp": viz.timestamp(ns), "level": S.LOG_LEVELS.get(level.lower(), 0),
            "message": str(text), "name": "sitl", "file": "", "line": 0,
        })

    # --- end of run ------------------------------------------------------------------------
    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far per topic."""
        return {topic: n for topic, n in self._counts.items() if n}

    @property
    def context(self) -> Any:
        """The foxglove-sdk `Context` the channels live on (a live server may join it), or None."""
        return getattr(self._sink, "context", None)

    def close(self, result: Mapping[str, str]) -> None:
        """Write `sitl.result` (given fields plus message counts) and the report columns,
        finish the file (summary, indexes) and close it. Idempotent; safe after errors."""
        if self._closed:
            return
        try:
            self._drain()        # the last block
        finally:
            self._closed = True
            atexit.unregister(self._atexit)
            self._finish(result)

    def _finish(self, result: Mapping[str, str]) -> None:
        res = {str(k): str(v) for k, v in result.items()}
        res.setdefault("messages", str(sum(self._counts.values())))
        res.setdefault("last_step", str(self._last_step))
        try:
            self._sink.flush()  # the last chunk before sitl.result: the result follows all data
            self._write_columns(final=True)
            self._sink.metadata("sitl.result", res)
            self._sink.finish()
        except Exception as e:  # noqa: BLE001 - OSError or the SDK's error, in one line
            raise LogWriteError(f"{self.path}: cannot finish log: {getattr(e, 'strerror', None) or e}") from None

    def _atexit(self) -> None:
        try:
            self.close({"exit_status": "INTERRUPTED", "reason": "process exited without closing the log"})
        except Exception as e:  # noqa: BLE001 - last chance at exit; report in one line
            print(f"auv-sitl: {e}", file=sys.stderr)

    def __enter__(self) -> "RunLog":
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close({"exit_status": "COMPLETED"})
        else:
            self.close({"exit_status": "ERROR", "reason": f"{exc_type.__name__}: {exc}"})


def _plain(value: Any) -> Any:
    """A sensor value as protobuf accepts it: numpy -> Python, mappings -> dicts."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return list(value)
    return value


def _fill(msg: Any, values: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Set the fields of `msg` from `values`, recursively; returns the paths it could not set."""
    dropped: list[str] = []
    fields = msg.DESCRIPTOR.fields_by_name
    for key, value in values.items():
        path = f"{prefix}{key}"
        f = fields.get(str(key))
        if f is None or key in ("step", "t_s") and not prefix:
            if key not in ("step", "t_s") or prefix:
                dropped.append(path)
            continue
        value = _plain(value)
        try:
            if f.message_type is not None and not f.is_repeated and isinstance(value, Mapping):
                dropped += _fill(getattr(msg, f.name), value, f"{path}.")
            elif f.is_repeated:
                getattr(msg, f.name).extend(value)
            else:
                setattr(msg, f.name, value)
        except (TypeError, ValueError, AttributeError):
            dropped.append(path)
    return dropped

"""RunLog: exact round trip, metadata, attachments, time stamps, determinism, flush, non-finite."""

from __future__ import annotations

import base64
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from sitl.log import reader as R
from sitl.log.columns import REPORT_MEDIA_TYPE
from sitl.log.writer import RunLog, sim_time_ns
from tests.log.conftest import H_S, N_STEPS, make_run_log

FORCE_GROUPS = ("hydrostatics", "fins", "propeller", "damping", "coriolis", "contact", "total")


def _log(buf: io.BytesIO | Path, **kw) -> RunLog:  # type: ignore[no-untyped-def]
    return RunLog(buf, metadata={"sitl.run": {"run_id": "t1", "dt_s": "0.1"}}, **kw)


def _read(buf: io.BytesIO, tmp_path: Path) -> tuple[list[R.LoggedMessage], R.Scan]:
    p = tmp_path / "x.mcap"
    p.write_bytes(buf.getvalue())
    return R.read_messages(p)


def test_floats_round_trip_exactly(tmp_path: Path) -> None:
    rng = np.random.default_rng(42)
    buf = io.BytesIO()
    log = _log(buf)
    written = []
    for k in range(30):
        t = k * H_S
        x = rng.normal(size=13) * 10.0 ** rng.integers(-300, 300, size=13)
        accel = rng.normal(size=6)
        forces = {g: rng.normal(size=6) * 1e5 for g in FORCE_GROUPS}
        cmd, app = rng.normal(size=5), rng.normal(size=5)
        log.log_state(k, t, x, accel, rng.normal(size=3), float(x[2]), 47.6 + 1e-9 * k, -122.3, rng.normal(size=3))
        log.log_forces(k, t, forces)
        log.log_actuators(k, t, list(rng.uniform(-1, 1, 16)), 129, 1, cmd, app)
        written.append((k, t, x, accel, forces, cmd, app))
    log.close({"status": "completed"})
    msgs, scan = _read(buf, tmp_path)
    topics = R.by_topic(msgs)
    assert scan.finished
    states = {m.data["step"]: m.data for m in topics["/sim/state"]}
    frcs = {m.data["step"]: m.data for m in topics["/sim/forces"]}
    acts = {m.data["step"]: m.data for m in topics["/sim/actuators"]}
    assert len(states) == len(frcs) == len(acts) == 30
    for k, t, x, accel, forces, cmd, app in written:
        s = states[k]
        assert s["t_s"] == t
        got_x = [s["pos_ned_m"][c] for c in "xyz"] + [s["quat_nb"][c] for c in "wxyz"] + \
            [s["vel_body_m_s"][c] for c in "uvw"] + [s["omega_body_rad_s"][c] for c in "pqr"]
        assert got_x == x.tolist()
        assert [s["accel_body"][c] for c in ("u_dot", "v_dot", "w_dot", "p_dot", "q_dot", "r_dot")] == accel.tolist()
        for g in FORCE_GROUPS:
            assert [frcs[k][g][c] for c in "XYZKMN"] == forces[g].tolist()
        names = ("rpm", "upper_rudder_rad", "lower_rudder_rad", "port_elevator_rad", "starboard_elevator_rad")
        assert [acts[k]["commanded"][n] for n in names] == cmd.tolist()
        assert [acts[k]["applied"][n] for n in names] == app.tolist()
        assert acts[k]["armed"] is True


def test_times_sequence_and_step_zero(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    make_run_log(path, n_steps=12)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_start_time == 0
        # log_time 0 (step 0) is a normal time for the mcap 1.6 reader, also as a range bound
        first = list(reader.iter_messages(topics=["/sim/state"], starting_at=0, ending_before=1))
        assert [R.decode(s, c, m).data["step"] for s, c, m in first] == [0]
        sequences: dict[str, list[int]] = {}
        for schema, channel, m in reader.iter_messages(topics=["/sim/state", "/sim/forces", "/tf"]):
            d = R.decode(schema, channel, m).data
            sequences.setdefault(channel.topic, []).append(m.sequence)
            if channel.topic == "/tf":
                ts = d["transforms"][1]["timestamp"]
                assert ts["seconds"] * 10**9 + ts["nanos"] == m.log_time
                step = round(m.log_time / (H_S * 1e9))
            else:
                step = d["step"]
            assert m.log_time == sim_time_ns(step * H_S) == round(step * H_S * 1e9)
            assert m.publish_time == m.log_time
        # sequence: the writer's per-channel counter, one more per message
        for seq in sequences.values():
            assert seq == list(range(seq[0], seq[0] + len(seq)))


def test_metadata_and_attachments(run_log: Path) -> None:
    _, scan = R.read_messages(run_log, [])
    md = scan.metadata
    assert md["sitl.run"]["seed"] == "7" and json.loads(md["sitl.run"]["dt_s"]) == H_S
    for key in ("python", "numpy", "scipy", "pymavlink", "foxglove-sdk", "protobuf", "mcap", "auv-sitl", "git_sha"):
        assert md["sitl.versions"][key]
    assert md["sitl.result"]["status"] == "completed"
    assert int(md["sitl.result"]["messages"]) == scan.messages > 7 * N_STEPS
    assert md["sitl.log"]["schema_version"] == "2"
    vehicle = R.attachment(scan, "vehicle.toml")
    assert vehicle is not None and b"propeller" in vehicle
    assert [a.media_type for a in scan.attachments] == ["application/toml", REPORT_MEDIA_TYPE]


def test_mavlink_frames_split_and_named(tmp_path: Path) -> None:
    from pymavlink.dialects.v20 import common as m2

    mav = m2.MAVLink(None, srcSystem=1, srcComponent=51)
    f1 = m2.MAVLink_heartbeat_message(0, 8, 0, 0, 0, 3).pack(mav)
    f2 = m2.MAVLink_hil_sensor_message(100000, 0, 0, -9.81, 0, 0, 0, 0, 0, 0, 1013, 0, 0, 10, 0x1BFF, 0).pack(mav)
    buf = io.BytesIO()
    log = _log(buf)
    log.log_mavlink(0.1, "tx", "hil", f1 + f2 + b"\x01\x02junk")
    log.log_mavlink(0.2, "rx", "gcs", f2)
    with pytest.raises(ValueError):
        log.log_mavlink(0.2, "up", "hil", f1)
    log.close({})
    msgs, _ = _read(buf, tmp_path)
    tx = [m.data for m in msgs if m.topic == "/mavlink/hil/tx"]
    assert [d["msgname"] for d in tx] == ["HEARTBEAT", "HIL_SENSOR", "NOT_MAVLINK"]
    assert [base64.b64decode(d["frame"]) for d in tx] == [f1, f2, b"\x01\x02junk"]
    assert tx[1]["msgid"] == 107 and tx[1]["sysid"] == 1 and tx[1]["compid"] == 51 and tx[1]["seq"] == f2[4]
    assert tx[1]["len"] == f2[1] == len(f2) - 12 and tx[1]["version"] == 2
    rx = [m for m in msgs if m.topic == "/mavlink/gcs/rx"]
    assert len(rx) == 1 and rx[0].log_time_ns == 200_000_000 and base64.b64decode(rx[0].data["frame"]) == f2


def test_same_inputs_give_identical_files(tmp_path: Path) -> None:
    a, b = io.BytesIO(), io.BytesIO()
    make_run_log(a, n_steps=15)
    make_run_log(b, n_steps=15)
    assert len(a.getvalue()) > 10_000
    assert a.getvalue() == b.getvalue()


def test_non_finite_state_is_not_written_but_reported(tmp_path: Path) -> None:
    buf = io.BytesIO()
    log = _log(buf)
    x = np.zeros(13)
    x[3] = 1.0
    log.log_state(0, 0.0, x, np.zeros(6), (0, 0, 0), 0.0, 47.6, -122.3, np.zeros(3))
    bad = x.copy()
    bad[7] = math.nan
    log.log_state(1, 0.1, bad, np.zeros(6), (0, 0, 0), 0.0, 47.6, -122.3, np.zeros(3))
    log.log_forces(1, 0.1, {g: [math.inf, 0, 0, 0, 0, 0] for g in FORCE_GROUPS})
    log.log_sensors(1, 0.1, {"dvl": {"v_body_m_s": [math.nan, 1.0, math.inf]}, "sonar": {"range_m": 3.0}})
    log.close({})
    msgs, _ = _read(buf, tmp_path)
    topics = R.by_topic(msgs)
    assert [m.data["step"] for m in topics["/sim/state"]] == [0]
    assert "/sim/forces" not in topics
    nan, one, inf = topics["/sim/sensors"][0].data["dvl"]["v_body_m_s"]   # binary float64: kept as they are
    assert math.isnan(nan) and one == 1.0 and inf == math.inf
    errors = [m.data for m in topics["/log"] if m.data["level"] == 4]
    assert any("vel_body_m_s.u" in e["message"] and "step 1" in e["message"] for e in errors)
    assert any("/sim/forces" in e["message"] for e in errors)
    warnings = [m.data["message"] for m in topics["/log"] if m.data["level"] == 3]
    assert any("sonar" in w and "not in auv_sitl.Sensors" in w for w in warnings)


def _complete_chunks(data: bytes, tmp_path: Path) -> tuple[int, int]:
    p = tmp_path / "partial.mcap"
    p.write_bytes(data)
    s = R.scan(p)
    return s.chunks, s.messages


def test_periodic_flush_with_injected_clock(tmp_path: Path) -> None:
    now = [100.0]
    buf = io.BytesIO()
    log = _log(buf, now_fn=lambda: now[0], flush_interval_s=2.0)
    x = np.zeros(13)
    x[3] = 1.0
    for k in range(20):
        log.log_state(k, k * H_S, x, np.zeros(6), (0, 0, 0), 0.0, 47.6, -122.3, np.zeros(3))
    assert _complete_chunks(buf.getvalue(), tmp_path) == (0, 0)  # 1.9 s of wall time: nothing closed yet
    now[0] += 2.01
    log.log_state(20, 2.0, x, np.zeros(6), (0, 0, 0), 0.0, 47.6, -122.3, np.zeros(3))
    log.sync()                              # the log's writer thread has written the block and closed the chunk
    chunks, messages = _complete_chunks(buf.getvalue(), tmp_path)
    assert chunks == 1
    assert messages >= 2 * 20  # every /sim/state and /tf of steps 0..19 is on disk
    log.close({})


@pytest.mark.parametrize("waits", [False, True])
def test_every_record_is_in_a_closed_chunk_within_the_flush_interval(tmp_path: Path, waits: bool) -> None:
    """The crash bound (docs/logging.md "Crash safety"): a record logged at wall time t is in a
    closed chunk by t + flush_interval_s plus the step in progress, whether the caller writes the
    backlog in its waits or never waits (the backlog then written at the hand-overs)."""
    now = [0.0]
    buf = io.BytesIO()
    log = _log(buf, now_fn=lambda: now[0], flush_interval_s=2.0)
    x = np.zeros(13)
    x[3] = 1.0
    logged_at: list[float] = []
    for k in range(160):                    # 8 s of wall time, 0.05 s a step
        now[0] = 0.05 * k
        log.log_state(k, k * H_S, x, np.zeros(6), (0, 0, 0), 0.0, 47.6, -122.3, np.zeros(3))
        logged_at.append(now[0])
        if waits:
            log.write_until(lambda: False)
        _, on_disk = _complete_chunks(buf.getvalue(), tmp_path)
        due = sum(1 for t in logged_at if t < now[0] - 2.0 - 0.05 - 1e-9)   # older than 2 s and a step
        assert on_disk >= 2 * due, f"at {now[0]:.2f} s: {due} steps older than 2.05 s, {on_disk} messages on disk"
    log.close({})


def test_flush_every_n_steps_without_clock(tmp_path: Path) -> None:
    buf = io.BytesIO()
    log = _log(buf, flush_every_steps=5)
    x = np.zeros(13)
    x[3] = 1.0
    for k in range(23):
        log.log_state(k, k * H_S, x, np.zeros(6), (0, 0, 0), 0.0, 47.6, -122.3, np.zeros(3))
    chunks, _ = _complete_chunks(buf.getvalue(), tmp_path)
    assert chunks == 4  # flushed before steps 5, 10, 15, 20
    log.close({})


def test_close_is_idempotent_and_writing_after_close_fails(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "run.mcap"
    log = _log(path)
    log.log_event(0.0, "info", "hello")
    log.close({"status": "completed"})
    log.close({"status": "again"})
    assert R.is_finished(path)
    _, scan = R.read_messages(path)
    assert scan.metadata["sitl.result"]["status"] == "completed"
    with pytest.raises(RuntimeError):
        log.log_event(0.1, "info", "late")


def test_bad_metadata_rejected() -> None:
    with pytest.raises(TypeError, match="sitl.run"):
        RunLog(io.BytesIO(), metadata={"sitl.run": {"dt_s": 0.1}})  # type: ignore[dict-item]


def test_a_trajectory_logged_at_once_is_the_records_logged_one_by_one(tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    import sitl.log.writer as W

    monkeypatch.setattr(W, "TRAJECTORY_BLOCK_ROWS", 32)
    rng = np.random.default_rng(3)
    n = 130                                        # crosses flushes (every 50 steps), seconds and blocks
    t = np.arange(n) * H_S
    x = rng.normal(size=(n, 13))
    accel, euler, vel = rng.normal(size=(n, 6)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    depth, lat, lon = x[:, 2].copy(), rng.normal(size=n), rng.normal(size=n)
    forces = rng.normal(size=(n, 7, 6))
    commanded, applied = rng.normal(size=(n, 5)), rng.normal(size=(n, 5))
    x[3, 0:7], x[4, 0:7], x[5, 4:6] = 0.0, -0.0, 0.0   # /tf leaves +0.0 out, writes -0.0
    forces[17, 2, 3] = math.nan                    # one record with a non-finite wrench: its error, its state
    applied[90, 0] = math.inf
    one_by_one, at_once = io.BytesIO(), io.BytesIO()
    log = _log(one_by_one, flush_every_steps=50)
    for k in range(n):
        log.log_state(k, t[k], x[k], accel[k], euler[k], depth[k], lat[k], lon[k], vel[k])
        log.log_forces(k, t[k], dict(zip(FORCE_GROUPS, forces[k])))
        log.log_actuators(k, t[k], None, 0, 0, commanded[k], applied[k])
    log.close({"status": "completed"})
    log = _log(at_once, flush_every_steps=50)
    log.log_trajectory(t, x, accel, euler, depth, lat, lon, vel, forces, commanded, applied)
    log.close({"status": "completed"})

    def messages(buf: io.BytesIO) -> list[tuple[str, int, bytes]]:
        return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(io.BytesIO(buf.getvalue())).iter_messages(
            log_time_order=False)]

    expected = messages(one_by_one)
    assert messages(at_once) == expected
    assert sum(topic == "/log" for topic, _, _ in expected) == 2    # the two non-finite records' errors
    assert one_by_one.getvalue() == at_once.getvalue()


def test_tf_of_many_rows_is_each_rows_own_message_byte_for_byte() -> None:
    import sitl.log.writer as W
    from sitl.log import schemas as S

    tf = W._TfEncoder(S.message_type(*reversed(W._foxglove_schema("FrameTransforms"))))
    rng = np.random.default_rng(5)
    n = 300
    x = rng.normal(size=(n, 13)) * rng.choice([1e-300, 1.0, 1e300], size=(n, 13))
    ns = rng.integers(0, 2**45, size=n)
    x[:8, 0:7] = 0.0                                       # zeros at every position, one at a time
    x[np.arange(7), np.arange(7)] = rng.normal(size=7)
    x[8, 0:7], x[9, 0:7] = -0.0, 5e-324
    ns[10:16] = (0, 1, 127, 128, W.NS_PER_S, 2**33 * W.NS_PER_S)   # empty, one- and many-byte varints
    expected = [tf.encode(int(k), row.tolist()) for k, row in zip(ns, x)]
    assert tf.encode_rows(ns, x) == expected
    assert tf.encode_rows(ns[:1], x[:1]) == expected[:1] and tf.encode_rows(ns[:0], x[:0]) == []

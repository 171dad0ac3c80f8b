"""The autopilot process over loopback UDP against a scripted fake simulator (pymavlink frames).

No sleeps: every wait is a socket poll with a deadline.
"""

import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from autopilot.app import Vehicle, run
from autopilot.mission.runner import MissionState
from autopilot.mission.events import parse_event_text
from autopilot.gcs.interface import MISSION_STATE_ACTIVE, MISSION_STATE_COMPLETE
from autopilot.mission.waypoints import MissionItem
from auvlink.endpoints import Direction, EndpointError as HilAddressError, parse_endpoint
from autopilot.hil.link import HilSocket
from autopilot.params import DEFAULT_SPECS, ParameterStore
from auvlink.status import AP_STATUS_LEN, FIELD_INDEX

pytestmark = pytest.mark.udp

P0, RHO, G = 1013.25, 1026.0, 9.81
MISSION = "t,rpm,heading_deg,depth_m\n0,880,0,25\n# duration_s = 2\n"


class FakeSim:
    """Listens like the simulator; answers whoever spoke last."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=51)
        self.peer = None

    def recv(self, deadline_s=5.0):
        """(raw, messages) of the next datagram, or (None, []) at the deadline."""
        end = time.monotonic() + deadline_s
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None, []
            self.sock.settimeout(left)
            try:
                data, self.peer = self.sock.recvfrom(65535)
            except socket.timeout:
                return None, []
            parser = mavlink2.MAVLink(None)
            return data, parser.parse_buffer(data) or []

    def wait_heartbeat(self, deadline_s=5.0):
        end = time.monotonic() + deadline_s
        while time.monotonic() < end:
            _, msgs = self.recv(end - time.monotonic())
            for m in msgs:
                if m.get_type() == "HEARTBEAT":
                    return m
        raise AssertionError("no heartbeat from the autopilot")

    def step_bytes(self, t_us, depth_m=5.0):
        p = P0 + RHO * G * depth_m / 100.0
        return self.mav.hil_sensor_encode(t_us, 0.0, 0.0, -G, 0.0, 0.0, 0.0, 0.2, 0.0, 0.45,
                                          p, 0.0, -depth_m, 10.0, 0x1BFF).pack(self.mav)

    def send(self, data):
        self.sock.sendto(data, self.peer)

    def exchange(self, data, deadline_s=5.0):
        """Send a step datagram, return (raw, {type: msg}) of the answer."""
        self.send(data)
        end = time.monotonic() + deadline_s
        while time.monotonic() < end:
            raw, msgs = self.recv(end - time.monotonic())
            by_type = {m.get_type(): m for m in msgs}
            if "HIL_ACTUATOR_CONTROLS" in by_type:
                return raw, by_type
        raise AssertionError("no answer to the step datagram")

    def close(self):
        self.sock.close()


@pytest.fixture
def harness():
    started = []

    def start(mission_text=None, auto_arm=False, **params):
        sim = FakeSim()
        # the fake field points to true north: no declination
        store = ParameterStore(DEFAULT_SPECS, {"MAX_RPM": 1500.0, "MAG_DECL_DEG": 0.0, **params})
        mission = parse_event_text(mission_text, "m.csv", 1500.0) if mission_text else None
        vehicle = Vehicle(store, mission, auto_arm=auto_arm, log=lambda line: None)
        link = HilSocket(f"udp:127.0.0.1:{sim.port}")
        stop = threading.Event()
        result = {}
        th = threading.Thread(target=lambda: result.setdefault("rc", run(vehicle, link, stop=stop)),
                              daemon=True)
        th.start()
        started.append((sim, link, stop, th))
        sim.wait_heartbeat()
        return sim, vehicle, result

    yield start
    for sim, link, stop, th in started:
        stop.set()
        th.join(5.0)
        link.close()
        sim.close()


def status(by_type):
    m = by_type["DEBUG_FLOAT_ARRAY"]
    return list(m.data)


def test_heartbeat_identity_before_first_frame(harness):
    sim = FakeSim()
    link = HilSocket(f"udp:127.0.0.1:{sim.port}")
    vehicle = Vehicle(log=lambda line: None)
    stop = threading.Event()
    th = threading.Thread(target=run, args=(vehicle, link), kwargs={"stop": stop}, daemon=True)
    th.start()
    try:
        raw, msgs = sim.recv()
        hb = [m for m in msgs if m.get_type() == "HEARTBEAT"][0]
        assert hb.type == mavlink2.MAV_TYPE_SUBMARINE
        assert hb.autopilot == mavlink2.MAV_AUTOPILOT_GENERIC
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
        assert raw[0] == 0xFD  # MAVLink 2
    finally:
        stop.set()
        th.join(5.0)
        link.close()
        sim.close()


def test_disarmed_reply_echoes_time_zero_controls_and_duplicate_identical(harness):
    sim, vehicle, _ = harness()
    step = sim.step_bytes(300_000)
    raw1, msgs = sim.exchange(step)
    ctl = msgs["HIL_ACTUATOR_CONTROLS"]
    assert ctl.time_usec == 300_000
    assert list(ctl.controls) == [0.0] * 16
    assert ctl.mode == mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # not armed
    assert ctl.flags == mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
    dbg = msgs["DEBUG_FLOAT_ARRAY"]
    name = dbg.name.decode() if isinstance(dbg.name, bytes) else dbg.name
    assert name.rstrip("\x00") == "AP_STATUS"
    assert dbg.time_usec == 300_000 and dbg.array_id == 1
    data = status(msgs)
    assert len(data) >= AP_STATUS_LEN and data[FIELD_INDEX["armed"]] == 0.0
    assert abs(data[FIELD_INDEX["est_depth_m"]] - 5.0) < 0.01
    raw2, _ = sim.exchange(step)
    assert raw2 == raw1  # idempotent: cached bytes, estimator not run twice
    assert vehicle.snapshot().time_boot_ms == 300


def test_armed_mission_nonzero_rpm_and_nose_down(harness):
    sim, vehicle, _ = harness(MISSION, auto_arm=True)
    _, msgs = sim.exchange(sim.step_bytes(0, depth_m=5.0))
    ctl = msgs["HIL_ACTUATOR_CONTROLS"]
    assert ctl.mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert abs(ctl.controls[0] - 880.0 / 1500.0) < 1e-6
    # 20 m too shallow → elevator fins at −FIN_LIM_DEG (nose down); heading on target → rudders ~0
    lim = vehicle.params.get("FIN_LIM_DEG") / vehicle.params.get("FIN_MAX_DEG")
    assert abs(ctl.controls[3] + lim) < 1e-6 and abs(ctl.controls[4] + lim) < 1e-6
    assert abs(ctl.controls[1]) < 1e-6 and abs(ctl.controls[2]) < 1e-6
    data = status(msgs)
    assert data[FIELD_INDEX["armed"]] == 1.0 and data[FIELD_INDEX["mode"]] == 3.0
    assert data[FIELD_INDEX["target_depth_m"]] == 25.0
    assert data[FIELD_INDEX["elevator_cmd_rad"]] < 0.0
    snap = vehicle.snapshot()
    assert snap.armed and vehicle.mission_state is MissionState.RUNNING and snap.rpm == 880.0
    assert snap.mission_state == MISSION_STATE_ACTIVE and snap.custom_mode == 3


def test_control_at_1hz_and_mission_complete_flag(harness):
    # inner loops (if the controller has them) at 1 Hz too: then every loop runs at CTRL_RATE_HZ
    inner = {n: 1.0 for n in ("ROLL_RATE_HZ", "PITCH_RATE_HZ") if n in {s.name for s in DEFAULT_SPECS}}
    sim, _, _ = harness(MISSION, auto_arm=True, **inner)
    updated, complete = {}, {}
    for k in range(26):
        t_us = k * 100_000
        _, msgs = sim.exchange(sim.step_bytes(t_us))
        data = status(msgs)
        updated[k] = data[FIELD_INDEX["control_updated"]]
        complete[k] = data[48]
    assert [k for k, v in updated.items() if v == 1.0] == [0, 10, 20]
    assert all(complete[k] == 0.0 for k in range(20))
    assert all(complete[k] == 1.0 for k in range(20, 26))


def test_stale_and_malformed_datagrams_ignored_server_stays_up(harness):
    sim, vehicle, _ = harness()
    sim.exchange(sim.step_bytes(1_000_000))
    sim.send(sim.step_bytes(500_000))            # older and never answered: stale
    sim.send(b"\xfd\x09garbage-not-mavlink")     # malformed
    raw, _ = sim.recv(0.3)
    assert raw is None
    _, msgs = sim.exchange(sim.step_bytes(1_100_000))
    assert msgs["HIL_ACTUATOR_CONTROLS"].time_usec == 1_100_000
    assert vehicle.bad_datagrams == 1 and vehicle.stale_datagrams == 1


def test_gcs_facade_arm_mode_and_params(harness):
    sim, vehicle, _ = harness()
    sim.exchange(sim.step_bytes(0, depth_m=8.0))
    ok, msg = vehicle.set_mode(3)
    assert not ok and "no mission" in msg
    assert vehicle.set_mode(42)[0] is False
    assert vehicle.arm(True, False) == (True, "armed")
    assert vehicle.set_mode(2) == (True, "mode ALT_HOLD")
    vehicle.params.set("CRUISE_RPM", 600.0)
    _, msgs = sim.exchange(sim.step_bytes(1_000_000, depth_m=8.0))
    ctl = msgs["HIL_ACTUATOR_CONTROLS"]
    assert abs(ctl.controls[0] - 600.0 / 1500.0) < 1e-6  # new parameter applied at this step
    assert status(msgs)[FIELD_INDEX["target_depth_m"]] == pytest.approx(8.0, abs=0.01)
    assert vehicle.arm(False, False)[0]
    _, msgs = sim.exchange(sim.step_bytes(2_000_000, depth_m=8.0))
    assert list(msgs["HIL_ACTUATOR_CONTROLS"].controls) == [0.0] * 16


def _wp(seq, lat, lon, depth_m, **kw):
    return MissionItem(seq=seq, frame=6, command=16, x=round(lat * 1e7), y=round(lon * 1e7), z=-depth_m, **kw)


def test_waypoint_mission_via_facade(harness):
    sim, vehicle, _ = harness(EST_TRUTH=0.0)
    sim.exchange(sim.step_bytes(0))
    assert vehicle.start_mission(0, -1)[0] is False
    ok, _ = vehicle.set_mission([_wp(0, 47.0, -122.0, 10.0)])
    assert ok and len(vehicle.mission_items()) == 1
    ok, msg = vehicle.start_mission(0, 0)
    assert not ok and "origin" in msg  # no GPS fix and no --origin
    ok, msg = vehicle.set_mission([_wp(0, 47.0, -122.0, -1.0)])   # altitude +1: above the surface
    assert not ok and "item 0" in msg
    assert len(vehicle.mission_items()) == 1                         # the old mission stays
    assert vehicle.set_current_item(3)[0] is False
    assert vehicle.set_mission([])[0] and vehicle.snapshot().mission_state == 1


def test_a_ground_station_mission_thousands_of_km_away_is_refused(harness):
    """Uploads are held to the range a plan file is (`waypoints.MAX_RANGE_M`): from the first
    positional item before the origin is known, from the origin after; the old mission stays."""
    sim, vehicle, _ = harness(EST_TRUTH=0.0)
    sim.exchange(sim.step_bytes(0))
    assert vehicle.set_mission([_wp(0, 47.0, -122.0, 10.0), _wp(1, 47.5, -122.0, 10.0)])[0]   # 56 km
    ok, msg = vehicle.set_mission([_wp(0, 47.0, -122.0, 10.0), _wp(1, 30.0, -122.0, 10.0)])
    assert not ok and msg.startswith("item 1: 1890 km from item 0, beyond the 100 km")
    assert [it.seq for it in vehicle.mission_items()] == [0, 1] and vehicle.mission_items()[1].lat_deg == 47.5


def test_waypoint_mission_flies_reaches_and_completes(harness):
    """Two waypoints 20 m north then 20 m east (truth from a fake HIL_STATE_QUATERNION); the fake
    vehicle is moved onto each waypoint and the mission reports reached items and completes."""
    sim, vehicle, _ = harness(EST_TRUTH=1.0, WP_DEPTH_TOL_M=1.0)
    lat0, lon0 = 47.6, -122.3
    dlat = 20.0 / 111_200.0
    dlon = 20.0 / (111_200.0 * 0.674)
    items = [_wp(0, lat0 + dlat, lon0, 4.0), _wp(1, lat0 + dlat, lon0 + dlon, 6.0)]
    assert vehicle.set_mission(items)[0]

    def step(k, north, east, depth):
        lat, lon = lat0 + north / 111_200.0, lon0 + east / (111_200.0 * 0.674)
        truth = sim.mav.hil_state_quaternion_encode(
            k * 100_000, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7),
            round(-depth * 1000), 200, 0, 0, 0, 0, 0, 0, 0).pack(sim.mav)
        _, msgs = sim.exchange(truth + sim.step_bytes(k * 100_000, depth_m=depth))
        return msgs

    step(0, 0.0, 0.0, 0.0)
    assert vehicle.arm(True, False)[0] and vehicle.start_mission(0, 1)[0]
    msgs = step(10, 0.0, 0.0, 0.0)
    data = status(msgs)
    assert data[FIELD_INDEX["mode"]] == 3.0 and data[FIELD_INDEX["target_depth_m"]] == pytest.approx(4.0)
    assert abs(data[FIELD_INDEX["target_heading_rad"]]) < 0.05          # north, toward item 0
    assert vehicle.snapshot().mission_reached_seq == -1
    step(20, 19.0, 0.0, 1.0)                      # inside the radius but 3 m too shallow: not yet
    assert vehicle.snapshot().mission_reached_seq == -1
    msgs = step(30, 19.0, 0.5, 4.2)
    snap = vehicle.snapshot()
    assert snap.mission_reached_seq == 0 and snap.mission_seq == 1
    assert status(msgs)[FIELD_INDEX["target_depth_m"]] == pytest.approx(6.0)
    msgs = step(40, 20.0, 19.0, 6.5)
    snap = vehicle.snapshot()
    assert snap.mission_reached_seq == 1 and snap.mission_state == MISSION_STATE_COMPLETE
    assert status(msgs)[48] == 1.0 and status(msgs)[FIELD_INDEX["rpm_cmd"]] == 0.0
    texts = [t.text for t in snap.status_texts]
    assert any("Reached item #0" in t for t in texts) and any("mission complete" in t for t in texts)
    seqs = [t.seq for t in snap.status_texts]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)


@pytest.mark.parametrize("text", ["tcp:1.2.3.4:5", "udp:localhost", "udp:h:99999", "udp:h:x"])
def test_bad_hil_address(text):
    with pytest.raises(HilAddressError):
        parse_endpoint(text, Direction.SEND, flag="--hil")


# ---------------------------------------------------------------- the real process


def _spawn(port, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "autopilot", "--hil", f"udp:127.0.0.1:{port}", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)


def test_process_link_lost_exits_nonzero(tmp_path):
    mission = tmp_path / "m.csv"
    mission.write_text(MISSION)
    sim = FakeSim()
    proc = _spawn(sim.port, "--mission", str(mission), "--auto-arm", "--max-rpm", "1500",
                  "--fin-max-deg", "15", "--param", "LINK_TIMEOUT_S=0.5")
    try:
        sim.wait_heartbeat(20.0)
        _, msgs = sim.exchange(sim.step_bytes(0), 10.0)
        assert msgs["HIL_ACTUATOR_CONTROLS"].controls[0] > 0.5
        _, err = proc.communicate(timeout=20)
        assert proc.returncode == 3
        assert "simulator link lost" in err and "Traceback" not in err
    finally:
        proc.kill()
        proc.wait()
        sim.close()


def test_process_sigint_exits_cleanly():
    sim = FakeSim()
    proc = _spawn(sim.port)
    try:
        sim.wait_heartbeat(20.0)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
        assert proc.returncode in (0, 130)
        assert "Traceback" not in err
    finally:
        proc.kill()
        proc.wait()
        sim.close()


@pytest.mark.parametrize("args,fragment", [
    (["--max-rpm", "abc"], "argument --max-rpm: 'abc' is not a number"),
    (["--param", "NOPE=1"], "unknown parameter 'NOPE'"),
    (["--param", "DEPTH_KP=-1"], "parameter DEPTH_KP: value -1 outside"),
    (["--mission", "/nonexistent/m.csv"], "/nonexistent/m.csv: file not found"),
    (["--hil", "udp:nohost"], "expected udp:HOST:PORT"),
])
def test_cli_bad_input_one_line(args, fragment):
    from autopilot.cli import main
    import contextlib
    import io
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(args)
    text = err.getvalue()
    assert rc == 2 and fragment in text and text.count("\n") == 1, text


def test_cli_mission_file_error_names_line(tmp_path):
    from autopilot.cli import main
    import contextlib
    import io
    bad = tmp_path / "bad.csv"
    bad.write_text("t,rpm,heading_deg,depth_m\n0,2000,90,25\n")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["--mission", str(bad), "--max-rpm", "1500"])
    assert rc == 2 and f"{bad}:2: column 'rpm'" in err.getvalue()


class FakeGcs:
    """A GcsService with two sockets: records what each poll drained. Due at once and then every
    `period_s` after each poll, or never (None)."""

    def __init__(self, period_s=None):
        self.socks = []
        for _ in range(2):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            self.socks.append(s)
        self.period_s = period_s
        self.due_s = float("inf") if period_s is None else 0.0
        self.received = []
        self.polls = 0
        self.got_input = threading.Event()
        self.polled = threading.Event()

    @property
    def sockets(self):
        return self.socks

    def next_deadline_s(self):
        return self.due_s

    def poll(self, now_wall_s):
        self.polls += 1
        if self.period_s is not None:
            self.due_s = now_wall_s + self.period_s
        for s in self.socks:
            try:
                while True:
                    self.received.append(s.recv(100))
                    self.got_input.set()
            except BlockingIOError:
                pass
        self.polled.set()

    def close(self):
        for s in self.socks:
            s.close()


def test_gcs_links_polled_at_their_deadlines_reading_their_input_while_hil_frames_are_answered():
    sim, never_due, due = FakeSim(), FakeGcs(), FakeGcs(period_s=0.05)
    link = HilSocket(f"udp:127.0.0.1:{sim.port}")
    vehicle = Vehicle(log=lambda line: None)
    stop = threading.Event()
    th = threading.Thread(target=run, args=(vehicle, link), kwargs={"stop": stop, "gcs": [never_due, due]},
                          daemon=True)
    th.start()
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sim.wait_heartbeat()
        sim.exchange(sim.step_bytes(0))
        client.sendto(b"hello", never_due.socks[1].getsockname())
        client.sendto(b"hi", due.socks[1].getsockname())      # input on the link's second socket
        assert due.got_input.wait(5.0) and due.received == [b"hi"]   # read at its deadline
        _, msgs = sim.exchange(sim.step_bytes(100_000))        # the HIL is still answered
        assert msgs["HIL_ACTUATOR_CONTROLS"].time_usec == 100_000
        due.polled.clear()
        assert due.polled.wait(5.0)                            # polled again without input (due)
        _, msgs = sim.exchange(sim.step_bytes(200_000))
        assert msgs["HIL_ACTUATOR_CONTROLS"].time_usec == 200_000
        assert never_due.polls == 0 and never_due.received == []   # input alone is not a turn
    finally:
        stop.set()
        th.join(5.0)
        client.close()
        never_due.close()
        due.close()
        link.close()
        sim.close()

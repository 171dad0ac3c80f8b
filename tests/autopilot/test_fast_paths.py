"""The autopilot's HIL decoding and encoding agree with pymavlink's: the step datagram's frames
parsed by the contract's fast path equal pymavlink's (on datagrams of a real simulator run and on
hand-built edge cases), the reply and heartbeat encoders byte for byte, and the AP_STATUS list
with the named dict."""

from __future__ import annotations

import math
import os
import random

import numpy as np
import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from auvlink import wire  # noqa: E402
from autopilot.control.controllers import AxisState, ControlOutput  # noqa: E402
from autopilot.navigation.estimator import Estimate  # noqa: E402
from autopilot.hil.link import (  # noqa: E402
    FLAG_LOCKSTEP, MODE_FLAG_ARMED, MODE_FLAG_CUSTOM, decode_step, encode_heartbeat, encode_reply, make_mav,
    step_input,
)
from autopilot.control.pid import PidComponents  # noqa: E402
from auvlink.status import (  # noqa: E402
    AP_STATUS_ARRAY_ID, AP_STATUS_FIELDS, AP_STATUS_LEN, AP_STATUS_NAME, decode_ap_status,
)
from autopilot.hil.status_layout import StatusInputs, status_data  # noqa: E402

NAN, INF = math.nan, math.inf


def _same(a, b) -> bool:
    """Equal values, NaN equal to NaN, recursing into tuples and dataclasses."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b))
    if type(a) is not type(b):
        return False
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if hasattr(a, "__dataclass_fields__"):
        return all(_same(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)
    return a == b


def decode_step_pymavlink(datagram: bytes, mav) -> tuple:
    """decode_step with every frame parsed by pymavlink (the contract's fallback)."""
    msgs, reason = wire.parse_with_pymavlink(datagram, mav)
    if not msgs:
        return None, reason
    frames = [wire.frame_of(m) for m in msgs]
    v1 = [f.name for f in frames if f.mavlink1]
    return (None, f"MAVLink 1 frame {v1[0]} ignored (MAVLink 2 only)") if v1 else (step_input(frames), "")


def _check_fast(datagram: bytes) -> None:
    fast_frames = wire.parse_frames(datagram, wire.STEP_KINDS)
    assert fast_frames is not None, "expected the fast path"
    slow_frames = [wire.frame_of(m) for m in wire.parse_with_pymavlink(datagram, make_mav())[0]]
    assert _same(tuple(fast_frames), tuple(slow_frames))
    fast, fast_reason = decode_step(datagram, make_mav())
    slow, slow_reason = decode_step_pymavlink(datagram, make_mav())
    assert slow is not None and fast_reason == slow_reason == ""
    assert _same(fast, slow), (fast, slow)


# ------------------------------------------------------------------ datagrams


def _sim() -> mavlink2.MAVLink:
    return mavlink2.MAVLink(None, srcSystem=1, srcComponent=51)


def _heartbeat(m):
    return m.heartbeat_encode(mavlink2.MAV_TYPE_GENERIC, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                              mavlink2.MAV_STATE_ACTIVE).pack(m)


def _state_q(m, t, q=(1.0, 0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0), lat=476000000, lon=-1223000000,
             alt=-5000, v=(150, 0, 10), acc=(0, 0, -1000)):
    return m.hil_state_quaternion_encode(t, list(q), *rates, lat, lon, alt, *v, 150, 150, *acc).pack(m)


def _gps(m, t, lat=476000000, lon=-1223000000, alt=0, v=(150, -20, 0), fix=3):
    return m.hil_gps_encode(t, fix, lat, lon, alt, 120, 180, 151, *v, 35999, 9).pack(m)


def _odometry(m, t, v=(1.5, 0.01, -0.02), child=mavlink2.MAV_FRAME_BODY_FRD, quality=100):
    cov = [0.0] * 21
    cov[0] = cov[6] = cov[11] = 1e-4
    cov[15] = cov[18] = cov[20] = NAN
    return m.odometry_encode(t, mavlink2.MAV_FRAME_BODY_FRD, child, NAN, NAN, NAN, [NAN] * 4, *v,
                             NAN, NAN, NAN, [NAN] + [0.0] * 20, cov, 0, 0, quality).pack(m)


def _distance(m, t, cm=1234, orientation=mavlink2.MAV_SENSOR_ROTATION_PITCH_270):
    return m.distance_sensor_encode(t // 1000, 30, 5000, cm, 1, 0, orientation, 4).pack(m)


def _sensor(m, t, acc=(0.01, -0.02, -9.81), gyro=(1e-3, -2e-3, 3e-4), mag=(0.2, 0.01, 0.45),
            p=1063.5, temp=12.5, fields=0x1BFF, sensor_id=0):
    return m.hil_sensor_encode(t, *acc, *gyro, *mag, p, 0.0, -5.0, temp, fields, sensor_id).pack(m)


def _full_step(m, t):
    return (_heartbeat(m) + _state_q(m, t) + _gps(m, t) + _odometry(m, t) + _distance(m, t)
            + _sensor(m, t))


@pytest.fixture(scope="module")
def run_datagrams() -> list[bytes]:
    """Step datagrams of a real in-process lockstep run (the simulator's own encoder), started at
    the surface over a 30 m seafloor: HEARTBEAT, HIL_STATE_QUATERNION, HIL_GPS, ODOMETRY,
    DISTANCE_SENSOR and HIL_SENSOR all occur, with sensor noise."""
    pytest.importorskip("sitl.sim.runner")
    from sitl.plant import state as st
    from sitl.plant.environment import Environment
    from sitl.sim.hil.transport import Datagram
    from sitl.plant.params import load_vehicle
    from sitl.sim.runner import NullLog, RunConfig, SitlRunner
    from sitl.plant.sensors import sensor_params_from_mapping

    from autopilot.app import Vehicle
    from autopilot.mission.events import parse_event_text
    from autopilot.params import DEFAULT_SPECS, ParameterStore

    params = load_vehicle("etv")
    sp = sensor_params_from_mapping(params.sensors, source=str(params.source), overrides={}, noise=True)
    store = ParameterStore(DEFAULT_SPECS, {"MAX_RPM": params.propeller.max_rpm})
    mission = parse_event_text("t,rpm,heading_deg,depth_m\n0,300,90,0\n15,880,180,3\n", "fast.csv",
                               max_rpm=params.propeller.max_rpm, fin_max_deg=15.0)
    vehicle = Vehicle(store, mission, auto_arm=True, log=lambda _s: None)
    recorded: list[bytes] = []

    class Loop:
        address = ("127.0.0.1", 0)
        peer = ("127.0.0.1", 9)

        def __init__(self) -> None:
            self.pending = [vehicle.idle_heartbeat()]

        def set_peer(self, addr) -> None:
            pass

        def send(self, data: bytes) -> bool:
            recorded.append(data)
            reply = vehicle.handle_datagram(data)
            if reply is not None:
                self.pending.append(reply)
            return True

        def has_datagram(self) -> bool:
            return bool(self.pending)

        def recv(self, timeout_s: float):
            return Datagram(self.pending.pop(0), self.peer) if self.pending else None

        def close(self) -> None:
            pass

    env = Environment(seafloor_depth_m=30.0)
    SitlRunner(params, env, sp, RunConfig(dt_s=0.1, duration_s=30.0), Loop(), NullLog(),  # type: ignore[arg-type]
               x0=st.make_state(pos_ned_m=(0.0, 0.0, 0.0))).run()
    return recorded


def test_fast_decoder_matches_pymavlink_on_a_real_run(run_datagrams) -> None:
    assert len(run_datagrams) >= 250
    kinds: set[str] = set()
    mav = mavlink2.MAVLink(None)
    for datagram in run_datagrams:
        kinds.update(msg.get_type() for msg in mav.parse_buffer(datagram))
        _check_fast(datagram)
    assert kinds >= {"HEARTBEAT", "HIL_STATE_QUATERNION", "HIL_GPS", "ODOMETRY", "DISTANCE_SENSOR",
                     "HIL_SENSOR"}


@pytest.mark.parametrize("build", [
    lambda m: _full_step(m, 1_234_500_000),
    # all-zero payloads: MAVLink 2 truncates them to one byte
    lambda m: _state_q(m, 0, q=(0.0,) * 4, lat=0, lon=0, alt=0, v=(0, 0, 0), acc=(0, 0, 0))
    + _sensor(m, 0, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0, 0),
    # non-finite and extreme values
    lambda m: _state_q(m, 2**64 - 1, q=(NAN, INF, -INF, -0.0), rates=(NAN, 1e38, -1e-45),
                       lat=2**31 - 1, lon=-2**31, alt=-2**31, v=(32767, -32768, 0), acc=(-32768, 32767, 1))
    + _gps(m, 2**64 - 1, lat=-900000000, lon=1800000000, alt=2**31 - 1, v=(-32768, 32767, -1), fix=0)
    + _odometry(m, 5, v=(NAN, INF, -INF), quality=-1) + _distance(m, 5, cm=65535)
    + _sensor(m, 2**64 - 1, (NAN, INF, -INF), (3.4e38, -3.4e38, 1e-40), (-0.0, NAN, 0.0), NAN, -INF,
              0xFFFFFFFF, 0),
    # simulator reset bit, a second sensor id, other frames and orientations (ignored)
    lambda m: _sensor(m, 100_000, fields=0x1BFF | (1 << 31)) + _sensor(m, 100_000, p=900.0, sensor_id=1)
    + _odometry(m, 100_000, child=mavlink2.MAV_FRAME_LOCAL_NED)
    + _distance(m, 100_000, orientation=mavlink2.MAV_SENSOR_ROTATION_NONE),
    # two HIL_SENSOR frames: the last one counts, as with pymavlink
    lambda m: _sensor(m, 200_000, p=1000.0) + _sensor(m, 300_000, p=1100.0),
    # no HIL_SENSOR at all (frame None), heartbeat only
    lambda m: _heartbeat(m),
    lambda m: _state_q(m, 7) + _gps(m, 7),
], ids=["all-kinds", "zeros", "extremes", "ignored-variants", "two-sensors", "heartbeat", "no-sensor"])
def test_fast_decoder_matches_pymavlink_on_edge_datagrams(build) -> None:
    m = _sim()
    m.seq = 200
    _check_fast(build(m))


def _signed_sim() -> mavlink2.MAVLink:
    m = _sim()
    m.signing.secret_key = bytes(range(32))
    m.signing.link_id = 1
    m.signing.timestamp = 1
    m.signing.sign_outgoing = True
    return m


def _v1_sensor() -> bytes:
    m = _sim()
    return m.hil_sensor_encode(1, 0, 0, -9.8, 0, 0, 0, 0.2, 0, 0.4, 1013, 0, 0, 10, 0x1BFF, 0).pack(m, force_mavlink1=True)


def _bad_crc() -> bytes:
    d = bytearray(_full_step(_sim(), 10))
    d[-1] ^= 0x55
    return bytes(d)


def _system_time() -> bytes:
    m = _sim()
    return m.system_time_encode(0, 0).pack(m) + _sensor(m, 10)


@pytest.mark.parametrize("datagram", [
    b"",
    b"\x00garbage",
    _full_step(_sim(), 10)[:-3],                      # truncated
    _full_step(_sim(), 10) + b"\xfd\x01",             # trailing junk
    _bad_crc(),
    _v1_sensor(),
    _sensor(_signed_sim(), 10),                       # signed MAVLink 2
    _system_time(),                                   # a kind the step datagram never carries
    bytes([0xFD, 0, 0, 0, 0, 1, 51, 107, 0, 0, 0, 0]),  # zero-length payload
], ids=["empty", "garbage", "truncated", "trailing", "bad-crc", "mavlink1", "signed", "other-kind",
        "zero-length"])
def test_unusual_datagrams_fall_back_to_pymavlink(datagram: bytes) -> None:
    assert wire.parse_frames(datagram, wire.STEP_KINDS) is None
    fast = decode_step(datagram, make_mav())
    slow = decode_step_pymavlink(datagram, make_mav())
    assert _same(fast[0], slow[0]) and fast[1] == slow[1]
    if slow[0] is None:
        assert fast[1] and "\n" not in fast[1]


# ------------------------------------------------------------------ encoders


def _pymavlink_reply(mav, time_usec, controls, armed, status, heartbeat=b"") -> bytes:
    """The reference: what encode_reply packed through pymavlink's message objects."""
    ctl = [float(c) if armed and math.isfinite(c) else 0.0 for c in controls][:16]
    ctl += [0.0] * (16 - len(ctl))
    data = [float(v) for v in status][:AP_STATUS_LEN]
    data += [0.0] * (AP_STATUS_LEN - len(data))
    mode = MODE_FLAG_CUSTOM | (MODE_FLAG_ARMED if armed else 0)
    return (heartbeat + mav.hil_actuator_controls_encode(time_usec, ctl, mode, FLAG_LOCKSTEP).pack(mav)
            + mav.debug_float_array_encode(time_usec, AP_STATUS_NAME.encode(), AP_STATUS_ARRAY_ID,
                                           data).pack(mav))


def test_reply_encoder_is_byte_identical_to_pymavlink() -> None:
    rng = random.Random(7)
    cases = [
        (0, [0.0] * 5, False, [0.0] * 58),
        (100_000, [0.5, -0.25, 0.25, 1.0, -1.0], True, [float(i) for i in range(58)]),
        (2**63, [NAN, INF, -INF, -0.0, 1e-45], True, [NAN, INF, -INF, -0.0] + [3.4e38] * 54),
        (123, [0.1] * 20, True, [1.5] * 70),          # too long: cut to 16 / 58
        (456, [0.3], True, [2.0, 0.0, 0.0]),           # too short: zero-padded, then truncated
        (789, np.array([0.2, 0.1, 0.0, 1.0, -1.0]), True, np.linspace(-1.0, 1.0, 58)),  # numpy
        (790, (1, 0, -1, 0, 0), True, tuple(range(58))),  # ints and bools
        (791, [True, False], True, [True] * 58),
    ]
    cases += [(rng.randrange(2**40), [rng.uniform(-1, 1) for _ in range(5)], rng.random() < 0.5,
               [rng.choice((0.0, NAN, rng.uniform(-1e4, 1e4))) for _ in range(58)]) for _ in range(200)]
    for seq in (0, 1, 255):
        for t_us, ctl, armed, status in cases:
            fast_mav, ref_mav = make_mav(), make_mav()
            fast_mav.seq = ref_mav.seq = seq
            hb = encode_heartbeat(make_mav(), armed, 3) if t_us % 2 else b""
            assert encode_reply(fast_mav, t_us, ctl, armed, status, hb) == \
                _pymavlink_reply(ref_mav, t_us, ctl, armed, status, hb)


def test_reply_decodes_back_with_pymavlink() -> None:
    status = [float(i) * 0.5 for i in range(58)]
    reply = encode_reply(make_mav(), 4_200_000, [0.5, 0.1, -0.1, 0.2, -0.2], True, status)
    msgs = mavlink2.MAVLink(None).parse_buffer(reply)
    assert [m.get_type() for m in msgs] == ["HIL_ACTUATOR_CONTROLS", "DEBUG_FLOAT_ARRAY"]
    hac, dfa = msgs
    assert hac.time_usec == dfa.time_usec == 4_200_000
    assert hac.controls[:5] == pytest.approx([0.5, 0.1, -0.1, 0.2, -0.2], abs=1e-7)
    assert hac.mode == MODE_FLAG_CUSTOM | MODE_FLAG_ARMED and hac.flags == FLAG_LOCKSTEP
    assert dfa.name == AP_STATUS_NAME and dfa.array_id == AP_STATUS_ARRAY_ID
    assert list(dfa.data) == pytest.approx(status)


def test_heartbeat_encoder_is_byte_identical_to_pymavlink() -> None:
    for armed in (False, True):
        for mode in (0, 3, 19, 2**32 - 1):
            for status in (mavlink2.MAV_STATE_ACTIVE, mavlink2.MAV_STATE_STANDBY):
                ref = make_mav()
                want = ref.heartbeat_encode(
                    mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_GENERIC,
                    MODE_FLAG_CUSTOM | (MODE_FLAG_ARMED if armed else 0), mode, status).pack(ref)
                assert encode_heartbeat(make_mav(), armed, mode, status) == want


def test_signing_link_goes_through_pymavlink() -> None:
    mav = make_mav()
    mav.signing.secret_key = bytes(32)
    mav.signing.sign_outgoing = True
    reply = encode_reply(mav, 1, [0.1] * 5, True, [0.0] * 58, encode_heartbeat(mav, True, 3))
    assert reply[2] & mavlink2.MAVLINK_IFLAG_SIGNED  # the first frame carries a signature
    assert len(reply) == sum(len(m.get_msgbuf()) for m in mavlink2.MAVLink(None).parse_buffer(reply))


# ------------------------------------------------------------------ AP_STATUS


def _estimate(**kw) -> Estimate:
    base = dict(time_usec=1_000_000, q_nb=(1.0, 0.0, 0.0, 0.0), roll_rad=0.01, pitch_rad=-0.02,
                yaw_rad=1.5, omega_body_rad_s=(0.001, 0.002, -0.003), euler_rates_rad_s=(0.0, 0.0, 0.0),
                v_body_m_s=(1.5, 0.01, 0.02), v_ned_m_s=(0.1, 1.5, 0.02), pos_ned_m=(10.0, -20.0, 5.0),
                depth_m=5.0, depth_rate_m_s=0.05, speed_m_s=1.5001, lat_deg=47.6, lon_deg=-122.3,
                origin=(47.6, -122.3), altitude_m=None, velocity_source="dvl", present=0x2003FF,
                health=0x20038F)
    base.update(kw)
    return Estimate(**base)  # type: ignore[arg-type]


def _output() -> ControlOutput:
    return ControlOutput(
        AxisState(1.5, PidComponents(0.9, 0.01, -0.2), -0.05, False, True),
        AxisState(-12.0, PidComponents(-3.6, -0.1, 0.4), 0.06, False, True),
        AxisState(0.5, PidComponents(0.0, 0.0, 0.0), 0.0, True, False),
        0.06, -0.05, 0.0, 880.0, (0.06, 0.06, -0.05, -0.05))


@pytest.mark.parametrize("mission_state", [0, 1, 2, 3])  # MISSION_STATE_CODES
@pytest.mark.parametrize("target_ne", [None, (100.0, -50.0)])
@pytest.mark.parametrize("source", ["rpm", "dvl", "truth", "other"])
def test_status_data_places_each_value_at_its_named_slot(mission_state, target_ne, source) -> None:
    s = StatusInputs(mode=3, armed=True, mission_item=2, control_updated=source == "dvl",
                     estimate=_estimate(velocity_source=source), output=_output(),
                     target_depth_m=15.0, target_heading_rad=-1.2, target_rpm=880.0, rpm_cmd=870.0,
                     fins_rad=(0.06, 0.06, -0.05, -0.05), target_ne=target_ne,
                     mission_state=mission_state, mission_time_s=12.5, max_rpm=2200.0, fin_max_deg=15.0)
    data = status_data(s)
    assert len(data) == AP_STATUS_LEN and all(type(v) is float for v in data)
    got = decode_ap_status(data)          # by the contract's names (docs/hil.md AP_STATUS layout)
    expected = {"mode": 3.0, "armed": 1.0, "mission_item": 2.0, "control_updated": float(source == "dvl"),
                "est_north_m": 10.0, "est_down_m": 5.0, "est_depth_m": 5.0, "est_yaw_rad": 1.5,
                "est_u_m_s": 1.5, "est_r_rad_s": -0.003, "target_depth_m": 15.0, "target_heading_rad": -1.2,
                "target_roll_rad": 0.0, "target_rpm": 880.0, "depth_error_m": 1.5, "depth_p": 0.9,
                "heading_error_rad": math.radians(-12.0), "heading_i": -0.1, "roll_error_rad": math.radians(0.5),
                "rpm_cmd": 870.0, "fin_port_elevator_cmd_rad": -0.05, "depth_in_deadband": 0.0,
                "roll_control_active": 0.0, "est_speed_m_s": 1.5001, "depth_rate_m_s": 0.05,
                "mission_complete": float(mission_state == 3), "mission_state": float(mission_state),
                "mission_time_s": 12.5, "sensor_health": float(0x20038F),
                "velocity_source": float({"rpm": 0, "dvl": 1, "truth": 2}.get(source, 0)),
                "max_rpm": 2200.0, "fin_max_deg": 15.0}
    for name, value in expected.items():
        assert got[name] == pytest.approx(value), name
    if target_ne is None:
        assert math.isnan(got["target_north_m"]) and math.isnan(got["target_east_m"])
    else:
        assert (got["target_north_m"], got["target_east_m"]) == target_ne


def test_status_data_every_slot_by_name() -> None:
    """Every input distinct: each of the 58 slots holds its named value (the contract's layout)."""
    est = _estimate(pos_ned_m=(10.5, -20.25, 5.125), depth_m=5.0625, roll_rad=0.011, pitch_rad=-0.021,
                    yaw_rad=1.51, v_body_m_s=(1.52, 0.013, 0.023), omega_body_rad_s=(0.0011, 0.0021, -0.0031),
                    speed_m_s=1.5001, depth_rate_m_s=0.051, health=0x20038F, velocity_source="truth")
    out = ControlOutput(AxisState(1.25, PidComponents(0.91, 0.012, -0.21), -0.05, True, False),
                        AxisState(-12.5, PidComponents(-3.61, -0.11, 0.41), 0.061, False, True),
                        AxisState(0.75, PidComponents(0.31, 0.032, -0.051), 0.0071, False, True),
                        0.062, -0.052, 0.0072, 880.0, (0.063, 0.064, -0.053, -0.054))
    s = StatusInputs(mode=19, armed=True, mission_item=7, control_updated=False, estimate=est, output=out,
                     target_depth_m=15.5, target_heading_rad=-1.25, target_rpm=881.0, rpm_cmd=870.5,
                     fins_rad=(0.065, 0.066, -0.055, -0.056), target_ne=(100.5, -50.5), mission_state=3,
                     mission_time_s=12.5, max_rpm=2200.0, fin_max_deg=15.5, mission_loads=4)
    want = {"mode": 19, "armed": 1, "mission_item": 7, "control_updated": 0, "est_north_m": 10.5,
            "est_east_m": -20.25, "est_down_m": 5.125, "est_depth_m": 5.0625, "est_roll_rad": 0.011,
            "est_pitch_rad": -0.021, "est_yaw_rad": 1.51, "est_u_m_s": 1.52, "est_v_m_s": 0.013,
            "est_w_m_s": 0.023, "est_p_rad_s": 0.0011, "est_q_rad_s": 0.0021, "est_r_rad_s": -0.0031,
            "target_depth_m": 15.5, "target_heading_rad": -1.25, "target_roll_rad": 0.0, "target_rpm": 881.0,
            "depth_error_m": 1.25, "depth_p": 0.91, "depth_i": 0.012, "depth_d": -0.21, "elevator_cmd_rad": -0.052,
            "heading_error_rad": math.radians(-12.5), "heading_p": -3.61, "heading_i": -0.11, "heading_d": 0.41,
            "rudder_cmd_rad": 0.062, "roll_error_rad": math.radians(0.75), "roll_p": 0.31, "roll_i": 0.032,
            "roll_d": -0.051, "roll_cmd_rad": 0.0072, "rpm_cmd": 870.5, "fin_upper_rudder_cmd_rad": 0.065,
            "fin_lower_rudder_cmd_rad": 0.066, "fin_port_elevator_cmd_rad": -0.055,
            "fin_starboard_elevator_cmd_rad": -0.056, "depth_in_deadband": 1, "heading_in_deadband": 0,
            "roll_control_active": 1, "est_speed_m_s": 1.5001, "target_north_m": 100.5, "target_east_m": -50.5,
            "depth_rate_m_s": 0.051, "mission_complete": 1, "mission_state": 3, "mission_time_s": 12.5,
            "sensor_health": 0x20038F, "velocity_source": 2, "max_rpm": 2200.0, "fin_max_deg": 15.5,
            "mission_loads": 4, "reserved_56": 0.0, "reserved_57": 0.0}
    assert sorted(want) == sorted(AP_STATUS_FIELDS)
    data = status_data(s)
    assert all(type(v) is float for v in data)
    assert decode_ap_status(data) == {name: float(v) for name, v in want.items()}
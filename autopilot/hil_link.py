"""The autopilot end of the HIL link (docs/hil.md): MAVLink 2 decode/encode and the UDP socket.

The codec functions are pure (the caller owns the MAVLink objects); :class:`HilSocket` is the
only place the autopilot opens the HIL socket. Malformed input never raises: the decoder returns
None and a one-line reason.
"""

from __future__ import annotations

import math
import socket
from dataclasses import dataclass
from typing import Any, Sequence

from pymavlink.dialects.v20 import common as mavlink2

from autopilot.estimator import Altimeter, DvlVelocity, GpsFix, SensorFrame, TruthState
from autopilot.status_layout import AP_STATUS_ARRAY_ID, AP_STATUS_LEN, AP_STATUS_NAME

AP_SYSID = 1
AP_COMPID = 1
SIM_COMPID = 51
MAVLINK_V2_MARKER = 0xFD
N_CONTROLS = 16
MODE_FLAG_ARMED = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
MODE_FLAG_CUSTOM = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
FLAG_LOCKSTEP = mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
DEFAULT_HIL = "udp:127.0.0.1:4560"


class HilAddressError(ValueError):
    """A bad ``--hil`` address (one line)."""


def parse_address(text: str) -> tuple[str, int]:
    """``udp:HOST:PORT`` (or ``HOST:PORT``) → (host, port)."""
    body = text[4:] if text.startswith("udp:") else text
    if text.startswith(("tcp:", "serial:")):
        raise HilAddressError(f"--hil {text!r}: only udp:HOST:PORT is supported")
    host, sep, port_text = body.rpartition(":")
    if not sep or not host:
        raise HilAddressError(f"--hil {text!r}: expected udp:HOST:PORT")
    try:
        port = int(port_text)
    except ValueError:
        raise HilAddressError(f"--hil {text!r}: port {port_text!r} is not an integer") from None
    if not 1 <= port <= 65535:
        raise HilAddressError(f"--hil {text!r}: port {port} outside 1..65535")
    return host, port


def make_mav(src_system: int = AP_SYSID, src_component: int = AP_COMPID) -> mavlink2.MAVLink:
    """A MAVLink 2 object without a file, robust parsing on."""
    mav = mavlink2.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    mav.robust_parsing = True
    return mav


@dataclass(frozen=True)
class StepInput:
    """One simulator datagram, decoded into the estimator's dataclasses."""

    frame: SensorFrame | None
    gps: GpsFix | None
    dvl: DvlVelocity | None
    truth: TruthState | None
    altimeter: Altimeter | None
    heartbeat: bool
    reset: bool


def _parse(datagram: bytes, mav: mavlink2.MAVLink) -> tuple[list[Any], str]:
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
    mav.have_prefix_error = False
    try:
        msgs = mav.parse_buffer(datagram) or []
        leftover = mav.buf_len()
    except Exception as exc:  # pymavlink raises assorted errors on hostile input
        return [], f"unparsable datagram ({len(datagram)} B): {type(exc).__name__}"
    finally:
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
    bad = [m for m in msgs if m.get_type() == "BAD_DATA"]
    if bad:
        reason = getattr(bad[0], "reason", "bad data")
        return [], f"malformed MAVLink in datagram ({len(datagram)} B): {reason}"
    if leftover:
        return [], f"truncated MAVLink frame ({leftover} of {len(datagram)} B left over)"
    if not msgs:
        return [], f"no MAVLink frame in datagram ({len(datagram)} B)"
    for m in msgs:
        if m.get_msgbuf()[:1] != bytes([MAVLINK_V2_MARKER]):
            return [], f"MAVLink 1 frame {m.get_type()} ignored (MAVLink 2 only)"
    return msgs, ""


def _vec(*values: float) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))


def decode_step(datagram: bytes, mav: mavlink2.MAVLink) -> tuple[StepInput | None, str]:
    """Decode a simulator datagram; (None, reason) when malformed or not from the simulator."""
    msgs, reason = _parse(datagram, mav)
    if not msgs:
        return None, reason
    frame = gps = dvl = truth = alt = None
    heartbeat = reset = False
    for m in msgs:
        kind = m.get_type()
        if kind == "HIL_SENSOR":
            if int(getattr(m, "id", 0)) != 0:
                continue
            frame = SensorFrame(
                int(m.time_usec), _vec(m.xacc, m.yacc, m.zacc), _vec(m.xgyro, m.ygyro, m.zgyro),
                _vec(m.xmag, m.ymag, m.zmag), float(m.abs_pressure), float(m.temperature),
                int(m.fields_updated) & 0x1FFF)
            reset = bool(int(m.fields_updated) & (1 << 31))
        elif kind == "HIL_GPS":
            gps = GpsFix(int(m.time_usec), int(m.fix_type), m.lat * 1e-7, m.lon * 1e-7,
                         m.alt * 1e-3, _vec(m.vn * 0.01, m.ve * 0.01, m.vd * 0.01))
        elif kind == "ODOMETRY":
            if int(m.child_frame_id) == mavlink2.MAV_FRAME_BODY_FRD:
                dvl = DvlVelocity(int(m.time_usec), _vec(m.vx, m.vy, m.vz), int(m.quality))
        elif kind == "HIL_STATE_QUATERNION":
            q = tuple(float(x) for x in m.attitude_quaternion)
            truth = TruthState(int(m.time_usec), q,  # type: ignore[arg-type]
                               _vec(m.rollspeed, m.pitchspeed, m.yawspeed),
                               m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3,
                               _vec(m.vx * 0.01, m.vy * 0.01, m.vz * 0.01))
        elif kind == "DISTANCE_SENSOR":
            if int(m.orientation) == mavlink2.MAV_SENSOR_ROTATION_PITCH_270:
                alt = Altimeter(m.current_distance * 0.01)
        elif kind == "HEARTBEAT":
            heartbeat = True
    return StepInput(frame, gps, dvl, truth, alt, heartbeat, reset), ""


def encode_heartbeat(mav: mavlink2.MAVLink, armed: bool, custom_mode: int,
                     system_status: int = mavlink2.MAV_STATE_ACTIVE) -> bytes:
    """HEARTBEAT: MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_GENERIC, custom mode (ArduSub numbers)."""
    base = MODE_FLAG_CUSTOM | (MODE_FLAG_ARMED if armed else 0)
    return mav.heartbeat_encode(mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_GENERIC,
                                base, int(custom_mode), system_status).pack(mav)


def encode_reply(mav: mavlink2.MAVLink, time_usec: int, controls: Sequence[float], armed: bool,
                 status: Sequence[float], heartbeat: bytes = b"") -> bytes:
    """One answer datagram: [HEARTBEAT] + HIL_ACTUATOR_CONTROLS + DEBUG_FLOAT_ARRAY AP_STATUS.
    Controls are zeroed while disarmed; NaN controls are sent as 0."""
    ctl = [float(c) if armed and math.isfinite(c) else 0.0 for c in controls][:N_CONTROLS]
    ctl += [0.0] * (N_CONTROLS - len(ctl))
    mode = MODE_FLAG_CUSTOM | (MODE_FLAG_ARMED if armed else 0)
    data = [float(v) for v in status][:AP_STATUS_LEN]
    data += [0.0] * (AP_STATUS_LEN - len(data))
    out = mav.hil_actuator_controls_encode(int(time_usec), ctl, mode, FLAG_LOCKSTEP).pack(mav)
    out += mav.debug_float_array_encode(int(time_usec), AP_STATUS_NAME.encode(),
                                        AP_STATUS_ARRAY_ID, data).pack(mav)
    return heartbeat + out


class HilSocket:
    """UDP socket connected to the simulator (it listens; we speak first)."""

    def __init__(self, address: str = DEFAULT_HIL) -> None:
        host, port = parse_address(address)
        try:
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise HilAddressError(f"--hil {address!r}: cannot resolve {host!r}: {exc}") from None
        family, _, _, _, sockaddr = infos[0]
        self.address = sockaddr
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.connect(sockaddr)

    def send(self, data: bytes) -> None:
        try:
            self.sock.send(data)
        except (ConnectionRefusedError, BlockingIOError, InterruptedError):
            pass  # simulator not listening yet / transient: UDP is best effort

    def recv(self, timeout_s: float) -> bytes | None:
        """One datagram, or None after ``timeout_s`` (or an ICMP 'refused' from no listener)."""
        self.sock.settimeout(timeout_s)
        try:
            return self.sock.recv(65535)
        except (socket.timeout, ConnectionRefusedError, InterruptedError):
            return None

    def fileno(self) -> int:
        """For ``select``."""
        return self.sock.fileno()

    def recv_nowait(self) -> bytes | None:
        """One pending datagram, or None at once (nothing pending, or an ICMP 'refused')."""
        try:
            return self.sock.recv(65535, socket.MSG_DONTWAIT)
        except (BlockingIOError, ConnectionRefusedError, InterruptedError):
            return None

    def close(self) -> None:
        self.sock.close()

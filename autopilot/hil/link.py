"""The autopilot end of the HIL link (docs/hil.md): the step datagram into the estimator's
inputs, the answer datagram, and the UDP socket. Frames are packed and parsed by the contract
(`auvlink.wire`).

The codec functions are pure (the caller owns the MAVLink objects); :class:`HilSocket` is the
only place the autopilot opens the HIL socket. Malformed input never raises: the decoder returns
None and a one-line reason.
"""

from __future__ import annotations

import math
import socket
from dataclasses import dataclass
from typing import Sequence

from pymavlink.dialects.v20 import common as mavlink2

from auvlink import wire
from auvlink.controls import N_CONTROLS
from auvlink.endpoints import Direction, Endpoint, parse_endpoint, set_receive_timeout
from auvlink.ids import AP_AUTOPILOT, AP_COMPID, AP_MAV_TYPE, AP_SYSID, DEFAULT_HIL
from auvlink.status import AP_STATUS_ARRAY_ID, AP_STATUS_NAME, status_array
from autopilot.hil.messages import Altimeter, DvlVelocity, GpsFix, SensorFrame, TruthState

MODE_FLAG_ARMED = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
MODE_FLAG_CUSTOM = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
FLAG_LOCKSTEP = mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
_FRAME_BODY_FRD = mavlink2.MAV_FRAME_BODY_FRD
_PITCH_270 = mavlink2.MAV_SENSOR_ROTATION_PITCH_270
_AP_STATUS_NAME_BYTES = AP_STATUS_NAME.encode()


def make_mav(src_system: int = AP_SYSID, src_component: int = AP_COMPID) -> mavlink2.MAVLink:
    """A MAVLink 2 object without a file, robust parsing on."""
    return wire.make_mav(src_system, src_component)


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


def decode_step(datagram: bytes, mav: mavlink2.MAVLink) -> tuple[StepInput | None, str]:
    """Decode a simulator datagram; (None, reason) when malformed or not MAVLink 2."""
    frames = wire.parse_frames(datagram, wire.STEP_KINDS, mav.signing)
    if frames is None:  # not the usual datagram: pymavlink, its diagnostics, and MAVLink 1 refused
        msgs, reason = wire.parse_with_pymavlink(datagram, mav)
        if not msgs:
            return None, reason
        frames = [wire.frame_of(m) for m in msgs]
        for f in frames:
            if f.mavlink1:
                return None, f"MAVLink 1 frame {f.name} ignored (MAVLink 2 only)"
    return step_input(frames), ""


_SENSOR = wire.HIL_SENSOR.getter("time_usec", "xacc", "yacc", "zacc", "xgyro", "ygyro", "zgyro",
                                 "xmag", "ymag", "zmag", "abs_pressure", "temperature", "fields_updated", "id")
_GPS = wire.HIL_GPS.getter("time_usec", "fix_type", "lat", "lon", "alt", "vn", "ve", "vd")
_DVL = wire.ODOMETRY.getter("time_usec", "child_frame_id", "vx", "vy", "vz", "quality")
_TRUTH = wire.HIL_STATE_QUATERNION.getter("time_usec", "attitude_quaternion", "rollspeed", "pitchspeed",
                                          "yawspeed", "lat", "lon", "alt", "vx", "vy", "vz")
_ALTIMETER = wire.DISTANCE_SENSOR.getter("orientation", "current_distance")


def step_input(frames: list[wire.Frame]) -> StepInput:
    """The estimator's inputs from a step datagram's frames (units: docs/hil.md). Only HIL_SENSOR
    id 0, DVL velocity in the body FRD frame and a downward altimeter count; the last of each wins."""
    frame = gps = dvl = truth = alt = None
    heartbeat = reset = False
    for name, _sys, _comp, v, _v1 in frames:
        if name == "HIL_SENSOR":
            t, ax, ay, az, gx, gy, gz, mx, my, mz, p, temp, updated, sensor_id = _SENSOR(v)
            if sensor_id != 0:
                continue
            frame = SensorFrame(t, (ax, ay, az), (gx, gy, gz), (mx, my, mz), p, temp, updated & 0x1FFF)
            reset = bool(updated & (1 << 31))
        elif name == "HIL_GPS":
            t, fix, lat, lon, alt_mm, vn, ve, vd = _GPS(v)
            gps = GpsFix(t, fix, lat * 1e-7, lon * 1e-7, alt_mm * 1e-3, (vn * 0.01, ve * 0.01, vd * 0.01))
        elif name == "ODOMETRY":
            t, child_frame, vx, vy, vz, quality = _DVL(v)
            if child_frame == _FRAME_BODY_FRD:
                dvl = DvlVelocity(t, (vx, vy, vz), quality)
        elif name == "HIL_STATE_QUATERNION":
            t, q, p_rate, q_rate, r_rate, lat, lon, alt_mm, vx, vy, vz = _TRUTH(v)
            truth = TruthState(t, q, (p_rate, q_rate, r_rate), lat * 1e-7, lon * 1e-7, alt_mm * 1e-3,
                               (vx * 0.01, vy * 0.01, vz * 0.01))
        elif name == "DISTANCE_SENSOR":
            orientation, distance_cm = _ALTIMETER(v)
            if orientation == _PITCH_270:
                alt = Altimeter(distance_cm * 0.01)
        elif name == "HEARTBEAT":
            heartbeat = True
    return StepInput(frame, gps, dvl, truth, alt, heartbeat, reset)


def encode_heartbeat(mav: mavlink2.MAVLink, armed: bool, custom_mode: int,
                     system_status: int = mavlink2.MAV_STATE_ACTIVE) -> bytes:
    """HEARTBEAT: MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_GENERIC, custom mode (ArduSub numbers)."""
    base = MODE_FLAG_CUSTOM | (MODE_FLAG_ARMED if armed else 0)
    return wire.HEARTBEAT.pack(mav, type=AP_MAV_TYPE, autopilot=AP_AUTOPILOT, base_mode=base,
                               custom_mode=int(custom_mode), system_status=system_status)


def encode_reply(mav: mavlink2.MAVLink, time_usec: int, controls: Sequence[float], armed: bool,
                 status: Sequence[float], heartbeat: bytes = b"") -> bytes:
    """One answer datagram: [HEARTBEAT] + HIL_ACTUATOR_CONTROLS + DEBUG_FLOAT_ARRAY AP_STATUS.
    Controls are zeroed while disarmed; NaN controls are sent as 0."""
    # struct converts each value with float() itself (as pymavlink's pack does)
    if armed:
        ctl = [c if math.isfinite(c) else 0.0 for c in controls[:N_CONTROLS]]
        ctl += [0.0] * (N_CONTROLS - len(ctl))
    else:
        ctl = [0.0] * N_CONTROLS
    mode = MODE_FLAG_CUSTOM | (MODE_FLAG_ARMED if armed else 0)
    t_us = int(time_usec)
    return b"".join((
        heartbeat,
        wire.HIL_ACTUATOR_CONTROLS.pack(mav, time_usec=t_us, controls=ctl, mode=mode, flags=FLAG_LOCKSTEP),
        wire.DEBUG_FLOAT_ARRAY.pack(mav, time_usec=t_us, name=_AP_STATUS_NAME_BYTES, array_id=AP_STATUS_ARRAY_ID,
                                    data=status_array(status)),
    ))


class HilSocket:
    """UDP socket connected to the simulator (it listens; we speak first)."""

    def __init__(self, address: str | Endpoint = DEFAULT_HIL) -> None:
        endpoint = address if isinstance(address, Endpoint) else parse_endpoint(address, Direction.SEND, flag="--hil")
        self.address = endpoint.address
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(self.address)
        self._timeout_s: float | None = None

    def send(self, data: bytes) -> None:
        try:
            self.sock.send(data)
        except (ConnectionRefusedError, BlockingIOError, InterruptedError):
            pass  # simulator not listening yet / transient: UDP is best effort

    def recv(self, timeout_s: float) -> bytes | None:
        """One datagram, or None after ``timeout_s`` (or an ICMP 'refused' from no listener).

        The socket stays in blocking mode with the timeout as ``SO_RCVTIMEO`` (set when it
        changes), so a wait is one system call and :meth:`recv_nowait` returns at once."""
        if timeout_s <= 0.0:
            return self.recv_nowait()
        if timeout_s != self._timeout_s:
            set_receive_timeout(self.sock, timeout_s)
            self._timeout_s = timeout_s
        try:
            return self.sock.recv(65535)
        except (BlockingIOError, ConnectionRefusedError, InterruptedError):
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

"""The simulator's side of the HIL messages (docs/hil.md), pure: no sockets, no clocks.

What goes into the step datagram and what is read from the answer; the frames themselves are
packed and parsed by the link contract (`auvlink.wire`). The caller owns the `MAVLink` objects
(one for sending per link: its sequence number and ids; one for parsing: its signing settings).
Malformed or foreign input never raises: the decoders return None and a one-line reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from pymavlink.dialects.v20 import common as mavlink2

from auvlink import wire
from auvlink.controls import N_CONTROLS
from auvlink.ids import AP_AUTOPILOT, AP_MAV_TYPE, SIM_AUTOPILOT, SIM_COMPID, SIM_MAV_TYPE, SIM_SYSID
from auvlink.status import AP_STATUS_ARRAY_ID, AP_STATUS_LEN, AP_STATUS_NAME, status_array
from sitl.plant.model import saturating_round
from sitl.plant.sensors import SensorFrame

G0_M_S2 = 9.80665                     # standard gravity, for the mG fields of HIL_STATE_QUATERNION
MAV_FRAME_BODY_FRD = mavlink2.MAV_FRAME_BODY_FRD
MAV_MODE_FLAG_SAFETY_ARMED = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP = mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
_AP_STATUS_NAME_BYTES = AP_STATUS_NAME.encode()


def make_mav(srcSystem: int = SIM_SYSID, srcComponent: int = SIM_COMPID) -> mavlink2.MAVLink:
    """A MAVLink 2 object (no file) for packing and parsing whole datagrams."""
    return wire.make_mav(srcSystem, srcComponent)


@dataclass(frozen=True)
class Truth:
    """Ground truth for HIL_STATE_QUATERNION at step k."""

    q_nb: np.ndarray               # (4,) w, x, y, z, body → NED
    omega_body_rad_s: np.ndarray   # (3,)
    lat_deg: float
    lon_deg: float
    alt_m: float                   # = −depth
    vel_ned_m_s: np.ndarray        # (3,)
    speed_through_water_m_s: float
    specific_force_body_m_s2: np.ndarray  # (3,)


_I16, _I32 = (-32768, 32767), (-(2**31), 2**31 - 1)


def _bounds(*fields: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) arrays of a message's integer fields, in the order its values are given."""
    return np.array([f[0] for f in fields], dtype=float), np.array([f[1] for f in fields], dtype=float)


def _integers(values: Sequence[float], bounds: tuple[np.ndarray, np.ndarray]) -> list[int]:
    """The values rounded (half to even) and saturated into their integer fields; NaN → 0 (the
    runner stops on a non-finite state). One compiled call per message (`model.saturating_round`)."""
    return saturating_round(np.array(values, dtype=float), *bounds).tolist()


# lat, lon, alt, vx, vy, vz, ind_airspeed = true_airspeed, xacc, yacc, zacc
_STATE_FIELDS = _bounds(_I32, _I32, _I32, _I16, _I16, _I16, (0, 65534), _I16, _I16, _I16)
# lat, lon, alt, eph, epv, vel, vn, ve, vd, cog
_GPS_FIELDS = _bounds(_I32, _I32, _I32, (0, 65534), (0, 65534), (0, 65534), _I16, _I16, _I16, (0, 35999))
# min_distance, max_distance, current_distance
_DISTANCE_FIELDS = _bounds((0, 65534), (0, 65534), (0, 65534))


def warm_up() -> None:
    """Load (or, with an empty cache, compile) the codec's kernel now rather than at the first step."""
    _integers((0.0,) * 3, _DISTANCE_FIELDS)


def encode_step(frame: SensorFrame, truth: Truth, mav: mavlink2.MAVLink, *, heartbeat: bool) -> bytes:
    """One datagram for step k in the docs/hil.md order: HEARTBEAT?, HIL_STATE_QUATERNION,
    HIL_GPS?, ODOMETRY?, DISTANCE_SENSOR?, HIL_SENSOR (last). `time_usec` = frame.time_usec."""
    t_us = int(frame.time_usec)
    parts: list[bytes] = []
    if heartbeat:
        parts.append(wire.HEARTBEAT.pack(mav, type=SIM_MAV_TYPE, autopilot=SIM_AUTOPILOT, base_mode=0,
                                         custom_mode=0, system_status=mavlink2.MAV_STATE_ACTIVE))
    parts.append(_state_quaternion(t_us, truth, mav))
    if frame.gps is not None:
        parts.append(_gps(t_us, frame.gps, mav))
    if frame.dvl is not None:
        parts.append(_odometry(t_us, frame.dvl, mav))
    if frame.altimeter is not None:
        parts.append(_distance(t_us, frame.altimeter, mav))
    ax, ay, az = np.asarray(frame.accel_m_s2, dtype=float).tolist()
    gx, gy, gz = np.asarray(frame.gyro_rad_s, dtype=float).tolist()
    mx, my, mz = np.asarray(frame.mag_gauss, dtype=float).tolist()
    parts.append(wire.HIL_SENSOR.pack(
        mav, time_usec=t_us, xacc=ax, yacc=ay, zacc=az, xgyro=gx, ygyro=gy, zgyro=gz, xmag=mx, ymag=my, zmag=mz,
        abs_pressure=float(frame.abs_pressure_hpa), diff_pressure=0.0, pressure_alt=float(frame.pressure_alt_m),
        temperature=float(frame.temperature_c), fields_updated=int(frame.fields_updated), id=0))
    return b"".join(parts)


def _state_quaternion(t_us: int, truth: Truth, mav: mavlink2.MAVLink) -> bytes:
    """HIL_STATE_QUATERNION: truth (velocities cm/s, specific force mG, lat/lon degE7, alt mm)."""
    vn, ve, vd = np.asarray(truth.vel_ned_m_s, dtype=float).tolist()
    fx, fy, fz = np.asarray(truth.specific_force_body_m_s2, dtype=float).tolist()
    spd = truth.speed_through_water_m_s * 100.0
    lat, lon, alt, vx, vy, vz, airspeed, xacc, yacc, zacc = _integers(
        (truth.lat_deg * 1e7, truth.lon_deg * 1e7, truth.alt_m * 1000.0, vn * 100.0, ve * 100.0, vd * 100.0, spd,
         fx / G0_M_S2 * 1000.0, fy / G0_M_S2 * 1000.0, fz / G0_M_S2 * 1000.0), _STATE_FIELDS)
    p, q, r = np.asarray(truth.omega_body_rad_s, dtype=float).tolist()
    return wire.HIL_STATE_QUATERNION.pack(
        mav, time_usec=t_us, attitude_quaternion=np.asarray(truth.q_nb, dtype=float).tolist(), rollspeed=p,
        pitchspeed=q, yawspeed=r, lat=lat, lon=lon, alt=alt, vx=vx, vy=vy, vz=vz, ind_airspeed=airspeed,
        true_airspeed=airspeed, xacc=xacc, yacc=yacc, zacc=zacc)


def _gps(t_us: int, g: Any, mav: mavlink2.MAVLink) -> bytes:
    """HIL_GPS: a 3D fix; course over ground unknown (65535) below 5 cm/s."""
    vn, ve, vd = (float(a) for a in g.vel_ned_m_s)
    ground = math.hypot(vn, ve)
    lat, lon, alt, eph, epv, vel, vn_cm, ve_cm, vd_cm, cog = _integers(
        (g.lat_deg * 1e7, g.lon_deg * 1e7, g.alt_m * 1000.0, g.hdop * 100.0, g.vdop * 100.0, ground * 100.0,
         vn * 100.0, ve * 100.0, vd * 100.0, math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0), _GPS_FIELDS)
    return wire.HIL_GPS.pack(
        mav, time_usec=t_us, fix_type=3, lat=lat, lon=lon, alt=alt, eph=eph, epv=epv, vel=vel, vn=vn_cm, ve=ve_cm,
        vd=vd_cm, cog=cog if ground > 0.05 else 65535, satellites_visible=int(g.satellites))


def _odometry(t_us: int, d: Any, mav: mavlink2.MAVLink) -> bytes:
    """ODOMETRY (the DVL): body velocity over ground, FRD; pose and rates unknown (NaN)."""
    nan = float("nan")
    var = float(d.sigma_m_s) ** 2
    vel_cov = [0.0] * 21
    vel_cov[0] = vel_cov[6] = vel_cov[11] = var          # u, v, w diagonal of the 6×6 triangle
    vel_cov[15] = vel_cov[18] = vel_cov[20] = nan        # rates unknown
    u, v, w = (float(a) for a in d.v_body_m_s)
    return wire.ODOMETRY.pack(
        mav, time_usec=t_us, frame_id=MAV_FRAME_BODY_FRD, child_frame_id=MAV_FRAME_BODY_FRD, x=nan, y=nan, z=nan,
        q=[nan] * 4, vx=u, vy=v, vz=w, rollspeed=nan, pitchspeed=nan, yawspeed=nan,
        pose_covariance=[nan] + [0.0] * 20, velocity_covariance=vel_cov, reset_counter=0,
        estimator_type=mavlink2.MAV_ESTIMATOR_TYPE_UNKNOWN, quality=100)


def _distance(t_us: int, a: Any, mav: mavlink2.MAVLink) -> bytes:
    """DISTANCE_SENSOR (the altimeter): cm above the seafloor, looking down."""
    cov = min(254, round((a.sigma_m * 100.0) ** 2))
    min_cm, max_cm, dist_cm = _integers((a.min_m * 100.0, a.max_m * 100.0, a.distance_m * 100.0), _DISTANCE_FIELDS)
    return wire.DISTANCE_SENSOR.pack(
        mav, time_boot_ms=t_us // 1000, min_distance=min_cm, max_distance=max_cm, current_distance=dist_cm,
        type=mavlink2.MAV_DISTANCE_SENSOR_ULTRASOUND, id=0, orientation=mavlink2.MAV_SENSOR_ROTATION_PITCH_270,
        covariance=cov)


@dataclass(frozen=True)
class Reply:
    """The autopilot's answer datagram (or a heartbeat-only datagram when `time_usec` is None)."""

    time_usec: int | None
    controls: tuple[float, ...]
    mode: int
    flags: int
    ap_status: tuple[float, ...] | None
    heartbeat: bool
    sysid: int
    compid: int
    mavlink1: bool = False   # some frame came as MAVLink 1 (accepted; the simulator only sends v2)

    @property
    def armed(self) -> bool:
        return bool(self.mode & MAV_MODE_FLAG_SAFETY_ARMED)


def decode_reply(datagram: bytes, mav: mavlink2.MAVLink) -> tuple[Reply | None, str]:
    """Decode one autopilot datagram: HIL_ACTUATOR_CONTROLS (+ DEBUG_FLOAT_ARRAY "AP_STATUS").

    Returns (Reply, "") for a control answer or a heartbeat-only datagram, (None, reason) for
    anything malformed, foreign (from the simulator's own ids) or without either message.
    MAVLink 1 frames are accepted (a pymavlink client heart-beats in v1 until it hears v2) and
    flagged in `Reply.mavlink1`.
    """
    frames, reason = wire.parse(datagram, wire.REPLY_KINDS, mav)
    if not frames:
        return None, reason
    ctrl = status = None
    heartbeat = False
    src = (frames[0].sysid, frames[0].compid)
    for f in frames:
        if (f.sysid, f.compid) == (SIM_SYSID, SIM_COMPID):
            return None, f"datagram from the simulator's own ids ({SIM_SYSID}, {SIM_COMPID}): a loop?"
        if f.name == "HIL_ACTUATOR_CONTROLS":
            ctrl = f.fields
            src = (f.sysid, f.compid)
        elif f.name == "DEBUG_FLOAT_ARRAY":
            if f.fields.name == AP_STATUS_NAME and f.fields.array_id == AP_STATUS_ARRAY_ID:
                status = f.fields
        elif f.name == "HEARTBEAT":
            heartbeat = True
    v1 = any(f.mavlink1 for f in frames)
    if ctrl is None:
        if heartbeat:
            return Reply(None, (0.0,) * N_CONTROLS, 0, 0, None, True, *src, mavlink1=v1), ""
        return None, f"no HIL_ACTUATOR_CONTROLS in datagram ({', '.join(f.name for f in frames)})"
    ap = None
    if status is not None and status.time_usec == ctrl.time_usec:
        ap = tuple(status.data[:AP_STATUS_LEN])
    return Reply(ctrl.time_usec, tuple(ctrl.controls), ctrl.mode, ctrl.flags, ap, heartbeat, *src,
                 mavlink1=v1), ""


def encode_reply(time_usec: int, controls: Sequence[float], mav: mavlink2.MAVLink, *, armed: bool = True,
                 lockstep: bool = True, ap_status: Sequence[float] | None = None) -> bytes:
    """The autopilot side of docs/hil.md (for fake autopilots, tests and the benchmark)."""
    ctl = [float(c) for c in controls][:N_CONTROLS]
    ctl += [0.0] * (N_CONTROLS - len(ctl))
    if not armed:
        ctl = [0.0] * N_CONTROLS
    mode = (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0) | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    flags = HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP if lockstep else 0
    t_us = int(time_usec)
    out = wire.HIL_ACTUATOR_CONTROLS.pack(mav, time_usec=t_us, controls=ctl, mode=mode, flags=flags)
    if ap_status is not None:
        out += wire.DEBUG_FLOAT_ARRAY.pack(mav, time_usec=t_us, name=_AP_STATUS_NAME_BYTES, array_id=AP_STATUS_ARRAY_ID,
                                           data=status_array([float(v) for v in ap_status]))
    return out


def encode_autopilot_heartbeat(mav: mavlink2.MAVLink, *, armed: bool = False) -> bytes:
    """The autopilot's HEARTBEAT (MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_GENERIC)."""
    base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return wire.HEARTBEAT.pack(mav, type=AP_MAV_TYPE, autopilot=AP_AUTOPILOT, base_mode=base, custom_mode=0,
                               system_status=mavlink2.MAV_STATE_ACTIVE)


@dataclass(frozen=True)
class StepFrame:
    """The simulator's step datagram, decoded (used by test autopilots and tools)."""

    time_usec: int
    messages: dict[str, Any]   # message type → the message (one of each per datagram)
    order: tuple[str, ...]


def decode_step(datagram: bytes, mav: mavlink2.MAVLink) -> tuple[StepFrame | None, str]:
    """Decode a simulator step datagram; None and a reason when it is not one."""
    msgs, reason = wire.parse_with_pymavlink(datagram, mav)
    if not msgs:
        return None, reason
    by_type = {m.get_type(): m for m in msgs}
    sensor = by_type.get("HIL_SENSOR")
    if sensor is None:
        return None, "no HIL_SENSOR in datagram"
    return StepFrame(int(sensor.time_usec), by_type, tuple(m.get_type() for m in msgs)), ""

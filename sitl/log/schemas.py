"""JSON Schemas of every topic the run log writes (MCAP `jsonschema` schemas, `json` messages).

Our own schemas are named `auv_sitl.*` and versioned by `SCHEMA_VERSION`; the Foxglove ones use
Foxglove's exact well-known names (`foxglove.FrameTransforms`, ...) so the app recognises them
(written here from the published field lists, not vendored files). Conventions: earth NED,
body FRD, quaternion (w, x, y, z) Hamilton, body → NED; SI units and radians.
"""

from __future__ import annotations

from typing import Any

import orjson

SCHEMA_VERSION = "1"

# --- field names shared by the writer, the schemas and the tools -------------------------------
XYZ = ("x", "y", "z")
QUAT_WXYZ = ("w", "x", "y", "z")
EULER = ("roll", "pitch", "yaw")
VEL_BODY = ("u", "v", "w")
OMEGA_BODY = ("p", "q", "r")
ACCEL_BODY = ("u_dot", "v_dot", "w_dot", "p_dot", "q_dot", "r_dot")
WRENCH = ("X", "Y", "Z", "K", "M", "N")
FORCE_GROUPS = ("hydrostatics", "fins", "propeller", "damping", "coriolis", "contact", "total")
ACTUATORS = ("rpm", "upper_rudder_rad", "lower_rudder_rad", "port_elevator_rad", "starboard_elevator_rad")

# State-vector layout (docs/architecture.md): the /sim/state objects, in x order.
STATE_LAYOUT: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("pos_ned_m", XYZ),
    ("quat_nb", QUAT_WXYZ),
    ("vel_body_m_s", VEL_BODY),
    ("omega_body_rad_s", OMEGA_BODY),
)

LOG_LEVELS = {"unknown": 0, "debug": 1, "info": 2, "warning": 3, "warn": 3, "error": 4, "fatal": 5}


def _num(description: str) -> dict[str, Any]:
    return {"type": "number", "description": description}


def _obj(names: tuple[str, ...], description: str, unit: str) -> dict[str, Any]:
    return {
        "type": "object",
        "description": description,
        "properties": {n: _num(f"{n} ({unit})") for n in names},
        "required": list(names),
    }


_STEP = {"type": "integer", "minimum": 0, "description": "physics step index k"}
_T = _num("simulation time t_k = k*h, s")

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}
_VEC3 = {"type": "object", "title": "foxglove.Vector3", "properties": {k: {"type": "number"} for k in XYZ}}
_QUAT = {
    "type": "object",
    "title": "foxglove.Quaternion",
    "properties": {k: {"type": "number"} for k in ("x", "y", "z", "w")},
}
_POSE = {"type": "object", "title": "foxglove.Pose", "properties": {"position": _VEC3, "orientation": _QUAT}}
_FRAME_TRANSFORM = {
    "type": "object",
    "title": "foxglove.FrameTransform",
    "properties": {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _VEC3,
        "rotation": _QUAT,
    },
}


def _schema(title: str, description: str, properties: dict[str, Any], required: list[str]) -> dict[str, Any]:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    }


STATE = _schema(
    "auv_sitl.State",
    "Truth state at the start of physics step k (x_k), earth NED / body FRD",
    {
        "step": _STEP,
        "t_s": _T,
        "pos_ned_m": _obj(XYZ, "position of the body origin (CB) in earth NED", "m"),
        "quat_nb": _obj(QUAT_WXYZ, "attitude quaternion, body FRD -> NED, Hamilton, w first", "1"),
        "vel_body_m_s": _obj(VEL_BODY, "velocity over ground in body FRD", "m/s"),
        "omega_body_rad_s": _obj(OMEGA_BODY, "angular rate in body FRD", "rad/s"),
        "euler_rad": _obj(EULER, "ZYX Euler angles", "rad"),
        "vel_ned_m_s": _obj(XYZ, "velocity over ground in earth NED", "m/s"),
        "accel_body": _obj(ACCEL_BODY, "nu_dot in body FRD", "m/s^2, rad/s^2"),
        "depth_m": _num("depth of the body origin, m, positive down"),
        "lat_deg": _num("latitude, deg (flat earth from the geodetic origin)"),
        "lon_deg": _num("longitude, deg"),
    },
    ["step", "t_s", "pos_ned_m", "quat_nb", "vel_body_m_s", "omega_body_rad_s"],
)

FORCES = _schema(
    "auv_sitl.Forces",
    "Force groups at step k, body FRD wrenches [X Y Z] N, [K M N] N*m",
    {"step": _STEP, "t_s": _T, **{g: _obj(WRENCH, f"{g} wrench", "N, N*m") for g in FORCE_GROUPS}},
    ["step", "t_s", *FORCE_GROUPS],
)

ACTUATORS_SCHEMA = _schema(
    "auv_sitl.Actuators",
    "HIL controls received for step k, commanded and applied actuators (applied = u held over step k)",
    {
        "step": _STEP,
        "t_s": _T,
        "controls": {
            "type": ["array", "null"],
            "items": {"type": ["number", "null"]},
            "description": "HIL_ACTUATOR_CONTROLS.controls as received (null: none yet)",
        },
        "mode": {"type": "integer"},
        "flags": {"type": "integer"},
        "armed": {"type": "boolean", "description": "mode & MAV_MODE_FLAG_SAFETY_ARMED"},
        "commanded": _obj(ACTUATORS, "commanded actuators", "RPM, rad"),
        "applied": _obj(ACTUATORS, "applied actuators (input u of the dynamics)", "RPM, rad"),
    },
    ["step", "t_s", "commanded", "applied"],
)

SENSORS = _schema(
    "auv_sitl.Sensors",
    "Sensor values sent at step k, one object per sensor (null = not a number / not available)",
    {"step": _STEP, "t_s": _T},
    ["step", "t_s"],
)
SENSORS["additionalProperties"] = True

AUTOPILOT = _schema(
    "auv_sitl.AutopilotStatus",
    "Autopilot status (AP_STATUS, docs/hil.md) answering step k; null = NaN (no value)",
    {"step": _STEP, "t_s": _T},
    ["step", "t_s"],
)
AUTOPILOT["additionalProperties"] = {"type": ["number", "null"]}

MAVLINK_FRAME = _schema(
    "auv_sitl.MavlinkFrame",
    "One raw MAVLink frame sent (tx) or received (rx) by the simulator",
    {
        "t_s": _T,
        "link": {"type": "string", "description": "hil or gcs"},
        "direction": {"type": "string", "description": "tx or rx (simulator's view)"},
        "index": {"type": "integer", "description": "frame index inside the UDP datagram"},
        "version": {"type": "integer", "description": "1 or 2; 0 = not a frame"},
        "seq": {"type": "integer"},
        "sysid": {"type": "integer"},
        "compid": {"type": "integer"},
        "msgid": {"type": "integer", "description": "-1 when the bytes are not a MAVLink frame"},
        "msgname": {"type": "string"},
        "len": {"type": "integer", "description": "payload length, bytes"},
        "frame": {"type": "string", "contentEncoding": "base64", "description": "the frame bytes"},
    },
    ["t_s", "link", "direction", "msgid", "msgname", "frame"],
)

FRAME_TRANSFORMS = _schema(
    "foxglove.FrameTransforms",
    "An array of FrameTransform messages",
    {"transforms": {"type": "array", "items": _FRAME_TRANSFORM}},
    ["transforms"],
)

POSES_IN_FRAME = _schema(
    "foxglove.PosesInFrame",
    "An array of timestamped poses for an object or reference frame in 3D space",
    {"timestamp": _TIME, "frame_id": {"type": "string"}, "poses": {"type": "array", "items": _POSE}},
    ["timestamp", "frame_id", "poses"],
)

LOCATION_FIX = _schema(
    "foxglove.LocationFix",
    "A navigation satellite fix for any Global Navigation Satellite System",
    {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "latitude": {"type": "number"},
        "longitude": {"type": "number"},
        "altitude": {"type": "number"},
        "position_covariance": {"type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9},
        "position_covariance_type": {"type": "integer", "minimum": 0, "maximum": 3},
        "heading": {"type": "number", "description": "rad, clockwise from north"},
    },
    ["timestamp", "frame_id", "latitude", "longitude", "altitude", "position_covariance", "position_covariance_type"],
)

LOG = _schema(
    "foxglove.Log",
    "A log message",
    {
        "timestamp": _TIME,
        "level": {"type": "integer", "minimum": 0, "maximum": 5},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0},
    },
    ["timestamp", "level", "message", "name", "file", "line"],
)

# topic -> schema; MAVLink topics are /mavlink/<link>/<direction>, all with MAVLINK_FRAME.
TOPIC_SCHEMAS: dict[str, dict[str, Any]] = {
    "/sim/state": STATE,
    "/sim/forces": FORCES,
    "/sim/actuators": ACTUATORS_SCHEMA,
    "/sim/sensors": SENSORS,
    "/autopilot/status": AUTOPILOT,
    "/tf": FRAME_TRANSFORMS,
    "/viz/track": POSES_IN_FRAME,
    "/location": LOCATION_FIX,
    "/log": LOG,
}

# Topics whose messages carry the integer `step` (the CSV merge key).
STEP_TOPICS = ("/sim/state", "/sim/forces", "/sim/actuators", "/sim/sensors", "/autopilot/status")


def schema_bytes(schema: dict[str, Any]) -> bytes:
    """The schema as the bytes stored in the MCAP Schema record (sorted keys: deterministic)."""
    return orjson.dumps(schema, option=orjson.OPT_SORT_KEYS)


def foxglove_time(log_time_ns: int) -> dict[str, int]:
    """Foxglove `time` {sec, nsec} from integer nanoseconds."""
    sec, nsec = divmod(int(log_time_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}

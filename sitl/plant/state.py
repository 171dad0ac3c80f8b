"""Layout of the simulator state vector (docs/architecture.md, "State and inputs").

``x`` (float64, length 13): ``pos_ned_m`` (body origin = CB, earth NED), ``q_nb`` (w, x, y, z),
``v_body`` (u, v, w m/s, FRD, relative to earth), ``omega_body`` (p, q, r rad/s, FRD).

``u`` (float64, length 5): applied actuators ``[rpm, δ_upper_rudder, δ_lower_rudder,
δ_port_elevator, δ_starboard_elevator]`` (rad), held over a physics step.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sitl.plant import frames

POS = slice(0, 3)
QUAT = slice(3, 7)
VEL = slice(7, 10)
OMEGA = slice(10, 13)
NU = slice(7, 13)
NX = 13

NU_INPUT = 5
FIN_NAMES = ("upper_rudder", "lower_rudder", "port_elevator", "starboard_elevator")

STATE_FIELDS = ("north_m", "east_m", "down_m", "qw", "qx", "qy", "qz",
                "u_m_s", "v_m_s", "w_m_s", "p_rad_s", "q_rad_s", "r_rad_s")


def make_state(
    pos_ned_m: Sequence[float] = (0.0, 0.0, 0.0),
    euler_rad: Sequence[float] = (0.0, 0.0, 0.0),
    v_body_m_s: Sequence[float] = (0.0, 0.0, 0.0),
    omega_body_rad_s: Sequence[float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Build a state vector from position, ZYX Euler angles (roll, pitch, yaw) and body rates."""
    x = np.zeros(NX)
    x[POS] = pos_ned_m
    x[QUAT] = frames.quat_from_euler(*euler_rad)
    x[VEL] = v_body_m_s
    x[OMEGA] = omega_body_rad_s
    return x


def euler_rad(x: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) in rad, ZYX; states (..., 13) give (..., 3)."""
    return frames.euler_from_quat(x[..., QUAT])


def depth_m(x: np.ndarray) -> float:
    """Depth of the body origin below the free surface, m (NED down; surface at 0)."""
    return float(x[2])


def R_nb(x: np.ndarray) -> np.ndarray:
    """Rotation body FRD → earth NED; states (..., 13) give (..., 3, 3)."""
    return frames.rotation_from_quat(x[..., QUAT])


def vel_ned(x: np.ndarray) -> np.ndarray:
    """Velocity of the body origin over ground in NED, m/s; states (..., 13) give (..., 3)."""
    return np.matmul(R_nb(x), x[..., VEL, None])[..., 0]

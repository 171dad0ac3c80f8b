"""Rotation maths: quaternions, ZYX Euler angles, skew matrices (pure functions).

Conventions (DESIGN.md §2): earth NED, body FRD, attitude ZYX (yaw ψ, pitch θ, roll φ).
Quaternions are Hamilton, scalar first ``q = (w, x, y, z)``, and ``q_nb`` rotates body vectors
into NED: ``v_ned = R_nb(q) @ v_body``.

The paper's Fig. 3 is *not* the ZYX rotation matrix (φ and ψ are swapped in places); we use
R_nb = Rz(ψ)·Ry(θ)·Rx(φ) and its transpose, checked against scipy in the tests (docs/physics.md).
"""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np

from sitl.plant.model import R_nb_of, R_nb_rows, q_dot_of, skew


def rotation_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """R_nb = Rz(ψ) Ry(θ) Rx(φ): body FRD → earth NED (Fossen 2021 eq. 2.18)."""
    cphi, sphi = math.cos(roll_rad), math.sin(roll_rad)
    cth, sth = math.cos(pitch_rad), math.sin(pitch_rad)
    cpsi, spsi = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ]
    )


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Unit quaternion q_nb (w, x, y, z) for ZYX Euler angles."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def rotation_from_quat(q: np.ndarray) -> np.ndarray:
    """R_nb from a quaternion q_nb (w, x, y, z); q need not be exactly unit (it is normalised).
    Quaternions (..., 4) give (..., 3, 3), each row's the same arithmetic (`model.R_nb_into`)."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        return R_nb_of(q)
    rows = np.ascontiguousarray(q.reshape(-1, 4))
    return R_nb_rows(rows).reshape(*q.shape[:-1], 3, 3)


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) in rad from q_nb; yaw in (−π, π], pitch clipped to [−π/2, π/2]; a NaN
    quaternion gives NaN angles. Quaternions (..., 4) give (..., 3): the same arithmetic, and
    libm's atan2 and asin through `math` for every element, so each row has the bits of its own
    call on any CPU (numpy's SIMD transcendentals need not)."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        w, x, y, z = q.tolist()
        atan2, asin, clip = cast(tuple[Any, Any, Any], (math.atan2, math.asin, _clip_unit))
    else:
        w, x, y, z = np.moveaxis(q, -1, 0)
        atan2, asin, clip = cast(tuple[Any, Any, Any], (_atan2_rows, _asin_rows, _clip_unit_rows))
    n = w * w + x * x + y * y + z * z
    roll = atan2(2.0 * (w * x + y * z), n - 2.0 * (x * x + y * y))
    pitch = asin(clip(2.0 * (w * y - z * x) / n))
    yaw = atan2(2.0 * (w * z + x * y), n - 2.0 * (y * y + z * z))
    if q.ndim == 1:
        return np.array([roll, pitch, yaw])
    return np.stack([roll, pitch, yaw], axis=-1)


def _clip_unit(v: float) -> float:
    """v clipped to [−1, 1] (round-off can push sin θ past ±1); NaN stays NaN."""
    return v if v != v else max(-1.0, min(1.0, v))


def _clip_unit_rows(v: np.ndarray) -> np.ndarray:
    return np.clip(v, -1.0, 1.0)   # NaN stays NaN, as in `_clip_unit`


_ATAN2 = np.frompyfunc(math.atan2, 2, 1)
_ASIN = np.frompyfunc(math.asin, 1, 1)


def _atan2_rows(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.asarray(_ATAN2(y, x), dtype=float)


def _asin_rows(v: np.ndarray) -> np.ndarray:
    return np.asarray(_ASIN(v), dtype=float)


def quat_derivative(q: np.ndarray, omega_body: np.ndarray) -> np.ndarray:
    """q̇ = ½ q ⊗ (0, ω) for body rates ω (rad/s, FRD). Non-singular at any attitude."""
    return q_dot_of(np.asarray(q, dtype=float), np.asarray(omega_body, dtype=float))


def euler_rate_matrix(roll_rad: float, pitch_rad: float) -> np.ndarray:
    """T(φ, θ): body rates → Euler-angle rates (the paper's §2.1 matrix; singular at θ = ±90°)."""
    cphi, sphi = math.cos(roll_rad), math.sin(roll_rad)
    cth, tth = math.cos(pitch_rad), math.tan(pitch_rad)
    return np.array(
        [[1.0, sphi * tth, cphi * tth], [0.0, cphi, -sphi], [0.0, sphi / cth, cphi / cth]]
    )


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to (−π, π]."""
    a = math.fmod(angle_rad + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi

"""Local flat-earth conversion between north/east offsets and latitude/longitude (contract).

Both processes turn positions into MAVLink latitudes and longitudes (HIL_GPS, HIL_STATE_QUATERNION,
GLOBAL_POSITION_INT, mission items) and back, so they use this one formula: an equirectangular
projection about the geodetic origin with the WGS84 radii of curvature at the origin's latitude,

    north = Δφ · M(φ0),   east = Δλ · N(φ0) · cos φ0,

M the meridian radius, N the prime-vertical radius (Torge & Müller, *Geodesy*, §6.2). Within
tens of km of the origin it agrees with the ellipsoidal tangent-plane conversion to centimetres
(tests/contract/test_geodesy.py checks it against pymap3d). Longitudes are wrapped to −180..180.
Altitude is not converted here: the water surface is altitude 0 (DESIGN.md §2). Pure.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    import numpy as np

WGS84_A_M = 6_378_137.0              # semi-major axis
WGS84_E2 = 6.694_379_990_14e-3       # first eccentricity squared


def radii_m(lat_deg: float) -> tuple[float, float]:
    """(meridian radius M, prime-vertical radius N) of curvature at a latitude, m (WGS84)."""
    s2 = math.sin(math.radians(lat_deg)) ** 2
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s2)
    return n * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2), n


_DEG_PER_RAD = 180.0 / math.pi     # math.degrees(v) is exactly v * (180 / π)

Degrees = TypeVar("Degrees", float, "np.ndarray")


def wrap_lon_deg(lon_deg: Degrees) -> Degrees:
    """A longitude in −180..180 (180 itself stays 180 only when given as −180's twin); elementwise
    for an array (numpy's float `%` is Python's)."""
    return (lon_deg + 180.0) % 360.0 - 180.0


def latlon_to_ne(lat_deg: float, lon_deg: float, origin_lat_deg: float,
                 origin_lon_deg: float) -> tuple[float, float]:
    """(north_m, east_m) of a point from the origin; across the antimeridian the short way."""
    r_m, r_n = radii_m(origin_lat_deg)
    d_lon_deg = wrap_lon_deg(lon_deg - origin_lon_deg)
    return (math.radians(lat_deg - origin_lat_deg) * r_m,
            math.radians(d_lon_deg) * r_n * math.cos(math.radians(origin_lat_deg)))


def ne_to_latlon(north_m: Degrees, east_m: Degrees, origin_lat_deg: float,
                 origin_lon_deg: float) -> tuple[Degrees, Degrees]:
    """(lat_deg, lon_deg) of a point north_m, east_m from the origin; inverse of latlon_to_ne.
    Arrays of points give arrays, each element the bits of its own call."""
    r_m, r_n = radii_m(origin_lat_deg)
    lat_deg = origin_lat_deg + north_m / r_m * _DEG_PER_RAD
    lon_deg = origin_lon_deg + east_m / (r_n * math.cos(math.radians(origin_lat_deg))) * _DEG_PER_RAD
    return lat_deg, wrap_lon_deg(lon_deg)

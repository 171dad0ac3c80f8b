"""The water the vehicle moves in: density, gravity, current, free surface, seafloor, geodesy.

Frozen data; the force model reads it, never changes it. ``to_dict``/``from_dict`` round-trip it
through the log metadata so ``auv-sitl resim`` can rebuild a run.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Literal, overload

import numpy as np

from auvlink.geodesy import ne_to_latlon
from sitl.errors import SitlError
from sitl.plant.memo import per_object
from sitl.plant.model import current_at



class EnvironmentError_(SitlError, ValueError):
    """A bad environment value (one-line message naming the field)."""


#: the values a sea, a lake or a test tank can have (inclusive); the flags that set them
RANGES: dict[str, tuple[float, float]] = {
    "rho_kg_m3": (900.0, 1300.0),            # fresh water 1000, sea 1026, the Dead Sea 1240
    "g_m_s2": (9.7, 9.9),                    # 9.78 at the equator to 9.83 at the poles
    "surface_pressure_pa": (50_000.0, 150_000.0),
    "water_temperature_c": (-5.0, 45.0),     # brine below 0 °C, tropical shallows
    "seafloor_depth_m": (0.1, math.inf),     # inf: no seafloor
    "origin_lon_deg": (-180.0, 180.0),
    "origin_alt_m": (-500.0, 6000.0),        # the Dead Sea shore to the highest lakes
}
RANGE_FLAGS = {"rho_kg_m3": "--water-density", "water_temperature_c": "--water-temperature-c",
               "seafloor_depth_m": "--seafloor-m", "origin_lon_deg": "--origin"}
MAX_CURRENT_M_S = 10.0                       # the fastest tidal races are about 5 m/s
MAX_MAG_FIELD_GAUSS = 1.0                    # the Earth's field is 0.25–0.65 G


@dataclass(frozen=True)
class CurrentProfile:
    """Water current in earth NED as a function of depth, m/s (irrotational, steady).

    ``depths_m`` ascending; ``ned_m_s`` one (N, E, D) triple per depth; piecewise linear between
    them and constant beyond the ends. One entry means a uniform current.
    """

    depths_m: tuple[float, ...] = (0.0,)
    ned_m_s: tuple[tuple[float, ...], ...] = ((0.0, 0.0, 0.0),)   # (N, E, D) rows; length checked below

    def __post_init__(self) -> None:
        if len(self.depths_m) == 0 or len(self.depths_m) != len(self.ned_m_s):
            raise EnvironmentError_("current: depths and velocities must have the same, non-zero length")
        if any(b <= a for a, b in zip(self.depths_m, self.depths_m[1:])):
            raise EnvironmentError_("current: depths must be strictly increasing")
        for row in self.ned_m_s:
            if len(row) != 3 or not all(math.isfinite(v) for v in row):
                raise EnvironmentError_("current: each velocity must be three finite numbers (N, E, D) m/s")

    @property
    def is_zero(self) -> bool:
        """No current anywhere."""
        return all(c == 0.0 for row in self.ned_m_s for c in row)

    @classmethod
    def uniform(cls, ned_m_s: Sequence[float]) -> "CurrentProfile":
        return cls((0.0,), (tuple(float(v) for v in ned_m_s),))

    def ned_at(self, depth_m: float) -> np.ndarray:
        """Current velocity (N, E, D) m/s at a depth."""
        return current_at(*profile_arrays(self), float(depth_m))[0]


@per_object
def profile_arrays(profile: CurrentProfile) -> tuple[np.ndarray, np.ndarray]:
    """The profile as the kernels read it: depths (n,), NED velocities (n, 3)."""
    depths = np.asarray(profile.depths_m, dtype=float)
    ned = np.asarray(profile.ned_m_s, dtype=float).reshape(-1, 3)
    return depths, ned


@dataclass(frozen=True)
class Environment:
    """Water properties and the world frame's geodetic anchor.

    The NED origin is at the free surface above the start position; depth = NED down.
    ``mag_field_ned_gauss`` defaults to the WMM field near Seattle (47.6 N, 122.3 W):
    F ≈ 0.535 G, declination ≈ +15.5°, inclination ≈ 68.7°.
    """

    rho_kg_m3: float = 1026.0                 # sea water (physics.md §7)
    g_m_s2: float = 9.81
    surface_pressure_pa: float = 101325.0
    water_temperature_c: float = 10.0
    seafloor_depth_m: float = math.inf        # no seafloor unless given
    current: CurrentProfile = field(default_factory=CurrentProfile)
    origin_lat_deg: float = 47.6
    origin_lon_deg: float = -122.3
    origin_alt_m: float = 0.0                 # altitude of the free surface (MSL)
    mag_field_ned_gauss: tuple[float, float, float] = (0.1873, 0.0520, 0.4985)

    def __post_init__(self) -> None:
        positive = ("rho_kg_m3", "g_m_s2", "surface_pressure_pa", "seafloor_depth_m")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and not math.isnan(v)):
                raise EnvironmentError_(f"environment: '{name}' must be a positive number, got {v!r}")
        for name in ("water_temperature_c", "origin_lat_deg", "origin_lon_deg", "origin_alt_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise EnvironmentError_(f"environment: '{name}' must be a finite number, got {v!r}")
        if not -90.0 < self.origin_lat_deg < 90.0:
            raise EnvironmentError_("environment: 'origin_lat_deg' must be within (-90, 90)")
        for name, (low, high) in RANGES.items():
            v = getattr(self, name)
            if not low <= v <= high:
                raise EnvironmentError_(f"environment: '{name}' {v:g} outside {low:g}..{high:g} "
                                        f"({RANGE_FLAGS.get(name, name)})")
        if len(self.mag_field_ned_gauss) != 3 or not all(math.isfinite(v) for v in self.mag_field_ned_gauss):
            raise EnvironmentError_("environment: 'mag_field_ned_gauss' must be three finite numbers")
        if math.hypot(*self.mag_field_ned_gauss) > MAX_MAG_FIELD_GAUSS:
            raise EnvironmentError_(f"environment: 'mag_field_ned_gauss' stronger than {MAX_MAG_FIELD_GAUSS:g} G")
        worst = max(math.hypot(*row) for row in self.current.ned_m_s)
        if worst > MAX_CURRENT_M_S:
            raise EnvironmentError_(f"environment: current {worst:g} m/s beyond {MAX_CURRENT_M_S:g} m/s "
                                    "(--current-ned, --current-profile)")

    # -- geodesy (flat earth about the origin; adequate over tens of km) -----------------------
    @overload
    def ned_to_geodetic(self, pos_ned_m: Sequence[float] | np.ndarray) -> tuple[float, float, float]: ...
    @overload
    def ned_to_geodetic(self, pos_ned_m: np.ndarray, rows: Literal[True]) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def ned_to_geodetic(self, pos_ned_m: Sequence[float] | np.ndarray, rows: bool = False) -> tuple[Any, Any, Any]:
        """(lat_deg, lon_deg, alt_m MSL) of an NED position: the contract's flat-earth formula
        (`auvlink.geodesy`, WGS84 radii at the origin); alt = origin_alt − down. With ``rows``,
        positions (..., 3) (or more columns, e.g. states) give three arrays (...)."""
        n: Any
        e: Any
        d: Any
        if rows:
            p = np.asarray(pos_ned_m, dtype=float)
            n, e, d = p[..., 0], p[..., 1], p[..., 2]
        else:
            n, e, d = float(pos_ned_m[0]), float(pos_ned_m[1]), float(pos_ned_m[2])
        lat, lon = ne_to_latlon(n, e, self.origin_lat_deg, self.origin_lon_deg)
        return lat, lon, self.origin_alt_m - d

    def pressure_pa(self, depth_m: float) -> float:
        """Absolute hydrostatic pressure at a depth (surface pressure + ρ g depth), Pa."""
        return self.surface_pressure_pa + self.rho_kg_m3 * self.g_m_s2 * max(depth_m, 0.0)

    # -- serialisation --------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "current":
                out["current"] = {"depths_m": list(v.depths_m), "ned_m_s": [list(r) for r in v.ned_m_s]}
            elif isinstance(v, tuple):
                out[f.name] = list(v)
            elif isinstance(v, float) and math.isinf(v):
                out[f.name] = "inf"
            else:
                out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Environment":
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise EnvironmentError_(f"environment: unknown key '{sorted(unknown)[0]}'")
        kw: dict[str, Any] = {}
        for k, v in d.items():
            if k == "current":
                kw[k] = CurrentProfile(tuple(float(x) for x in v["depths_m"]),
                                       tuple(tuple(float(c) for c in r) for r in v["ned_m_s"]))
            elif k == "mag_field_ned_gauss":
                kw[k] = tuple(float(c) for c in v)
            elif v == "inf":
                kw[k] = math.inf
            else:
                kw[k] = float(v)
        return cls(**kw)

"""Sensor models: IMU, magnetometer, pressure/temperature, DVL, altimeter, GPS.

Pure functions of the truth state with explicit randomness (`SensorRngs`, one seeded
`numpy.random.Generator` per sensor so that one sensor's availability never shifts another's
noise) and explicit bias state (`SensorState`). Sensor rates are gated on simulation time in
integer microseconds. Frames: body FRD, earth NED, as in docs/architecture.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from sitl.errors import SitlError
from sitl.plant import state as st

SENSOR_NAMES = ("imu", "mag", "baro", "dvl", "altimeter", "gps")

# HIL_SENSOR fields_updated groups (reference/mavlink.md §2.1)
FIELDS_ACCEL = 0x007
FIELDS_GYRO = 0x038
FIELDS_MAG = 0x1C0
FIELDS_BARO = 0x1A00  # abs_pressure + pressure_alt + temperature
FIELDS_ALL_NO_DIFF = FIELDS_ACCEL | FIELDS_GYRO | FIELDS_MAG | FIELDS_BARO  # 0x1BFF


class SensorConfigError(SitlError, ValueError):
    """Bad `[sensors]` table or `--sensor` override; the message is one line naming the key."""


@dataclass(frozen=True)
class SensorParams:
    """Sensor configuration (vehicle TOML `[sensors]`, overridable per run).

    Rates in Hz on simulation time; 0 means every physics step. Noise values are 1-σ white noise
    per sample; bias walks are random-walk densities (unit/√s); bias sigmas draw the initial bias.
    """

    noise: bool = True
    imu_rate_hz: float = 0.0
    accel_noise_m_s2: float = 0.02
    accel_bias_sigma_m_s2: float = 0.01
    accel_bias_walk_m_s2_sqrt_s: float = 1e-4
    gyro_noise_rad_s: float = 1e-3
    gyro_bias_sigma_rad_s: float = 5e-4
    gyro_bias_walk_rad_s_sqrt_s: float = 1e-5
    mag_rate_hz: float = 0.0
    mag_noise_gauss: float = 2e-3
    baro_rate_hz: float = 0.0
    pressure_noise_hpa: float = 0.2
    temperature_noise_c: float = 0.01
    has_dvl: bool = True
    dvl_rate_hz: float = 5.0
    dvl_noise_m_s: float = 0.01
    dvl_min_altitude_m: float = 0.5
    dvl_max_altitude_m: float = 80.0
    has_altimeter: bool = True
    altimeter_noise_m: float = 0.05
    has_gps: bool = True
    gps_rate_hz: float = 1.0
    gps_max_depth_m: float = 0.2
    gps_horizontal_noise_m: float = 1.5
    gps_vertical_noise_m: float = 3.0
    gps_velocity_noise_m_s: float = 0.05
    gps_hdop: float = 1.0
    gps_vdop: float = 1.5
    gps_satellites: int = 10

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.type in ("bool", bool):
                if not isinstance(value, (bool, np.bool_)):
                    raise SensorConfigError(f"key 'sensors.{f.name}': expected true/false, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise SensorConfigError(f"key 'sensors.{f.name}': expected a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise SensorConfigError(f"key 'sensors.{f.name}': must be finite and >= 0, got {value!r}")
        if self.dvl_min_altitude_m >= self.dvl_max_altitude_m:
            raise SensorConfigError(
                f"key 'sensors.dvl_min_altitude_m': {self.dvl_min_altitude_m} must be < "
                f"dvl_max_altitude_m {self.dvl_max_altitude_m}")
        if self.dvl_max_altitude_m > 655.0:
            raise SensorConfigError("key 'sensors.dvl_max_altitude_m': DISTANCE_SENSOR carries at most 655 m")
        if int(self.gps_satellites) != self.gps_satellites or self.gps_satellites > 254:
            raise SensorConfigError(f"key 'sensors.gps_satellites': expected an integer 0..254, got {self.gps_satellites!r}")

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


_FIELD_TYPES = {f.name: f.type for f in dataclasses.fields(SensorParams)}


def _parse_override(key: str, text: str) -> Any:
    kind = _FIELD_TYPES[key]
    low = text.strip().lower()
    if kind in ("bool", bool):
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise SensorConfigError(f"--sensor {key}={text}: expected true/false")
    try:
        return int(low) if kind in ("int", int) else float(low)
    except ValueError:
        raise SensorConfigError(f"--sensor {key}={text}: expected a number") from None


def sensor_params_from_mapping(table: Mapping[str, Any], *, source: str = "vehicle",
                               overrides: Mapping[str, Any] | None = None,
                               noise: bool | None = None) -> SensorParams:
    """Validate a vehicle's raw `[sensors]` table, then apply per-run overrides.

    `overrides` values may be strings (from `--sensor KEY=VALUE`); `noise=False` turns all noise
    and biases off. Errors are one-line `SensorConfigError`s naming `source` and the key.
    """
    values: dict[str, Any] = {}
    for key, value in dict(table or {}).items():
        if key not in _FIELD_TYPES:
            raise SensorConfigError(f"{source}: key 'sensors.{key}': unknown sensor key "
                                    f"(known: {', '.join(sorted(_FIELD_TYPES))})")
        if _FIELD_TYPES[key] in ("float", float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        values[key] = value
    for key, value in dict(overrides or {}).items():
        if key not in _FIELD_TYPES:
            raise SensorConfigError(f"--sensor {key}: unknown sensor key (known: {', '.join(sorted(_FIELD_TYPES))})")
        values[key] = _parse_override(key, value) if isinstance(value, str) else value
    if noise is not None:
        values["noise"] = noise
    try:
        return SensorParams(**values)
    except SensorConfigError as exc:
        raise SensorConfigError(f"{source}: {exc}") from None


@dataclass(frozen=True)
class SensorRngs:
    """One independent generator per sensor, spawned from the run's seeded generator."""

    imu: np.random.Generator
    mag: np.random.Generator
    baro: np.random.Generator
    dvl: np.random.Generator
    altimeter: np.random.Generator
    gps: np.random.Generator

    @classmethod
    def spawn(cls, rng: np.random.Generator) -> "SensorRngs":
        return cls(*rng.spawn(len(SENSOR_NAMES)))

    @classmethod
    def from_seed(cls, seed: int) -> "SensorRngs":
        return cls.spawn(np.random.default_rng(seed))


@dataclass(frozen=True)
class SensorState:
    """Bias state and the last held readings of rate-gated HIL_SENSOR groups."""

    accel_bias_m_s2: np.ndarray
    gyro_bias_rad_s: np.ndarray
    last_imu_t_us: int | None = None
    held_accel_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    held_gyro_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    held_mag_gauss: np.ndarray = field(default_factory=lambda: np.zeros(3))
    held_baro: tuple[float, float, float] = (0.0, 0.0, 0.0)  # abs_pressure_hpa, pressure_alt_m, temperature_c


def initial_sensor_state(sp: SensorParams, rngs: SensorRngs) -> SensorState:
    """Draw the initial IMU biases (zero when noise is off)."""
    if not sp.noise:
        return SensorState(np.zeros(3), np.zeros(3))
    return SensorState(rngs.imu.normal(0.0, sp.accel_bias_sigma_m_s2, 3),
                       rngs.imu.normal(0.0, sp.gyro_bias_sigma_rad_s, 3))


@dataclass(frozen=True)
class GpsFix:
    lat_deg: float
    lon_deg: float
    alt_m: float                # up, = −depth (+ noise)
    vel_ned_m_s: np.ndarray     # (3,)
    hdop: float
    vdop: float
    satellites: int


@dataclass(frozen=True)
class DvlSample:
    v_body_m_s: np.ndarray      # (3,) velocity over ground, body FRD
    sigma_m_s: float
    altitude_m: float           # truth altitude above the seafloor that enabled the fix


@dataclass(frozen=True)
class AltimeterSample:
    distance_m: float
    min_m: float
    max_m: float
    sigma_m: float


@dataclass(frozen=True)
class SensorFrame:
    """Everything the sensors produced at step k (what is sent, and the noise drawn)."""

    step: int
    t_s: float
    time_usec: int
    accel_m_s2: np.ndarray
    gyro_rad_s: np.ndarray
    mag_gauss: np.ndarray
    abs_pressure_hpa: float
    pressure_alt_m: float
    temperature_c: float
    fields_updated: int
    gps: GpsFix | None
    dvl: DvlSample | None
    altimeter: AltimeterSample | None
    accel_bias_m_s2: np.ndarray
    gyro_bias_rad_s: np.ndarray
    noise: Mapping[str, Sequence[float] | np.ndarray]   # the draws as they were made (arrays or tuples; floats in `to_log`)

    def to_log(self) -> dict[str, Any]:
        """JSON-ready mapping per sensor for `RunLog.log_sensors` (no NaN: absent = valid false)."""
        out: dict[str, Any] = {
            "imu": {"accel_m_s2": _fl(self.accel_m_s2), "gyro_rad_s": _fl(self.gyro_rad_s),
                    "accel_bias_m_s2": _fl(self.accel_bias_m_s2), "gyro_bias_rad_s": _fl(self.gyro_bias_rad_s),
                    "updated": bool(self.fields_updated & FIELDS_ACCEL)},
            "mag": {"field_gauss": _fl(self.mag_gauss), "updated": bool(self.fields_updated & FIELDS_MAG)},
            "baro": {"abs_pressure_hpa": float(self.abs_pressure_hpa), "pressure_alt_m": float(self.pressure_alt_m),
                     "temperature_c": float(self.temperature_c), "updated": bool(self.fields_updated & FIELDS_BARO)},
            "fields_updated": int(self.fields_updated),
        }
        g = self.gps
        out["gps"] = ({"valid": True, "lat_deg": g.lat_deg, "lon_deg": g.lon_deg, "alt_m": g.alt_m,
                       "vel_ned_m_s": _fl(g.vel_ned_m_s), "hdop": g.hdop, "vdop": g.vdop,
                       "satellites": g.satellites} if g else {"valid": False})
        d = self.dvl
        out["dvl"] = ({"valid": True, "v_body_m_s": _fl(d.v_body_m_s), "sigma_m_s": d.sigma_m_s,
                       "altitude_m": d.altitude_m} if d else {"valid": False})
        a = self.altimeter
        out["altimeter"] = ({"valid": True, "distance_m": a.distance_m} if a else {"valid": False})
        out["noise"] = {k: _fl(v) for k, v in self.noise.items()}
        return out


def _fl(v: Sequence[float] | np.ndarray) -> list[float]:
    return v.tolist() if isinstance(v, np.ndarray) else [float(a) for a in v]


def is_due(time_usec: int, dt_usec: int, rate_hz: float) -> bool:
    """True when a sensor at `rate_hz` samples at the step starting at `time_usec`.

    Rate 0 = every step. Otherwise a sample is due at the first step at or after each multiple
    of the sensor period, so the first step (t = 0) always samples.
    """
    if rate_hz <= 0.0:
        return True
    period_us = max(1, round(1e6 / rate_hz))
    if time_usec < dt_usec:
        return True
    return time_usec // period_us != (time_usec - dt_usec) // period_us


def pressure_hpa(depth_m: float, env: Any) -> float:
    """Absolute pressure at `depth_m` (clamped at the surface): p_surface + ρ·g·depth, hPa."""
    return env.pressure_pa(depth_m) / 100.0


def depth_from_pressure_m(abs_pressure_hpa: float, env: Any) -> float:
    """Inverse of `pressure_hpa` for depths ≥ 0 (m, positive down)."""
    return (abs_pressure_hpa * 100.0 - env.surface_pressure_pa) / (env.rho_kg_m3 * env.g_m_s2)


def _noise(rng: np.random.Generator, sigma: float, n: int, on: bool) -> np.ndarray:
    return rng.normal(0.0, sigma, n) if on and sigma > 0.0 else np.zeros(n)


def sample_sensors(step: int, t_s: float, dt_s: float, x: np.ndarray, specific_force_body: np.ndarray,
                   env: Any, sp: SensorParams, sensor_state: SensorState,
                   rngs: SensorRngs) -> tuple[SensorFrame, SensorState]:
    """All sensor readings at step k from the truth state `x` (13,) and specific force (3,) m/s².

    Returns the frame and the next bias state. Deterministic given the generators' states.
    """
    time_usec = round(t_s * 1e6)
    dt_usec = max(1, round(dt_s * 1e6))
    on = sp.noise
    R_nb = st.R_nb(x)
    depth = st.depth_m(x)
    omega_body = np.asarray(x[st.OMEGA], dtype=float)
    v_body = np.asarray(x[st.VEL], dtype=float)
    noise: dict[str, Sequence[float] | np.ndarray] = {}  # name -> the noise drawn (array or tuple)
    fields = 0
    s = sensor_state

    # IMU: specific force and body rates, white noise + bias random walk
    last_imu: int | None
    if is_due(time_usec, dt_usec, sp.imu_rate_hz):
        n_acc = _noise(rngs.imu, sp.accel_noise_m_s2, 3, on)
        n_gyr = _noise(rngs.imu, sp.gyro_noise_rad_s, 3, on)
        accel = np.asarray(specific_force_body, dtype=float) + s.accel_bias_m_s2 + n_acc
        gyro = omega_body + s.gyro_bias_rad_s + n_gyr
        noise["accel_m_s2"] = n_acc
        noise["gyro_rad_s"] = n_gyr
        fields |= FIELDS_ACCEL | FIELDS_GYRO
        bias_dt = 0.0 if s.last_imu_t_us is None else (time_usec - s.last_imu_t_us) * 1e-6
        accel_bias, gyro_bias = s.accel_bias_m_s2, s.gyro_bias_rad_s
        if on and bias_dt > 0.0:
            accel_bias = accel_bias + _noise(rngs.imu, sp.accel_bias_walk_m_s2_sqrt_s * math.sqrt(bias_dt), 3, on)
            gyro_bias = gyro_bias + _noise(rngs.imu, sp.gyro_bias_walk_rad_s_sqrt_s * math.sqrt(bias_dt), 3, on)
        last_imu = time_usec
    else:
        accel, gyro = s.held_accel_m_s2, s.held_gyro_rad_s
        accel_bias, gyro_bias = s.accel_bias_m_s2, s.gyro_bias_rad_s
        last_imu = s.last_imu_t_us

    # Magnetometer: earth field rotated into body
    if is_due(time_usec, dt_usec, sp.mag_rate_hz):
        n_mag = _noise(rngs.mag, sp.mag_noise_gauss, 3, on)
        mag = R_nb.T @ np.asarray(env.mag_field_ned_gauss, dtype=float) + n_mag
        noise["mag_gauss"] = n_mag
        fields |= FIELDS_MAG
    else:
        mag = s.held_mag_gauss

    # Pressure, pressure altitude (from the measured pressure) and water temperature
    if is_due(time_usec, dt_usec, sp.baro_rate_hz):
        n_p = _noise(rngs.baro, sp.pressure_noise_hpa, 1, on)[0]
        n_t = _noise(rngs.baro, sp.temperature_noise_c, 1, on)[0]
        p_hpa = pressure_hpa(depth, env) + n_p
        baro = (p_hpa, -depth_from_pressure_m(p_hpa, env), env.water_temperature_c + n_t)
        noise["abs_pressure_hpa"] = (n_p,)
        noise["temperature_c"] = (n_t,)
        fields |= FIELDS_BARO
    else:
        baro = s.held_baro

    # DVL (body velocity over ground) and altimeter, both when the seafloor is within range
    altitude = env.seafloor_depth_m - depth
    in_range = sp.dvl_min_altitude_m <= altitude <= sp.dvl_max_altitude_m and depth > 0.0
    dvl = alt = None
    if in_range and is_due(time_usec, dt_usec, sp.dvl_rate_hz):
        if sp.has_dvl:
            n_dvl = _noise(rngs.dvl, sp.dvl_noise_m_s, 3, on)
            dvl = DvlSample(v_body + n_dvl, sp.dvl_noise_m_s, float(altitude))
            noise["dvl_m_s"] = n_dvl
        if sp.has_altimeter:
            n_alt = _noise(rngs.altimeter, sp.altimeter_noise_m, 1, on)[0]
            dist = min(max(altitude + n_alt, sp.dvl_min_altitude_m), sp.dvl_max_altitude_m)
            alt = AltimeterSample(float(dist), sp.dvl_min_altitude_m, sp.dvl_max_altitude_m, sp.altimeter_noise_m)
            noise["altimeter_m"] = (n_alt,)

    # GPS: only with the antenna out of the water
    gps = None
    if sp.has_gps and depth < sp.gps_max_depth_m and is_due(time_usec, dt_usec, sp.gps_rate_hz):
        n_pos = np.concatenate([_noise(rngs.gps, sp.gps_horizontal_noise_m, 2, on),
                                _noise(rngs.gps, sp.gps_vertical_noise_m, 1, on)])
        n_vel = _noise(rngs.gps, sp.gps_velocity_noise_m_s, 3, on)
        pos = np.asarray(x[st.POS], dtype=float) + n_pos
        lat, lon, alt_m = env.ned_to_geodetic(pos)
        gps = GpsFix(float(lat), float(lon), float(alt_m), R_nb @ v_body + n_vel,
                     sp.gps_hdop, sp.gps_vdop, int(sp.gps_satellites))
        noise["gps_pos_ned_m"] = n_pos
        noise["gps_vel_ned_m_s"] = n_vel

    s = SensorState(accel_bias, gyro_bias, last_imu, accel, gyro, mag, baro)  # the state after step k
    frame = SensorFrame(step=step, t_s=t_s, time_usec=time_usec, accel_m_s2=accel, gyro_rad_s=gyro,
                        mag_gauss=mag, abs_pressure_hpa=float(baro[0]), pressure_alt_m=float(baro[1]),
                        temperature_c=float(baro[2]), fields_updated=fields, gps=gps, dvl=dvl,
                        altimeter=alt, accel_bias_m_s2=sensor_state.accel_bias_m_s2,
                        gyro_bias_rad_s=sensor_state.gyro_bias_rad_s,
                        noise=noise)
    return frame, s

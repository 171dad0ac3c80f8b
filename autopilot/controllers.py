"""The paper's closed-loop laws (§4.3, Eq. 12, Table 3): depth → elevator, heading → rudder,
roll → cross deflection; RPM open loop.

Units inside the laws follow the Table 3 interpretation (docs/autopilot.md): fin output in
degrees, depth error in m, heading and roll errors in degrees, rates in m/s and deg/s, the
integral Σ e·dt. Signs: depth error = target − measured (+ = too shallow) must pitch the nose
down, i.e. a NEGATIVE elevator, so elevator = trim − PID; heading error > 0 needs +rudder
(yaws to starboard); roll > 0 (starboard down) needs δa < 0, and PID(0 − roll) already gives it.
Inside a deadband the fin holds its trim and the integrator is frozen (kept, not reset).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.mixer import mix
from autopilot.params import ParameterStore
from autopilot.pid import PID, PidComponents, wrap_deg

DEG = math.pi / 180.0


@dataclass(frozen=True)
class ControllerConfig:
    """Gains (Table 3 units), deadbands, limits and trims, read from the parameter store."""

    depth_kp: float = 0.6
    depth_ki: float = 0.005
    depth_kd: float = 0.4
    hdg_kp: float = 0.3
    hdg_ki: float = 0.01
    hdg_kd: float = 0.2
    roll_kp: float = 0.25
    roll_ki: float = 0.0
    roll_kd: float = 1.0
    depth_db_m: float = 2.0
    hdg_db_deg: float = 2.0
    roll_on_deg: float = 1.0
    depth_d_uses_w: bool = False
    pitch_kd: float = 0.0
    fin_lim_deg: float = 5.0
    fin_max_deg: float = 15.0
    trim_elev_deg: float = 0.0
    trim_rud_deg: float = 0.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"ControllerConfig.{name} must be finite, got {value}")
        if self.fin_max_deg <= 0.0 or self.fin_lim_deg < 0.0:
            raise ValueError("ControllerConfig: fin_max_deg must be > 0 and fin_lim_deg >= 0")

    @classmethod
    def from_params(cls, p: ParameterStore) -> "ControllerConfig":
        g = p.get
        return cls(
            depth_kp=g("DEPTH_KP"), depth_ki=g("DEPTH_KI"), depth_kd=g("DEPTH_KD"),
            hdg_kp=g("HDG_KP"), hdg_ki=g("HDG_KI"), hdg_kd=g("HDG_KD"),
            roll_kp=g("ROLL_KP"), roll_ki=g("ROLL_KI"), roll_kd=g("ROLL_KD"),
            depth_db_m=g("DEPTH_DB_M"), hdg_db_deg=g("HDG_DB_DEG"), roll_on_deg=g("ROLL_ON_DEG"),
            depth_d_uses_w=g("DEPTH_D_SRC") >= 0.5, pitch_kd=g("PITCH_KD"),
            fin_lim_deg=g("FIN_LIM_DEG"), fin_max_deg=g("FIN_MAX_DEG"),
            trim_elev_deg=g("TRIM_ELEV_DEG"), trim_rud_deg=g("TRIM_RUD_DEG"),
        )


@dataclass(frozen=True)
class Targets:
    """Closed-loop targets: depth m (+ down), heading rad (NED, from north), rpm."""

    depth_m: float
    heading_rad: float
    rpm: float


@dataclass(frozen=True)
class Measurement:
    """What the laws need from the estimate (angles rad, Euler rates rad/s, depth + down)."""

    depth_m: float
    depth_rate_m_s: float
    w_m_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float


@dataclass(frozen=True)
class AxisState:
    """One loop's result: error (deg or m), PID terms (fin deg), command (rad), flags."""

    error: float = 0.0
    pid: PidComponents = PidComponents()
    cmd_rad: float = 0.0
    in_deadband: bool = False
    active: bool = False


@dataclass(frozen=True)
class ControlOutput:
    """Fin and propeller commands of one control step (rad, rpm)."""

    depth: AxisState
    heading: AxisState
    roll: AxisState
    rudder_rad: float
    elevator_rad: float
    roll_cmd_rad: float
    rpm: float
    fins_rad: tuple[float, float, float, float]


def neutral_output(trim_rud_deg: float = 0.0, trim_elev_deg: float = 0.0, rpm: float = 0.0,
                   fin_max_deg: float = 15.0) -> ControlOutput:
    """Fins at trim, given rpm, all loops idle."""
    rud, elev = trim_rud_deg * DEG, trim_elev_deg * DEG
    return ControlOutput(AxisState(), AxisState(), AxisState(), rud, elev, 0.0, rpm,
                         mix(rud, elev, 0.0, fin_max_deg * DEG))


def open_loop_output(rudder_deg: float, elevator_deg: float, rpm: float,
                     fin_max_deg: float) -> ControlOutput:
    """Open-loop event (paper Table 1): fins and rpm straight from the file, mixed."""
    rud, elev = rudder_deg * DEG, elevator_deg * DEG
    return ControlOutput(AxisState(), AxisState(), AxisState(), rud, elev, 0.0, rpm,
                         mix(rud, elev, 0.0, fin_max_deg * DEG))


class ClosedLoopController:
    """Depth, heading and roll PIDs with the paper's deadbands; call :meth:`step` at the
    control rate with the control period ``dt_s``."""

    def __init__(self, config: ControllerConfig | None = None) -> None:
        self.config = config or ControllerConfig()
        self.depth_pid = PID(0.0, 0.0, 0.0)
        self.heading_pid = PID(0.0, 0.0, 0.0, error_map=wrap_deg)
        self.roll_pid = PID(0.0, 0.0, 0.0)
        self._apply_config(self.config)

    def _apply_config(self, c: ControllerConfig) -> None:
        self.config = c
        self.depth_pid.tunings = (c.depth_kp, c.depth_ki, c.depth_kd)
        self.heading_pid.tunings = (c.hdg_kp, c.hdg_ki, c.hdg_kd)
        self.roll_pid.tunings = (c.roll_kp, c.roll_ki, c.roll_kd)
        lim = c.fin_lim_deg
        # elevator = trim − u ∈ [−lim, lim]  ⇔  u ∈ [trim − lim, trim + lim]
        self.depth_pid.output_limits = (min(c.trim_elev_deg - lim, 0.0), max(c.trim_elev_deg + lim, 0.0))
        # rudder = trim + u
        self.heading_pid.output_limits = (min(-lim - c.trim_rud_deg, 0.0), max(lim - c.trim_rud_deg, 0.0))
        self.roll_pid.output_limits = (-lim, lim)

    def reset(self) -> None:
        """Clear all integrators (on arming or a mode change)."""
        for pid in (self.depth_pid, self.heading_pid, self.roll_pid):
            pid.reset()

    def step(self, targets: Targets, m: Measurement, dt_s: float,
             config: ControllerConfig | None = None) -> ControlOutput:
        """One control step of ``dt_s`` seconds; a new ``config`` takes effect now."""
        if config is not None and config != self.config:
            self._apply_config(config)
        c = self.config
        lim = c.fin_lim_deg

        depth_err = targets.depth_m - m.depth_m
        if abs(depth_err) < c.depth_db_m:
            self.depth_pid.hold()
            elev_deg = c.trim_elev_deg
            depth = AxisState(depth_err, self.depth_pid.components, 0.0, True, False)
        else:
            rate = m.w_m_s if c.depth_d_uses_w else m.depth_rate_m_s
            # u = kp·e + i − kd·rate; elevator = trim − u: too shallow ⇒ nose down, sinking ⇒ nose up.
            u = self.depth_pid.update(targets.depth_m, m.depth_m, dt_s, measurement_rate=rate)
            elev_deg = c.trim_elev_deg - u - c.pitch_kd * m.pitch_rate_rad_s / DEG
            depth = AxisState(depth_err, self.depth_pid.components, 0.0, False, True)
        elev_deg = min(max(elev_deg, -lim), lim)
        depth = _with_cmd(depth, elev_deg * DEG)

        hdg_err = wrap_deg((targets.heading_rad - m.yaw_rad) / DEG)
        if abs(hdg_err) < c.hdg_db_deg:
            self.heading_pid.hold()
            rud_deg = c.trim_rud_deg
            heading = AxisState(hdg_err, self.heading_pid.components, 0.0, True, False)
        else:
            u = self.heading_pid.update(targets.heading_rad / DEG, m.yaw_rad / DEG, dt_s,
                                        measurement_rate=m.yaw_rate_rad_s / DEG)
            rud_deg = c.trim_rud_deg + u
            heading = AxisState(hdg_err, self.heading_pid.components, 0.0, False, True)
        rud_deg = min(max(rud_deg, -lim), lim)
        heading = _with_cmd(heading, rud_deg * DEG)

        roll_deg = m.roll_rad / DEG
        roll_err = -roll_deg
        if abs(roll_deg) > c.roll_on_deg:
            roll_cmd_deg = self.roll_pid.update(0.0, roll_deg, dt_s,
                                                measurement_rate=m.roll_rate_rad_s / DEG)
            roll = AxisState(roll_err, self.roll_pid.components, roll_cmd_deg * DEG, False, True)
        else:
            self.roll_pid.hold()
            roll_cmd_deg = 0.0
            roll = AxisState(roll_err, self.roll_pid.components, 0.0, True, False)

        fins = mix(rud_deg * DEG, elev_deg * DEG, roll_cmd_deg * DEG, c.fin_max_deg * DEG)
        return ControlOutput(depth, heading, roll, rud_deg * DEG, elev_deg * DEG,
                             roll_cmd_deg * DEG, targets.rpm, fins)


def _with_cmd(axis: AxisState, cmd_rad: float) -> AxisState:
    return AxisState(axis.error, axis.pid, cmd_rad, axis.in_deadband, axis.active)

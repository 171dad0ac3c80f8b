"""The autopilot's AP_STATUS row, built from its estimate and controller output (the slot layout
is the contract's: `auvlink.status`, docs/hil.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from auvlink.status import MISSION_COMPLETE_CODE, MISSION_STATE_CODES, VELOCITY_SOURCE_CODES
from autopilot.control.controllers import ControlOutput
from autopilot.navigation.estimator import Estimate


@dataclass(frozen=True)
class StatusInputs:
    """Everything one AP_STATUS row is built from (rad, m, rpm)."""

    mode: int
    armed: bool
    mission_item: int
    control_updated: bool
    estimate: Estimate
    output: ControlOutput
    target_depth_m: float
    target_heading_rad: float
    target_rpm: float
    rpm_cmd: float
    fins_rad: tuple[float, float, float, float]
    target_ne: tuple[float, float] | None
    mission_state: int           # MISSION_STATE_CODES value
    mission_time_s: float
    max_rpm: float = 0.0         # HIL scaling (MAX_RPM, FIN_MAX_DEG); 0 = not reported
    fin_max_deg: float = 0.0
    mission_loads: int = 0       # missions loaded or (re)started since start-up


def status_data(s: StatusInputs) -> list[float]:
    """The 58-float DEBUG_FLOAT_ARRAY data for one step, in the contract's slot order
    (`auvlink.status.AP_STATUS_FIELDS`, docs/hil.md: the comment of each line names its first
    slot); built at once, one list a step (tests decode it back by the contract's names)."""
    est, out = s.estimate, s.output
    pos, v, w = est.pos_ned_m, est.v_body_m_s, est.omega_body_rad_s
    depth, heading, roll = out.depth, out.heading, out.roll
    fins = s.fins_rad
    ne = s.target_ne if s.target_ne else (math.nan, math.nan)
    state = s.mission_state
    return [
        float(s.mode), 1.0 if s.armed else 0.0, float(s.mission_item),             # 0 mode
        1.0 if s.control_updated else 0.0,
        float(pos[0]), float(pos[1]), float(pos[2]), float(est.depth_m),           # 4 est_north_m
        float(est.roll_rad), float(est.pitch_rad), float(est.yaw_rad),             # 8 est_roll_rad
        float(v[0]), float(v[1]), float(v[2]),                                     # 11 est_u_m_s
        float(w[0]), float(w[1]), float(w[2]),                                     # 14 est_p_rad_s
        float(s.target_depth_m), float(s.target_heading_rad), 0.0, float(s.target_rpm),  # 17 target_depth_m
        float(depth.error), float(depth.pid.p), float(depth.pid.i), float(depth.pid.d),  # 21 depth_error_m
        float(out.elevator_rad),
        math.radians(heading.error), float(heading.pid.p), float(heading.pid.i),   # 26 heading_error_rad
        float(heading.pid.d), float(out.rudder_rad),
        math.radians(roll.error), float(roll.pid.p), float(roll.pid.i), float(roll.pid.d),  # 31 roll_error_rad
        float(out.roll_cmd_rad),
        float(s.rpm_cmd),                                                          # 36 rpm_cmd
        float(fins[0]), float(fins[1]), float(fins[2]), float(fins[3]),            # 37 fin_upper_rudder_cmd_rad
        1.0 if depth.in_deadband else 0.0, 1.0 if heading.in_deadband else 0.0,    # 41 depth_in_deadband
        1.0 if roll.active else 0.0,
        float(est.speed_m_s), float(ne[0]), float(ne[1]), float(est.depth_rate_m_s),  # 44 est_speed_m_s
        1.0 if state == MISSION_COMPLETE_CODE else 0.0, float(state),              # 48 mission_complete
        float(s.mission_time_s), float(est.health),                                # 50 mission_time_s
        float(VELOCITY_SOURCE_CODES.get(est.velocity_source, 0)),                  # 52 velocity_source
        float(s.max_rpm), float(s.fin_max_deg), float(s.mission_loads),            # 53 max_rpm
        0.0, 0.0,                                                                  # 56 reserved_56
    ]

"""Paper §4.3 laws (Table 3 units per docs/autopilot.md), deadbands, signs, limits; LOS guidance."""

import math

import pytest

from autopilot.controllers import ClosedLoopController, ControllerConfig, Measurement, Targets
from autopilot.guidance import los_heading, waypoint_reached
from autopilot.params import DEFAULT_SPECS, ParameterStore

D = math.radians


def meas(depth=10.0, depth_rate=0.0, w=0.0, roll_deg=0.0, yaw_deg=0.0, roll_rate_deg=0.0,
         pitch_rate_deg=0.0, yaw_rate_deg=0.0):
    return Measurement(depth, depth_rate, w, D(roll_deg), 0.0, D(yaw_deg), D(roll_rate_deg),
                       D(pitch_rate_deg), D(yaw_rate_deg))


def ctl(**cfg):
    """The law with a wide output limit, so that exact values are not clipped."""
    return ClosedLoopController(ControllerConfig(**{"fin_lim_deg": 15.0, **cfg}))


def test_too_shallow_gives_negative_elevator_exact():
    out = ctl().step(Targets(20.0, 0.0, 880.0), meas(depth=10.0), dt_s=1.0)
    # α = −(Kp·Δ + Ki·Δ·dt) with Δ = 10 m: 0.6·10 + 0.005·10 = 6.05 deg, nose down
    assert math.degrees(out.elevator_rad) == pytest.approx(-6.05, abs=1e-9)
    assert out.depth.error == pytest.approx(10.0)
    assert out.rpm == 880.0


def test_too_deep_positive_elevator_and_sinking_damped():
    out = ctl().step(Targets(20.0, 0.0, 0.0), meas(depth=25.0), 1.0)
    assert out.elevator_rad > 0.0
    c = ctl()
    out_still = c.step(Targets(20.0, 0.0, 0.0), meas(depth=10.0), 1.0)
    c2 = ctl()
    out_sinking = c2.step(Targets(20.0, 0.0, 0.0), meas(depth=10.0, depth_rate=1.0), 1.0)
    # descending at 1 m/s adds +Kd·rate = +0.4 deg (nose up) to the command
    assert math.degrees(out_sinking.elevator_rad - out_still.elevator_rad) == pytest.approx(0.4, abs=1e-9)


def test_depth_derivative_from_w_option():
    out_rate = ctl().step(Targets(20.0, 0.0, 0.0), meas(depth=10.0, depth_rate=1.0, w=0.0), 1.0)
    out_w = ctl(depth_d_uses_w=True).step(Targets(20.0, 0.0, 0.0),
                                          meas(depth=10.0, depth_rate=1.0, w=0.0), 1.0)
    assert math.degrees(out_w.elevator_rad - out_rate.elevator_rad) == pytest.approx(-0.4, abs=1e-9)


def test_pitch_damping_optional():
    base = ctl().step(Targets(20.0, 0.0, 0.0), meas(depth=10.0, pitch_rate_deg=2.0), 1.0)
    damped = ctl(pitch_kd=0.5).step(Targets(20.0, 0.0, 0.0), meas(depth=10.0, pitch_rate_deg=2.0), 1.0)
    assert math.degrees(damped.elevator_rad - base.elevator_rad) == pytest.approx(-1.0, abs=1e-9)


def test_heading_signs_and_exact():
    out = ctl().step(Targets(10.0, D(90.0), 0.0), meas(yaw_deg=80.0), 1.0)
    assert math.degrees(out.rudder_rad) == pytest.approx(0.3 * 10 + 0.01 * 10, abs=1e-9)
    assert all(f > 0 for f in out.fins_rad[:2])  # both rudders +
    out = ctl().step(Targets(10.0, D(350.0), 0.0), meas(yaw_deg=10.0), 1.0)
    assert out.heading.error == pytest.approx(-20.0, abs=1e-9)
    assert math.degrees(out.rudder_rad) == pytest.approx(-(0.3 * 20 + 0.01 * 20), abs=1e-9)
    # yawing toward the target at 5 deg/s: derivative −Kd·rate reduces the rudder by 1 deg
    out2 = ctl().step(Targets(10.0, D(90.0), 0.0), meas(yaw_deg=80.0, yaw_rate_deg=5.0), 1.0)
    assert math.degrees(out2.rudder_rad) == pytest.approx(3.1 - 1.0, abs=1e-9)


def test_deadband_holds_trim_and_freezes_integrator():
    c = ctl(trim_elev_deg=1.5, trim_rud_deg=-0.5)
    c.step(Targets(20.0, 0.0, 0.0), meas(depth=15.0), 1.0)  # outside: integrates
    i_before = c.depth_pid.integral
    assert i_before != 0.0
    for _ in range(5):
        out = c.step(Targets(20.0, D(1.5), 0.0), meas(depth=18.5), 1.0)  # |Δ| 1.5 m < 2 m, 1.5° < 2°
        assert math.degrees(out.elevator_rad) == pytest.approx(1.5, abs=1e-9)
        assert math.degrees(out.rudder_rad) == pytest.approx(-0.5, abs=1e-9)
        assert out.depth.in_deadband and out.heading.in_deadband
    assert c.depth_pid.integral == i_before


def test_roll_control_only_beyond_one_degree():
    out = ctl().step(Targets(10.0, 0.0, 0.0), meas(roll_deg=0.8), 1.0)
    assert out.roll_cmd_rad == 0.0 and not out.roll.active
    out = ctl().step(Targets(10.0, 0.0, 0.0), meas(roll_deg=5.0), 1.0)
    assert out.roll.active
    # +roll (starboard down) → −δa: Kp·(0 − 5) = −1.25 deg
    assert math.degrees(out.roll_cmd_rad) == pytest.approx(-1.25, abs=1e-9)
    up, low, port, stbd = out.fins_rad
    assert up > 0 and low < 0 and port > 0 and stbd < 0


def test_output_limit_and_no_windup():
    c = ctl(fin_lim_deg=15.0)
    for _ in range(50):
        out = c.step(Targets(100.0, 0.0, 0.0), meas(depth=0.0), 1.0)
        assert math.degrees(out.elevator_rad) == pytest.approx(-15.0, abs=1e-9)
    assert abs(c.depth_pid.integral) <= 15.0 + 1e-9


def test_params_change_takes_effect_next_step():
    store = ParameterStore(DEFAULT_SPECS)
    c = ClosedLoopController(ControllerConfig.from_params(store))
    a = c.step(Targets(20.0, 0.0, 0.0), meas(depth=17.0), 1.0, ControllerConfig.from_params(store))
    store.set("DEPTH_KP", 1.2)
    store.set("DEPTH_KI", 0.0)
    c.reset()
    b = c.step(Targets(20.0, 0.0, 0.0), meas(depth=17.0), 1.0, ControllerConfig.from_params(store))
    assert math.degrees(b.elevator_rad) == pytest.approx(-3.6, rel=1e-6)
    assert math.degrees(a.elevator_rad) == pytest.approx(-(1.8 + 0.015), rel=1e-6)


# ---------------------------------------------------------------- guidance

def test_los_on_the_leg_follows_path_angle():
    r = los_heading((0.0, 0.0), (100.0, 100.0), (10.0, 10.0), 20.0)
    assert r.heading_rad == pytest.approx(math.pi / 4)
    assert r.cross_track_m == pytest.approx(0.0, abs=1e-12)
    assert r.along_track_m == pytest.approx(math.hypot(10, 10))


def test_los_steers_back_to_the_leg():
    # leg due north, vehicle 20 m east (right of the leg): steer left by atan(20/20) = 45°
    r = los_heading((0.0, 0.0), (100.0, 0.0), (50.0, 20.0), 20.0)
    assert r.cross_track_m == pytest.approx(20.0)
    assert math.degrees(r.heading_rad) == pytest.approx(-45.0)
    r = los_heading((0.0, 0.0), (100.0, 0.0), (50.0, -20.0), 20.0)
    assert math.degrees(r.heading_rad) == pytest.approx(45.0)
    # heading wraps: leg due south, vehicle left of it (east side when facing south is left)
    r = los_heading((0.0, 0.0), (-100.0, 0.0), (-50.0, 1.0), 1.0)
    assert abs(math.degrees(r.heading_rad)) > 90.0


def test_waypoint_acceptance_and_overshoot():
    r = los_heading((0.0, 0.0), (100.0, 0.0), (95.0, 3.0), 20.0)
    assert waypoint_reached(r, 10.0)
    r = los_heading((0.0, 0.0), (100.0, 0.0), (50.0, 0.0), 20.0)
    assert not waypoint_reached(r, 10.0)
    r = los_heading((0.0, 0.0), (100.0, 0.0), (120.0, 40.0), 20.0)  # passed it, outside circle
    assert waypoint_reached(r, 10.0)


def test_degenerate_leg_points_at_waypoint():
    r = los_heading((5.0, 5.0), (5.0, 5.0), (0.0, 5.0), 20.0)
    assert r.heading_rad == pytest.approx(0.0)
    with pytest.raises(ValueError):
        los_heading((0, 0), (1, 1), (0, 0), 0.0)

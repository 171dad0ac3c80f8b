import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sitl.plant import frames

ANGLES = [(0.0, 0.0, 0.0), (0.3, -0.2, 1.0), (-1.2, 0.7, -2.5), (2.9, -1.4, 3.1), (0.1, 1.5, 0.2)]


@pytest.mark.parametrize("roll,pitch,yaw", ANGLES)
def test_rotation_matches_scipy_zyx_and_is_orthonormal(roll, pitch, yaw):
    R = frames.rotation_from_euler(roll, pitch, yaw)
    ref = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
    np.testing.assert_allclose(R, ref, atol=1e-14)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(frames.rotation_from_quat(frames.quat_from_euler(roll, pitch, yaw)), R, atol=1e-14)


def test_paper_fig3_row1_is_the_erratum():
    # DESIGN.md §3: row 1 of the inertial->body matrix must be [cψcθ, sψcθ, −sθ]
    roll, pitch, yaw = 0.4, 0.3, 1.1
    R_bn = frames.rotation_from_euler(roll, pitch, yaw).T
    np.testing.assert_allclose(R_bn[0], [math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch), -math.sin(pitch)], atol=1e-15)


def test_single_axis_sign_conventions():
    # +yaw turns the nose from north toward east
    nose = frames.rotation_from_euler(0, 0, math.radians(90)) @ [1, 0, 0]
    np.testing.assert_allclose(nose, [0, 1, 0], atol=1e-15)
    # +pitch raises the nose (NED z up is negative)
    nose = frames.rotation_from_euler(0, math.radians(30), 0) @ [1, 0, 0]
    assert nose[2] < 0
    # +roll puts the starboard side down
    stbd = frames.rotation_from_euler(math.radians(30), 0, 0) @ [0, 1, 0]
    assert stbd[2] > 0


@pytest.mark.parametrize("roll,pitch,yaw", ANGLES[:4])
def test_quaternion_euler_round_trip(roll, pitch, yaw):
    e = frames.euler_from_quat(frames.quat_from_euler(roll, pitch, yaw))
    np.testing.assert_allclose(e, [roll, pitch, yaw], atol=1e-12)


def test_quaternion_rate_agrees_with_paper_euler_rate_matrix():
    roll, pitch, yaw = 0.3, -0.4, 0.8
    w = np.array([0.2, -0.1, 0.3])
    q = frames.quat_from_euler(roll, pitch, yaw)
    h = 1e-6
    e_plus = frames.euler_from_quat(q + h * frames.quat_derivative(q, w))
    e_minus = frames.euler_from_quat(q - h * frames.quat_derivative(q, w))
    np.testing.assert_allclose((e_plus - e_minus) / (2 * h), frames.euler_rate_matrix(roll, pitch) @ w, rtol=1e-6)


def test_quaternion_kinematics_pass_through_vertical():
    # a pure pitch rate of 1 rad/s for 2 s rotates through θ = 90° without any singularity
    q = frames.quat_from_euler(0, 0, 0)
    h, w = 1e-3, np.array([0.0, 1.0, 0.0])
    for _ in range(2000):
        k1 = frames.quat_derivative(q, w)
        k2 = frames.quat_derivative(q + 0.5 * h * k1, w)
        k3 = frames.quat_derivative(q + 0.5 * h * k2, w)
        k4 = frames.quat_derivative(q + h * k3, w)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-9)
    nose = frames.rotation_from_quat(q) @ [1, 0, 0]
    np.testing.assert_allclose(nose, [math.cos(2.0), 0, -math.sin(2.0)], atol=1e-9)


def test_wrap_pi():
    assert frames.wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert frames.wrap_pi(-math.pi) == pytest.approx(math.pi)
    assert frames.wrap_pi(0.1) == pytest.approx(0.1)


def _open_loop_states(etv, env):
    """The states of a real open-loop run (Table 1 file, 300 s: turns, dives, rolls)."""
    from sitl.harness.eventfile import load_open_loop
    from sitl.harness.missions import resolve_mission
    from sitl.harness.openloop import integrate, start_state

    path = resolve_mission("table1_openloop.csv")
    schedule = load_open_loop(path, etv)
    _, x0 = start_state(path, schedule, 300.0, 0.1, None, 2.0, 30.0)
    return integrate(schedule, etv, env, x0, 300.0)[1].x


def test_state_functions_of_an_array_are_each_rows_own_call_bit_for_bit(etv, env):
    from sitl.plant import state

    x = _open_loop_states(etv, env)
    odd = x[:4].copy()
    odd[0, 3:7] = (0.5, 0.5, 0.5, 0.5)            # pitch argument beyond ±1 before the clip: ±90°
    odd[1, 3:7] = (0.5, -0.5, 0.5, 0.5)
    odd[2, 3:7] = np.nan                          # NaN: NaN angles
    odd[3, 3:7] = (0.0, 0.0, 0.0, -1.0)           # -0.0 and exact zeros
    x = np.concatenate([x, odd])
    for f in (state.euler_rad, state.vel_ned, state.R_nb):
        rows = np.array([f(xi) for xi in x])
        whole = f(x)
        assert whole.shape == rows.shape
        assert whole.tobytes() == rows.tobytes(), f.__name__
        half = len(x) // 2
        assert f(x[:2 * half].reshape(2, half, 13)).tobytes() == rows[:2 * half].tobytes()   # any leading shape
        assert f(x[:0]).shape == (0, *rows.shape[1:])


def test_geodetic_of_many_positions_is_each_ones_own_call_bit_for_bit(etv, env):
    x = _open_loop_states(etv, env)
    pos = np.concatenate([x[:, 0:3], [[0.0, 0.0, 0.0], [-0.0, -0.0, 1.0], [3e6, -2.5e7, 10.0]]])
    rows = np.array([env.ned_to_geodetic(p) for p in pos])
    assert np.column_stack(env.ned_to_geodetic(pos, rows=True)).tobytes() == rows.tobytes()
    assert all(type(v) is float for v in env.ned_to_geodetic(pos[5]))


def test_a_nan_quaternion_has_nan_angles_not_a_clipped_pitch():
    q = np.array([np.nan, 0.0, 0.0, 1.0])
    assert np.isnan(frames.euler_from_quat(q)).all()
    assert np.isnan(frames.euler_from_quat(np.stack([q, q]))).all()
    # the clip still catches round-off: a quaternion a hair past the pole gives exactly ±90°
    tilted = np.array([np.sqrt(0.5), 0.0, np.sqrt(0.5) * (1 + 1e-16), 0.0])
    assert frames.euler_from_quat(tilted)[1] == pytest.approx(np.pi / 2)

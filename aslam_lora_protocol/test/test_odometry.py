"""Odometry from wheel encoders, SE(2) twist integration, pose interpolation."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_lora_protocol.kinematics import MecanumGeometry, wheel_speeds
from aslam_lora_protocol.odometry import WheelOdometry, integrate_twist, interpolate_pose

G = MecanumGeometry(0.05, 0.2, 0.2)


def test_quarter_circle_is_exact():
    """Vx = 1 m/s, wz = pi/2 rad/s for 1 s: a quarter circle of radius 2/pi."""
    x, y, yaw = integrate_twist((0.0, 0.0, 0.0), (1.0, 0.0, math.pi / 2), 1.0)
    r = 2 / math.pi
    assert (x, y, yaw) == pytest.approx((r, r, math.pi / 2))


@settings(max_examples=100, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-2, 2), st.floats(0.01, 2))
def test_one_step_equals_many_small_steps(vx, vy, wz, dt):
    one = integrate_twist((0.3, -0.2, 0.4), (vx, vy, wz), dt)
    many = (0.3, -0.2, 0.4)
    for _ in range(200):
        many = integrate_twist(many, (vx, vy, wz), dt / 200)
    assert one[:2] == pytest.approx(many[:2], abs=1e-6)
    assert math.cos(one[2] - many[2]) == pytest.approx(1.0, abs=1e-9)


def test_wheel_odometry_follows_encoders():
    odo = WheelOdometry(G)
    angles = np.zeros(4)
    odo.update(angles, 0.0)
    w = wheel_speeds(0.2, 0.1, 0.3, G)
    for k in range(1, 101):
        angles = angles + w * 0.05
        odo.update(angles, 0.05 * k)
    expected = integrate_twist((0, 0, 0), (0.2, 0.1, 0.3), 5.0)
    assert odo.pose == pytest.approx(expected, abs=1e-9)
    assert odo.twist == pytest.approx((0.2, 0.1, 0.3))
    assert odo.wheel_radps == pytest.approx(w)
    assert odo.last_update_s == pytest.approx(5.0)


def test_interpolate_pose():
    hist = [(0.0, (0.0, 0.0, 3.0)), (1.0, (1.0, 2.0, -3.0))]
    x, y, yaw = interpolate_pose(hist, 0.5)
    assert (x, y) == pytest.approx((0.5, 1.0))
    assert abs(yaw) == pytest.approx(math.pi, abs=0.01)     # shortest way through +-pi
    assert interpolate_pose(hist, 2.0) is None
    assert interpolate_pose([(0.0, (0, 0, 0)), (5.0, (1, 0, 0))], 1.0) is None

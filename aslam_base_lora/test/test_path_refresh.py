"""path_refresh: how far map->odom corrections move the waypoints still ahead, in odom."""

import math

import numpy as np
import pytest

from aslam_base_lora.core.path_refresh import drift_m, mean_pose, points_ahead, to_odom


def test_to_odom_inverts_the_map_odom_pose():
    pts = np.array([[1.0, 0.0], [2.0, 1.0]])
    odom = to_odom(pts, (1.0, 0.0, math.pi / 2))
    assert odom == pytest.approx(np.array([[0.0, 0.0], [1.0, -1.0]]))


def test_drift_is_the_largest_displacement_of_the_points():
    pts = [(0.0, 0.0), (10.0, 0.0)]
    assert drift_m(pts, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) == 0.0
    assert drift_m(pts, (0.0, 0.0, 0.0), (0.05, -0.02, 0.0)) == pytest.approx(math.hypot(.05, .02))
    # a yaw correction moves far waypoints most: 10 m × 0.01 rad
    assert drift_m(pts, (0.0, 0.0, 0.0), (0.0, 0.0, 0.01)) == pytest.approx(0.1, rel=1e-3)
    assert drift_m([], (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)) == 0.0


def test_points_ahead_follow_the_path_up_to_the_horizon():
    pts = points_ahead((0.0, 0.0), [(1.0, 0.0), (1.0, 1.0)], 1.6, 0.5)
    assert pts == pytest.approx(np.array([[0, 0], [0.5, 0], [1, 0], [1, 0.5], [1, 0.6]]))
    assert points_ahead((0.0, 0.0), [(0.1, 0.0)], 3.0) == pytest.approx(
        np.array([[0.0, 0.0], [0.1, 0.0]]))          # a path shorter than the horizon


def test_a_heading_correction_matters_near_the_robot_only():
    # 0.0025 rad about the robot: a waypoint 20 m ahead moves 5 cm, the next 2 m only 5 mm
    ahead = points_ahead((0.0, 0.0), [(20.0, 0.0)], 2.0)
    assert drift_m(ahead, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0025)) == pytest.approx(0.005, rel=1e-2)
    assert drift_m([(20.0, 0.0)], (0.0, 0.0, 0.0), (0.0, 0.0, 0.0025)) > 0.049


def test_mean_pose_averages_jitter_and_wraps_yaw():
    samples = [(0.0, (1.0, 0.0, math.pi - 0.1)), (0.1, (1.2, 0.2, -math.pi + 0.1))]
    x, y, yaw = mean_pose(samples)
    assert (x, y) == pytest.approx((1.1, 0.1)) and abs(abs(yaw) - math.pi) < 1e-9

"""path_refresh: how far map->odom corrections move the waypoints still ahead, in odom."""

import math

import numpy as np
import pytest

from aslam_base_lora.core.path_refresh import drift_m, to_odom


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

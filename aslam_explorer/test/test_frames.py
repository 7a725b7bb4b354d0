"""map→odom from SLAM poses and buffered odometry (no tf2 needed), SE(2) helpers."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_explorer.core.frames import (
    MapOdomEstimator,
    compose,
    inverse,
    transform_points,
    truncate_polyline,
)

poses = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-math.pi, math.pi))


@settings(max_examples=60, deadline=None)
@given(poses, poses)
def test_compose_with_the_inverse_is_identity_and_matches_points(a, b):
    ident = compose(a, inverse(a))
    assert np.allclose(ident[:2], 0.0, atol=1e-9) and abs(math.sin(ident[2])) < 1e-9
    ab = compose(a, b)
    assert np.allclose(transform_points(a, [b[:2]])[0], ab[:2], atol=1e-9)


def test_the_estimate_recovers_map_to_odom_between_odometry_samples():
    truth = (1.5, -0.7, 0.4)                   # map→odom: drift SLAM has corrected
    est = MapOdomEstimator()
    # the base moves along x in odom at 0.3 m/s, reporting once a second
    for t in range(0, 6):
        est.add_odom(float(t), (0.3 * t, 0.0, 0.0))
    base_in_odom = (0.3 * 2.5, 0.0, 0.0)       # SLAM pose between two telemetry frames
    slam_pose = compose(truth, base_in_odom)
    got = est.add_slam_pose(2.5, slam_pose)
    assert got == pytest.approx(truth, abs=1e-9)
    goal_map = compose(truth, (3.0, 1.0, 0.0))[:2]
    assert est.map_to_odom_points([goal_map])[0] == pytest.approx((3.0, 1.0), abs=1e-9)


def test_no_estimate_without_odometry_covering_the_stamp():
    est = MapOdomEstimator(max_age_s=2.0)
    assert est.add_slam_pose(1.0, (0, 0, 0)) is None
    assert est.map_to_odom_points([(1.0, 2.0)]) is None
    est.add_odom(5.0, (0.0, 0.0, 0.0))
    assert est.add_slam_pose(4.0, (0, 0, 0)) is None      # before the buffer
    assert est.add_slam_pose(8.0, (0, 0, 0)) is None      # odometry too old
    assert est.add_slam_pose(6.0, (1.0, 0.0, 0.0)) == pytest.approx((1.0, 0.0, 0.0))


def test_time_going_back_restarts_the_buffer():
    est = MapOdomEstimator()
    est.add_odom(10.0, (5.0, 0.0, 0.0))
    est.add_odom(1.0, (0.0, 0.0, 0.0))
    assert len(est.odom) == 1 and est.odom_at(1.0) == (0.0, 0.0, 0.0)


def test_truncate_polyline_keeps_the_first_metres():
    xy = [(0, 0), (4, 0), (4, 4), (0, 4)]
    cut = truncate_polyline(xy, 6.0)
    assert cut.tolist() == [[0, 0], [4, 0], [4, 2]]
    assert truncate_polyline(xy, 12.0).tolist() == [[0, 0], [4, 0], [4, 4], [0, 4]]
    assert truncate_polyline(xy, 0.0).shape == (4, 2)
    assert truncate_polyline(xy, 4.0).tolist() == [[0, 0], [4, 0]]


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=2, max_size=12),
       st.floats(0.1, 60))
def test_truncated_length_is_the_requested_one(points, max_m):
    xy = np.asarray(points, float)
    full = np.hypot(*np.diff(xy, axis=0).T).sum()
    cut = truncate_polyline(xy, max_m)
    length = np.hypot(*np.diff(cut, axis=0).T).sum() if len(cut) > 1 else 0.0
    assert length == pytest.approx(min(full, max_m), abs=1e-6)

"""SE(2) helpers, odometry interpolation/extrapolation and scan → points (property tests)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_common import se2
from aslam_slam.core.odometry import OdometryBuffer, integrate_twist
from aslam_slam.core.scan_points import beam_angles, scan_to_points, scan_to_rays

coord = st.floats(-50.0, 50.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
pose = st.tuples(coord, coord, angle)


def _close(a, b, tol=1e-9):
    return (abs(a[0] - b[0]) < tol and abs(a[1] - b[1]) < tol
            and abs(float(se2.wrap_angle(a[2] - b[2]))) < tol)


@settings(max_examples=60, deadline=None)
@given(pose, pose)
def test_compose_inverse_and_relative_agree_with_matrices(a, b):
    assert _close(se2.compose(a, se2.inverse(a)), (0.0, 0.0, 0.0), 1e-7)
    assert _close(se2.compose(a, se2.relative(a, b)), b, 1e-7)
    m = se2.to_matrix3(a) @ se2.to_matrix3(b)
    c = se2.compose(a, b)
    assert np.allclose(m, se2.to_matrix3(c), atol=1e-9)
    assert _close(se2.from_matrix4(se2.to_matrix4(c)), c, 1e-9)


@settings(max_examples=60, deadline=None)
@given(angle)
def test_yaw_quaternion_round_trip(yaw):
    q = se2.yaw_to_quaternion(yaw)
    assert abs(float(se2.wrap_angle(se2.quaternion_to_yaw(*q) - yaw))) < 1e-9


@settings(max_examples=40, deadline=None)
@given(pose, st.floats(-1, 1), st.floats(-1, 1), st.floats(-2, 2), st.floats(0.01, 2.0))
def test_twist_arc_matches_fine_integration(start, vx, vy, wz, dt):
    exact = integrate_twist(start, (vx, vy, wz), dt)
    p = start
    for _ in range(2000):
        p = se2.compose(p, (vx * dt / 2000, vy * dt / 2000, wz * dt / 2000))
    assert _close(exact, p, 2e-3)


def test_odometry_buffer_interpolates_and_extrapolates_at_constant_twist():
    buf = OdometryBuffer(max_extrapolation_s=1.0)
    assert buf.pose_at(1.0) is None
    buf.add(0.0, (0.0, 0.0, 0.0), (0.4, 0.1, 0.0))
    buf.add(1.0, (0.4, 0.1, 0.2), (0.4, 0.1, 0.2))
    assert buf.pose_at(0.5) == pytest.approx((0.2, 0.05, 0.1))
    assert buf.pose_at(-1.0) == (0.0, 0.0, 0.0)
    ahead = buf.pose_at(1.5)           # LoRa: the scan is newer than the last odometry
    assert ahead == pytest.approx(integrate_twist((0.4, 0.1, 0.2), (0.4, 0.1, 0.2), 0.5))
    capped = buf.pose_at(9.0)          # never more than max_extrapolation_s ahead
    assert capped == pytest.approx(integrate_twist((0.4, 0.1, 0.2), (0.4, 0.1, 0.2), 1.0))
    buf.add(0.5, (0.25, 0.0, 0.0))     # late, out-of-order sample lands in place
    assert buf.pose_at(0.5) == pytest.approx((0.25, 0.0, 0.0))
    assert buf.pose_at(0.75)[0] == pytest.approx(0.325)


def test_odometry_buffer_without_twist_uses_the_last_two_samples():
    buf = OdometryBuffer()
    buf.add(0.0, (0.0, 0.0, 0.0))
    buf.add(0.5, (0.2, 0.0, 0.0))
    assert buf.pose_at(1.0)[0] == pytest.approx(0.4)


def test_scan_to_rays_filters_ranges_and_applies_the_mount():
    angles = beam_angles(-math.pi / 2, math.pi / 2, 3)          # -90°, 0°, 90°
    r = np.array([1.0, np.inf, 0.01], np.float32)               # hit, no return, too close
    rays = scan_to_rays(r, angles, 0.05, 10.0, mount=(0.2, 0.0, math.pi / 2),
                        no_return_clear_m=3.0)
    assert rays.origin_xy == (0.2, 0.0)
    assert rays.hit.tolist() == [True, False]
    # laser yawed +90°: its -90° beam points along base +x, its 0° beam along base +y
    assert rays.end_xy[0] == pytest.approx((1.2, 0.0), abs=1e-6)
    assert rays.end_xy[1] == pytest.approx((0.2, 3.0), abs=1e-6)
    no_clear = scan_to_rays(r, angles, 0.05, 10.0, no_return_clear_m=0.0)
    assert no_clear.hit.tolist() == [True]
    far = scan_to_points(np.array([50.0, 5.0, np.nan]), angles, 0.05, 10.0)
    assert far == pytest.approx(np.array([[5.0, 0.0]]), abs=1e-9)
    with pytest.raises(ValueError):
        scan_to_rays(np.ones(4), angles, 0.05, 10.0)

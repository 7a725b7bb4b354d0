"""REP 117 ranges in SLAM: -inf (too close) and NaN (erroneous) are neither hits nor free."""

import math

import numpy as np
from sensor_msgs.msg import LaserScan

from aslam_slam import conversions
from aslam_slam.core.scan_points import rep117_ranges, scan_to_rays


def test_minus_inf_and_nan_are_neither_hits_nor_free_rays():
    ranges = np.array([-np.inf, np.nan, np.inf, 0.05, 2.0, 50.0], dtype=np.float32)
    angles = np.linspace(-1.0, 1.0, ranges.size)
    rays = scan_to_rays(ranges, angles, 0.1, 30.0, no_return_clear_m=4.0)
    # one hit (2.0 m) and two free-only rays: +inf and 50 m (beyond range_max)
    assert rays.hit.tolist() == [False, True, False]
    lengths = np.hypot(*rays.end_xy.T)
    assert np.allclose(lengths, [4.0, 2.0, 4.0])
    assert np.allclose(np.arctan2(rays.end_xy[:, 1], rays.end_xy[:, 0]), angles[[2, 4, 5]])


def test_rep117_ranges_marks_what_a_non_rep117_driver_left_finite():
    r = rep117_ranges([0.48, 0.5, 10.0, 300.0, np.nan, -np.inf, np.inf], 0.5, 250.0)
    assert np.isneginf(r[0]) and r[1] == 0.5 and r[2] == 10.0 and np.isposinf(r[3])
    assert np.isnan(r[4]) and np.isneginf(r[5]) and np.isposinf(r[6])


def _scan(ranges, range_min, range_max):
    msg = LaserScan(angle_min=-0.5, angle_increment=0.25, range_min=range_min,
                    range_max=range_max)
    msg.ranges = [float(v) for v in ranges]
    return msg


def test_scan_arrays_applies_the_message_limits():
    ranges, angles = conversions.scan_arrays(_scan([0.48, 1.0, 260.0, math.inf], 0.5, 250.0))
    assert np.isneginf(ranges[0]) and ranges[1] == 1.0 and np.isposinf(ranges[2:]).all()
    assert np.allclose(angles, [-0.5, -0.25, 0.0, 0.25])
    unset, _ = conversions.scan_arrays(_scan([0.48, 1.0], 0.0, 0.0))   # no limits: as is
    assert np.allclose(unset, [0.48, 1.0])

"""Profile -> LaserScan fields: the angle convention, gaps, no-return, timing."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_lidar_driver.core.scan import classify_ranges, profile_to_scan
from aslam_usp.angles import device_to_laser_ticks, laser_to_device_ticks
from aslam_usp.profile import Profile, Sector

STEP = 8  # 0.5 deg


def _sector(start_ticks, n, t_start_ms, t_end_ms, distance_m, step=STEP):
    raw = np.where(np.isfinite(distance_m), np.rint(np.nan_to_num(distance_m, posinf=0) * 256), 0)
    return Sector(0, step, n, t_start_ms, start_ticks, raw.astype(np.uint16), None,
                  np.arange(n, dtype=np.uint16), t_end_ms, (start_ticks + step * (n - 1)) % 5760)


def _angles(fields):
    return fields.angle_min_rad + np.arange(len(fields.ranges)) * fields.angle_increment_rad


def test_figure_directions_map_to_rep103():
    """Device 180 deg (opposite the base) is +x, 90 deg (left in the figure) is +y."""
    for device_deg, laser_deg in ((180, 0), (90, 90), (270, -90), (0, -180)):
        assert device_to_laser_ticks(device_deg * 16) == laser_deg * 16
        assert laser_to_device_ticks(laser_deg * 16) == device_deg * 16 % 5760
    # upside down the sweep is mirrored: 90 deg becomes the right-hand side
    assert device_to_laser_ticks(90 * 16, inverted=True) == -90 * 16


@given(st.integers(-10 ** 6, 10 ** 6), st.booleans())
def test_angle_maps_are_inverse(ticks, inverted):
    laser = device_to_laser_ticks(ticks, inverted)
    assert -2880 <= laser < 2880
    assert laser_to_device_ticks(laser, inverted) == ticks % 5760


def test_full_circle_scan_is_ccw_from_minus_pi_and_time_ordered():
    # default sector: device 0.5 .. 360 deg swept in 100 ms; ranges encode the device angle
    device_deg = (8 + STEP * np.arange(720)) % 5760 / 16.0
    ranges = 1.0 + device_deg / 100.0
    profile = Profile(0x3DFF, [_sector(8, 720, 1000, 1100, ranges)], 1, 1, 0, bytes(4))
    fields = profile_to_scan(profile, STEP, 10, 250.0)
    assert len(fields.ranges) == 720
    assert fields.angle_min_rad == pytest.approx(-math.pi)
    assert fields.angle_max_rad == pytest.approx(math.pi - math.radians(0.5))
    assert fields.angle_increment_rad == pytest.approx(math.radians(0.5))
    laser_deg = np.degrees(_angles(fields))
    expected_device = np.mod(180.0 - laser_deg, 360.0)
    assert np.allclose(fields.ranges, 1.0 + expected_device / 100.0, atol=1 / 256)
    # ray 0 (-180 deg = device 360) is the last point swept: stamp = TEND, then backwards
    assert fields.first_ray_rel_s == pytest.approx(0.1)
    assert fields.time_increment_s == pytest.approx(-0.1 / 719)
    assert fields.scan_time_s == pytest.approx(0.1 / 719 * 720)
    times = fields.first_ray_rel_s + np.arange(720) * fields.time_increment_s
    assert times.min() == pytest.approx(0.0, abs=1e-9)
    assert len(fields.intensities) == 720


def test_no_return_and_out_of_range_are_inf_and_gaps_are_nan():
    # two sectors, laser +10..+90 and -90..-10 deg; device 90..170 and 190..270
    front_left = _sector(90 * 16, 161, 0, 44, np.full(161, np.inf))
    front_right = _sector(190 * 16, 161, 55, 100, np.r_[np.full(160, 3.0), 251.0])
    blank = Sector(1, STEP, 0, 50, 171 * 16, None, None, None, 50, 189 * 16)
    profile = Profile(0x39FF, [front_left, blank, front_right], 1, 1, 0, bytes(4))
    fields = profile_to_scan(profile, STEP, 10, 100.0, echo=False)
    angles = np.degrees(_angles(fields))
    assert angles[0] == pytest.approx(-90.0) and angles[-1] == pytest.approx(90.0)
    inside = np.abs(angles) < 10 - 1e-6
    assert np.isnan(fields.ranges[inside]).all()
    assert np.isinf(fields.ranges[angles >= 10 - 1e-6]).all()
    right = angles <= -10 + 1e-6
    assert np.allclose(fields.ranges[right][1:], 3.0)
    assert np.isnan(fields.ranges[0])  # 251 m (device 270 deg = laser -90 deg) is invalid
    assert fields.intensities.size == 0
    assert fields.n_returns == 160


def test_rep117_too_close_is_minus_inf_no_echo_plus_inf_invalid_nan():
    """REP 117: < range_min → -inf, no return or > range_max → +inf, erroneous → NaN."""
    metres = np.array([0.0, 0.48, 0.49, 0.497, 0.5, 1.0, 99.9, 100.5, 249.9, 250.0, 255.9])
    raw = np.rint(metres * 256).astype(np.uint16)
    r = classify_ranges(raw, 0.5, 100.0)
    assert np.isposinf(r[0])                                  # no echo
    assert np.isneginf(r[1:4]).all()                          # 0.48..0.497 m: too close
    assert r[4] == 0.5 and r[5] == 1.0 and r[6] == pytest.approx(99.9, abs=1 / 256)
    assert np.isposinf(r[7:9]).all()                          # beyond range_max
    assert np.isnan(r[9:]).all()                              # the device's invalid marker
    # REP 117's validity check keeps exactly the finite returns
    with np.errstate(invalid='ignore'):
        valid = (0.5 <= r) & (r <= 100.0)
    assert valid.tolist() == np.isfinite(r).tolist()
    sector = _sector(90 * 16, 11, 0, 10, metres)
    fields = profile_to_scan(Profile(0x39FF, [sector], 1, 1, 0, bytes(4)), STEP, 10, 100.0,
                             echo=False, range_min_m=0.5)
    assert np.isneginf(fields.ranges).sum() == 3 and fields.n_returns == 3


def test_sector_behind_starts_after_the_largest_gap():
    profile = Profile(0x39FF, [_sector(5600, 41, 0, 5, np.full(41, 2.0))], 1, 1, 0, bytes(4))
    fields = profile_to_scan(profile, STEP, 10, 250.0)
    assert math.degrees(fields.angle_min_rad) == pytest.approx(170.0)
    assert math.degrees(fields.angle_max_rad) == pytest.approx(190.0)
    assert np.allclose(fields.ranges, 2.0)


def test_clock_wrap_inside_a_profile():
    profile = Profile(0x39FF, [_sector(8, 720, 65500, 64, np.full(720, 2.0))], 1, 1, 0,
                      bytes(4))
    fields = profile_to_scan(profile, STEP, 10, 250.0)
    assert fields.first_ray_rel_s == pytest.approx(0.1)
    assert fields.ref_clock_ms == 65500


@settings(max_examples=40, deadline=None)
@given(st.sampled_from([2, 4, 6, 8, 10, 12, 16]), st.booleans(), st.integers(0, 5759))
def test_every_point_lands_on_its_own_ray(step, inverted, start):
    start -= start % step
    n = 5760 // step // 3
    distances = 1.0 + np.arange(n) / 256.0
    profile = Profile(0x39FF, [_sector(start, n, 0, 33, distances, step)], 1, 1, 0, bytes(4))
    fields = profile_to_scan(profile, step, 10, 250.0, inverted=inverted)
    finite = fields.ranges[np.isfinite(fields.ranges)]
    assert len(finite) == n
    assert np.allclose(np.sort(finite), distances, atol=1e-6)
    device = np.mod(start + step * np.arange(n), 5760)
    want = np.mod(device_to_laser_ticks(device, inverted), 5760)
    got = np.rint(np.degrees(_angles(fields)[np.isfinite(fields.ranges)]) * 16).astype(int)
    assert np.array_equal(np.sort(np.mod(got, 5760)), np.sort(want))
    assert (fields.time_increment_s > 0) == inverted

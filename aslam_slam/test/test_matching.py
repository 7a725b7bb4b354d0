"""Degeneracy detection, correlative matching, KISS-ICP registration with the odometry prior."""

import math

import numpy as np
import pytest

from aslam_common import se2
from aslam_slam.core.correlative import LikelihoodField, gaussian_dilation, match
from aslam_slam.core.degeneracy import scan_constraint, scan_normals
from aslam_slam.core.refine import MapIndex, point_to_line
from aslam_slam.core.registration import RegistrationConfig, ScanRegistration


def _box_scan(pose, half_x, half_y, n=720, bumps=()):
    """Ray-cast a rectangular room [-half_x, half_x] × [-half_y, half_y] from pose."""
    x, y, yaw = pose
    a = -math.pi + np.arange(n) * 2 * math.pi / n
    dx, dy = np.cos(a + yaw), np.sin(a + yaw)
    with np.errstate(divide='ignore'):
        tx = np.where(dx > 0, (half_x - x) / dx, (-half_x - x) / dx)
        ty = np.where(dy > 0, (half_y - y) / dy, (-half_y - y) / dy)
    r = np.minimum(np.abs(tx), np.abs(ty))
    for bx, by, br in bumps:       # round pillars give the corridor some features
        ox, oy = x - bx, y - by
        b = ox * dx + oy * dy
        c = ox * ox + oy * oy - br * br
        disc = b * b - c
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        r = np.where((disc > 0) & (t > 0) & (t < r), t, r)
    return np.column_stack((r * np.cos(a), r * np.sin(a))), r, a


def test_corridor_is_degenerate_along_its_axis_and_a_room_is_not():
    corridor, _, _ = _box_scan((0.0, 0.0, 0.3), 200.0, 1.25)
    c = scan_constraint(corridor)
    assert c.ratio < 0.02
    along = np.array([math.cos(-0.3), math.sin(-0.3)])      # corridor axis, base frame
    assert abs(float(np.dot(c.weak_direction, along))) > 0.99
    room, _, _ = _box_scan((0.5, 0.2, 0.3), 4.013, 3.021)
    assert scan_constraint(room).ratio > 0.3


def test_gaussian_dilation_equals_the_distance_field():
    img = np.zeros((60, 60), np.float32)
    img[10, 12] = img[40, 45] = img[30, 5] = 1.0
    out = gaussian_dilation(img, 2.0)
    iy, ix = np.mgrid[0:60, 0:60]
    d2 = np.min([(iy - a) ** 2 + (ix - b) ** 2 for a, b in ((10, 12), (40, 45), (30, 5))], axis=0)
    expect = np.exp(-0.5 * d2 / 4.0)
    near = d2 <= 36
    assert np.allclose(out[near], expect[near], atol=1e-6)


def test_correlative_match_recovers_a_large_offset():
    ref, _, _ = _box_scan((0.0, 0.0, 0.0), 4.013, 3.021, bumps=((1.0, 1.0, 0.3),))
    truth = (0.7, -0.45, 0.3)
    scan, _, _ = _box_scan(truth, 4.013, 3.021, bumps=((1.0, 1.0, 0.3),))
    field = LikelihoodField(ref, 0.05, 0.08)
    found = match(field, scan, (0.0, 0.0, 0.0), window_xy_m=1.0, window_yaw_rad=0.5)
    assert found.score > 0.8
    assert math.hypot(found.pose[0] - truth[0], found.pose[1] - truth[1]) < 0.06
    assert abs(found.pose[2] - truth[2]) < 0.03


def test_correlative_match_reports_a_close_runner_up_only_where_the_scan_fits_twice():
    """Pillars every 1.5 m along a corridor: the scan fits 1.5 m on as well as here."""
    pillars = tuple((1.5 * i, 0.9, 0.15) for i in range(-12, 13))
    # The map: scans along the corridor, so no wall behind a pillar is left unseen.
    ref = np.concatenate([_box_scan((x, 0.0, 0.0), 300.0, 1.25, bumps=pillars)[0] + (x, 0.0)
                          for x in np.arange(-4.0, 4.1, 0.25)])
    ref = ref[np.abs(ref[:, 0]) < 12.0]
    truth = (0.2, 0.05, 0.02)
    scan, _, _ = _box_scan(truth, 300.0, 1.25, bumps=pillars)
    scan = scan[np.hypot(*scan.T) < 8.0]
    field = LikelihoodField(ref, 0.05, 0.08, margin_m=2.5)
    found = match(field, scan, (0.0, 0.0, 0.0), window_xy_m=2.0, window_yaw_rad=0.1,
                  alternative_m=0.4)
    assert found.alternative is not None
    gap = found.score - found.alternative_score
    apart = (found.alternative[0] - found.pose[0], found.alternative[1] - found.pose[1])
    assert 0.0 <= gap < 0.04, gap                          # slam.py flags it as ambiguous
    assert abs(abs(apart[0]) - 1.5) < 0.2 and abs(apart[1]) < 0.1, apart
    # The same search in a room with one pillar: the runner-up is far behind.
    room, _, _ = _box_scan((0.0, 0.0, 0.0), 4.013, 3.021, bumps=((1.0, 1.0, 0.3),))
    seen, _, _ = _box_scan((0.4, -0.3, 0.2), 4.013, 3.021, bumps=((1.0, 1.0, 0.3),))
    alone = match(LikelihoodField(room, 0.05, 0.08), seen, (0.0, 0.0, 0.0), window_xy_m=1.0,
                  window_yaw_rad=0.4, alternative_m=0.4)
    assert math.hypot(alone.pose[0] - 0.4, alone.pose[1] + 0.3) < 0.06
    assert alone.score - alone.alternative_score > 0.2, (alone.score, alone.alternative_score)
    # Without the request nothing extra is computed.
    assert match(field, scan, (0.0, 0.0, 0.0), window_xy_m=0.5).alternative is None


def _drive(use_prior, fade=True, steps=60, step_m=0.25):
    """Drive along a long featureless corridor; return (estimated, true) final x."""
    cfg = RegistrationConfig(degenerate_ratio_low=0.02 if fade else 0.0,
                             degenerate_ratio_high=0.08 if fade else 0.0)
    reg = ScanRegistration(cfg)
    rng = np.random.default_rng(1)
    for k in range(steps + 1):
        pts, _, _ = _box_scan((k * step_m, 0.0, 0.0), 500.0, 1.25)
        pts = pts + rng.normal(0.0, 0.01, pts.shape)
        motion = (step_m * 1.01, 0.0, 0.0) if (use_prior and k) else None
        reg.register(pts[np.hypot(*pts.T) < 20.0], motion)
    return reg.pose[0], steps * step_m


def test_corridor_motion_comes_from_odometry_when_the_scan_cannot_see_it():
    est, truth = _drive(use_prior=True)
    assert est == pytest.approx(truth * 1.01, abs=0.05)     # odometry (1 % long) carries x
    blind, truth = _drive(use_prior=True, fade=False)       # pure ICP: pulled back
    assert abs(blind - truth) > abs(est - truth)


def test_registration_corrects_a_wrong_odometry_prior_in_a_room():
    reg = ScanRegistration(RegistrationConfig())
    true_pose = (0.0, 0.0, 0.0)
    step = (0.1, 0.03, 0.02)
    for k in range(30):
        if k:
            true_pose = se2.compose(true_pose, step)
        pts, _, _ = _box_scan(true_pose, 4.013, 3.021,
                              bumps=((1.5, 1.0, 0.3), (-2.0, -1.0, 0.2)))
        biased = (step[0] * 1.1, step[1], step[2] + 0.01) if k else None   # 10 %, 0.6° off
        reg.register(pts, biased)
    assert math.hypot(reg.pose[0] - true_pose[0], reg.pose[1] - true_pose[1]) < 0.05
    assert abs(se2.wrap_angle(reg.pose[2] - true_pose[2])) < 0.02


def test_point_to_line_converges_and_stays_put_where_nothing_constrains():
    room, _, _ = _box_scan((0.0, 0.0, 0.0), 4.013, 3.021, bumps=((1.0, 1.0, 0.3),))
    truth = (0.3, 0.2, 0.1)
    scan, _, _ = _box_scan(truth, 4.013, 3.021, bumps=((1.0, 1.0, 0.3),))
    idx, normals = scan_normals(scan)
    found = point_to_line(MapIndex(room), scan[idx], normals, (0.36, 0.15, 0.12), iterations=10)
    assert math.hypot(found.pose[0] - truth[0], found.pose[1] - truth[1]) < 0.01
    assert abs(found.pose[2] - truth[2]) < 0.003 and found.inlier_fraction > 0.9
    corridor, _, _ = _box_scan((0.0, 0.0, 0.0), 300.0, 1.25)
    near = corridor[np.hypot(*corridor.T) < 15.0]
    idx, normals = scan_normals(near)
    start = (0.4, 0.02, 0.0)                 # 0.4 m along the corridor: unobservable
    held = point_to_line(MapIndex(near), near[idx], normals, start, iterations=10)
    assert abs(held.pose[0] - 0.4) < 0.02 and abs(held.pose[1]) < 0.01

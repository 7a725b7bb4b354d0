"""Scans without odometry: a close call against the local map is settled by the last keyframe."""

import math

import numpy as np
from scipy.spatial import cKDTree

from aslam_common import se2
from aslam_slam.core.correlative import LikelihoodField, MatchResult, icp_inliers
from aslam_slam.core.slam import Slam, SlamConfig


def _room(rng):
    """Return wall points of an irregular room (a box with a few boxes inside)."""
    segs = [((-4, -3), (6, -3)), ((6, -3), (6, 3)), ((6, 3), (-4, 3)), ((-4, 3), (-4, -3)),
            ((1, -3), (1, -1.5)), ((3, 1.2), (4.5, 1.2)), ((-2, 0.5), (-2, 2))]
    pts = []
    for (x0, y0), (x1, y1) in segs:
        n = int(math.hypot(x1 - x0, y1 - y0) / 0.03)
        t = np.linspace(0.0, 1.0, n)
        pts.append(np.column_stack((x0 + t * (x1 - x0), y0 + t * (y1 - y0))))
    pts = np.concatenate(pts)
    return pts + rng.normal(0.0, 0.005, pts.shape)


def test_icp_inliers_recovers_a_small_offset_and_not_a_wrong_place():
    rng = np.random.default_rng(3)
    world = _room(rng)
    body = se2.transform_points(se2.inverse((0.5, 0.2, 0.1)), world)
    tree = cKDTree(world)
    near_fit, pose = icp_inliers(tree, world, body, (0.58, 0.15, 0.12), 0.1)
    far_fit, _ = icp_inliers(tree, world, body, (1.9, 0.2, 0.1), 0.1)
    assert near_fit > 0.95
    assert math.hypot(pose[0] - 0.5, pose[1] - 0.2) < 0.03
    assert far_fit < 0.7


def test_last_keyframe_overturns_a_wrong_local_map_winner():
    rng = np.random.default_rng(4)
    world = _room(rng)
    truth, wrong = (0.5, 0.2, 0.0), (1.4, 0.2, 0.0)
    # A local map that fits both places equally (the room seen twice, 0.9 m apart, as after
    # a drifted pass); the previous keyframe saw the room once, from the origin.
    local_map = np.concatenate((world, world + (0.9, 0.0)))
    field = LikelihoodField(local_map, 0.05, 0.08, margin_m=1.8)
    scan = se2.transform_points(se2.inverse(truth), world)
    found = MatchResult(wrong, 0.80, 0, alternative=truth, alternative_score=0.79)

    slam = Slam(SlamConfig())
    slam._kf_points = [world.astype(np.float32)]
    slam._kf_map_poses = np.zeros((1, 3))
    (best, _), (runner, _) = slam._rank_by_keyframes(scan, (0.0, 0.0, 0.0), field, found)
    assert math.hypot(best[0] - truth[0], best[1] - truth[1]) < 0.1
    assert runner is not None and math.hypot(runner[0] - wrong[0], runner[1] - wrong[1]) < 0.2
    assert slam.s2s_swaps == 1

    # A winner the keyframe agrees with about as well is kept (no swap below the margin).
    agree = MatchResult(truth, 0.80, 0, alternative=wrong, alternative_score=0.79)
    (best, _), _ = slam._rank_by_keyframes(scan, (0.0, 0.0, 0.0), field, agree)
    assert best == truth
    assert slam.s2s_swaps == 1


def test_scan_to_keyframe_search_is_off_with_an_odometry_prior():
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    ranges = np.full(360, 3.0)
    ranges[::7] = 2.0                 # not a circle: something for the match to hold on to
    searches = {}
    for use_odometry in (True, False):
        # Gate wide open (every coarse match qualifies): only the prior can keep it off.
        slam = Slam(SlamConfig(coarse_search='always', use_odometry=use_odometry,
                               s2s_gate_score=1.0))
        for k in range(5):
            slam.add_odometry(0.1 * k, (0.0, 0.0, 0.0))
            slam.process_scan(0.1 * k, ranges, angles)
        assert slam.scans_processed == 5
        searches[use_odometry] = slam.s2s_searches
    assert searches == {True: 0, False: 4}

"""Loop closures that fit two places are loose between them; the pass with odometry."""

import dataclasses

import numpy as np
import pytest

from aslam_common import se2
from aslam_slam.core.correlative import LikelihoodField
from aslam_slam.core.global_pass import GlobalPassConfig
from aslam_slam.core.loop_closure import LoopClosure, LoopClosureConfig, verify


def _corridor(length_m=14.0, posts_every_m=1.0):
    """Return two walls 2 m apart with a post every posts_every_m on each: repetitive."""
    x = np.arange(-length_m / 2, length_m / 2, 0.02)
    walls = [np.column_stack((x, np.full_like(x, y))) for y in (-1.0, 1.0)]
    posts = []
    for px in np.arange(-length_m / 2 + 0.5, length_m / 2, posts_every_m):
        t = np.linspace(0.0, 0.3, 16)
        posts += [np.column_stack((np.full_like(t, px), -1.0 + t)),
                  np.column_stack((np.full_like(t, px), 1.0 - t))]
    return np.concatenate(walls + posts)


def _room():
    """Return a closed 8 × 6 m room with a wall stub: one place fits."""
    t = np.linspace(0.0, 1.0, 200)
    return np.concatenate([np.column_stack((8 * t - 4, np.full(200, -3.0))),
                           np.column_stack((np.full(200, 4.0), 6 * t - 3)),
                           np.column_stack((8 * t - 4, np.full(200, 3.0))),
                           np.column_stack((np.full(200, -4.0), 6 * t - 3)),
                           np.column_stack((np.full(200, 1.0), 2 * t - 3))])


def _scan(submap, true, half_x_m):
    """Return the submap points within half_x_m (along x) of true, in its body frame."""
    near = submap[np.abs(submap[:, 0] - true[0]) <= half_x_m]
    return se2.transform_points(se2.inverse(true), near[::2])


def test_a_closure_that_fits_another_post_as_well_is_loose_along_the_corridor():
    submap = _corridor()
    field = LikelihoodField(submap, 0.05, 0.06, margin_m=2.5)
    true = (0.0, 0.0, 0.0)
    scan = _scan(submap, true, 2.0)          # a short view: posts 1 m apart, walls only
    guess = (0.6, 0.0, 0.0)                  # drift put it between two posts
    config = LoopClosureConfig()
    alias = []
    pose, _, inliers = verify(submap, field, scan, guess, 1.5, 0.1, config, ambiguity=alias)
    assert pose is not None and inliers > 0.9              # it fits (the inlier gate takes it)
    (dist, (ux, uy)), = alias
    assert dist > 0.85 and abs(dist - round(dist)) < 0.15 and abs(ux) > 0.95   # posts, along x
    lc = LoopClosure(0, 1, pose, 0.9, inliers, alias[0])
    info = lc.information(config)
    assert info[0, 0] < 0.01 * info[1, 1]                  # loose along the corridor ...
    assert info[1, 1] == pytest.approx(config.information[1, 1], rel=0.01)   # ... not across
    assert info[2, 2] == config.information[2, 2]
    # off, or a window too narrow to reach the next post: one place, the plain information
    for cfg, window, at in ((dataclasses.replace(config, ambiguity_m=0.0), 1.5, guess),
                            (config, 0.3, (0.1, 0.0, 0.0))):
        alias = []
        pose, _, _ = verify(submap, field, scan, at, window, 0.1, cfg, ambiguity=alias)
        assert pose is not None and alias == [None]
        assert np.array_equal(LoopClosure(0, 1, pose, 0.9, 1.0, None).information(cfg),
                              cfg.information)


def test_a_closure_that_fits_one_place_passes_the_ambiguity_gate():
    submap = _room()
    field = LikelihoodField(submap, 0.05, 0.06, margin_m=2.5)
    gated = LoopClosureConfig(ambiguity_m=0.4)
    true = (0.4, -0.3, 0.05)
    scan = se2.transform_points(se2.inverse(true), submap[::3])
    alias = []
    pose, _, inliers = verify(submap, field, scan, (0.0, 0.0, 0.0), 1.0, 0.15, gated,
                              ambiguity=alias)
    assert pose is not None and inliers > 0.9 and alias == [None]
    assert np.hypot(pose[0] - true[0], pose[1] - true[1]) < 0.03


def test_loop_ambiguity_settings_are_validated():
    with pytest.raises(ValueError, match='ambiguity_m'):
        LoopClosureConfig(ambiguity_m=-0.1).validate()
    with pytest.raises(ValueError, match='ambiguity_gap'):
        LoopClosureConfig(ambiguity_gap=-0.1).validate()


def test_the_pass_with_odometry_stops_at_its_own_kernel_width():
    config = GlobalPassConfig()
    assert config.for_run(False) is config
    odo = config.for_run(True)
    assert odo.phi_schedule == config.odometry_phi_schedule
    assert min(odo.phi_schedule) >= 1.0 > min(config.phi_schedule)
    with pytest.raises(ValueError, match='odometry_phi_schedule'):
        GlobalPassConfig(odometry_phi_schedule=()).validate()

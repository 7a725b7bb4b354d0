"""The SLAM core's speed changes leave every per-scan pose as it was.

Each speed change keeps its previous form selectable (refine.MapIndexReference with
refine.TREE_OPTIONS = {} is the KISS-ICP thinning and scipy's default k-d tree the refinement
built before); a short Intel stretch (with odometry, where the refinement and loop closure
run) and a simulated corridor drive (360° scans, the robot's 3 m refinement warm-up) give
the same poses both ways.
"""

import dataclasses

import numpy as np
import pytest

from aslam_slam.core import refine, registration
from aslam_slam.core.slam import Slam, SlamConfig
from aslam_slam.datasets import carmen


def poses(recording, config, n_scans):
    slam = Slam(config)
    out = []
    for kind, item in recording.events():
        if kind == 'odom':
            slam.add_odometry(item.stamp_s, item.pose, item.twist)
            continue
        result = slam.process_scan(item.stamp_s, item.ranges_m, item.angles_rad,
                                   recording.laser_mount)
        out.append(result.pose if result is not None else (np.nan,) * 3)
        if len(out) >= n_scans:
            break
    return np.array(out, float), slam


def both_ways(monkeypatch, recording, config, n_scans):
    new, slam_new = poses(recording, config, n_scans)
    monkeypatch.setattr(refine, 'TREE_OPTIONS', {})
    monkeypatch.setattr(registration, 'MapIndex', refine.MapIndexReference)
    old, slam_old = poses(recording, config, n_scans)
    return new, old, slam_new, slam_old


def assert_same(new, old):
    assert new.shape == old.shape
    assert np.array_equal(np.isnan(new), np.isnan(old))
    ok = ~np.isnan(old[:, 0])
    assert np.abs(new[ok, :2] - old[ok, :2]).max() < 1e-6
    assert np.abs(new[ok, 2] - old[ok, 2]).max() < 1e-6


def test_intel_poses_unchanged(monkeypatch):
    from aslam_testing import SHARED
    rec = carmen.read(SHARED / 'data' / 'logs' / 'intel-corrected.log.gz')
    config = SlamConfig(initial_pose=tuple(rec.reference[0, 1:]))
    new, old, slam_new, _ = both_ways(monkeypatch, rec, config, 300)
    assert_same(new, old)
    assert slam_new.keyframes > 10


def test_sim_sequence_poses_unchanged(monkeypatch):
    from aslam_sim.slam_recording import simulate
    rec = simulate('paper_corridor', route=((0.0, 0.0), (2.0, 0.4), (7.0, 0.4)), scan_hz=5.0,
                   n_beams=360)
    base = SlamConfig(initial_pose=tuple(rec.reference[0, 1:]))
    config = dataclasses.replace(base, registration=dataclasses.replace(
        base.registration, refine_warmup_m=3.0))
    calls = []
    real = registration.point_to_line
    monkeypatch.setattr(registration, 'point_to_line',
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    new, old, _, _ = both_ways(monkeypatch, rec, config, 200)
    assert_same(new, old)
    assert len(calls) > 20          # the refinement (the k-d tree) ran on many scans
    assert np.abs(np.diff(new[:, 0])).sum() > 3.0


@pytest.mark.parametrize('options', [{}, refine.TREE_OPTIONS])
def test_map_index_finds_the_nearest_point(options, monkeypatch):
    monkeypatch.setattr(refine, 'TREE_OPTIONS', options)
    rng = np.random.default_rng(0)
    index = refine.MapIndexReference(rng.uniform(0, 10, (3000, 2)))
    q = rng.uniform(0, 10, (500, 2))
    d, i = index.tree.query(q, distance_upper_bound=0.3)
    brute = np.hypot(*(q[:, None, :] - index.points[None, :, :]).transpose(2, 0, 1))
    near = brute.argmin(axis=1)
    hit = brute.min(axis=1) < 0.3
    assert np.array_equal(np.isfinite(d), hit)
    assert np.array_equal(i[hit], near[hit])

"""The coarse search's motion-sized window (coarse_window_motion, off by default).

MIT CSAIL scans alone: the small window finds the poses the full one finds, and a step
larger than the small window (scans dropped) is found by widening to the full window.
"""

import dataclasses

import numpy as np
import pytest

from aslam_slam.core.slam import Slam, SlamConfig, _on_border
from aslam_slam.datasets import carmen


@pytest.fixture(scope='module')
def scans():
    from aslam_testing import SHARED
    rec = carmen.read(SHARED / 'data' / 'logs' / 'mit-csail.clf')
    return [(s.stamp_s, s.ranges_m, s.angles_rad) for s in rec.scans[:120]], rec.laser_mount


def run(scans, mount, config, drop=()):
    slam = Slam(config)
    out = {}
    for n, (stamp, ranges, angles) in enumerate(scans):
        if n not in drop:
            out[n] = slam.process_scan(stamp, ranges, angles, mount).pose
    return out, slam


def test_default_is_the_fixed_window():
    assert SlamConfig().coarse_window_motion == 0.0
    slam = Slam(SlamConfig(use_odometry=False))
    assert slam._coarse_windows(None) == (1.3, 0.7)


def test_motion_sized_window_finds_the_full_windows_poses_and_widens_on_a_jump(scans):
    scans, mount = scans
    fixed = SlamConfig(use_odometry=False)
    small = dataclasses.replace(fixed, coarse_window_motion=1.5)
    drop = set(range(87, 95))          # a ~1.2 m step after scan 86: past the small window
    # (without the widening the poses after it are 2.2 m off)
    want, _ = run(scans, mount, fixed, drop)
    got, slam = run(scans, mount, small, drop)
    assert slam.coarse_widened >= 1                       # the jump was searched in full
    err = [np.hypot(got[n][0] - want[n][0], got[n][1] - want[n][1]) for n in want]
    assert max(err) < 0.05, max(err)
    step = np.hypot(*(np.array(got[95][:2]) - got[86][:2]))
    assert step > 1.0                                     # larger than the small window
    win_xy, win_yaw = slam._coarse_windows(None)
    assert 0.25 <= win_xy < 1.3 and 0.25 <= win_yaw <= 0.7


def test_border_of_the_searched_blocks():
    c = (1.0, 2.0, 0.5)
    assert not _on_border((1.1, 2.1, 0.5), c, 0.55, 0.3)      # blocks cover ± 0.6 m
    assert _on_border((1.45, 2.0, 0.5), c, 0.55, 0.3)
    assert _on_border((1.0, 2.0, 0.76), c, 0.55, 0.3)
    assert not _on_border((1.0, 2.0, 0.7), c, 0.55, 0.3)

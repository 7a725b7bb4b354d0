"""What the global pass does to be fast must not change what it finds."""

import math

import numpy as np

from aslam_common import se2
from aslam_slam.core.global_pass import GlobalPassConfig, _Submap, search, verify
from aslam_slam.core.pose_graph import PoseGraph


def _ring(n=40, loops=8, seed=0):
    """Return a ring of n keyframes with noisy odometry edges and a few true loop edges."""
    rng = np.random.default_rng(seed)
    true = [(10 * math.cos(2 * math.pi * k / n), 10 * math.sin(2 * math.pi * k / n),
             2 * math.pi * k / n + math.pi / 2) for k in range(n)]
    g = PoseGraph()
    est = [true[0]]
    for k in range(1, n):
        z = se2.relative(true[k - 1], true[k])
        z = (z[0] + rng.normal(0, 0.05), z[1] + rng.normal(0, 0.05), z[2] + rng.normal(0, 0.01))
        est.append(se2.compose(est[-1], z))
    for p in est:
        g.add_node(p)
    for k in range(1, n):
        g.add_edge(k - 1, k, se2.relative(est[k - 1], est[k]), np.diag([400.0, 400.0, 2500.0]))
    for k in rng.choice(np.arange(1, n // 2), loops, replace=False):
        g.add_edge(k, k + n // 2, se2.relative(true[k], true[k + n // 2]),
                   np.diag([400.0, 400.0, 2500.0]), loop=True, robust=True)
    return g


def test_the_symmetric_factorisation_takes_the_same_steps_as_lu():
    lu, sym = _ring(), _ring()
    for g in (lu, sym):
        g.dcs_phi = 1.0
    n_lu = lu.optimize(30)
    n_sym = sym.optimize(30, symmetric=True)
    assert n_lu == n_sym
    assert np.abs(lu.poses - sym.poses).max() < 1e-9
    assert lu.chi2() < _ring().chi2()          # and it did optimise


def test_a_submap_builds_its_icp_map_only_when_asked_and_verifies_the_same():
    rng = np.random.default_rng(4)
    walls = np.concatenate([np.column_stack((np.linspace(-5, 5, 200), np.full(200, y)))
                            for y in (-2.0, 2.0)] + [rng.uniform(-4, 4, (40, 2))])
    poses = np.array([(0.2 * k, 0.0, 0.0) for k in range(11)])
    points = [se2.transform_points(se2.inverse(tuple(p)), walls).astype(np.float32)
              for p in poses]
    config = GlobalPassConfig(submap_keyframes=2)
    lazy = _Submap(poses, points, 5, config, 2.0)
    assert lazy._voxels is None and lazy._tree is None
    eager = _Submap(poses, points, 5, config, 2.0)
    eager.voxels, eager.tree                     # noqa: B018 (built up front)
    scan = se2.transform_points(se2.inverse((1.3, 0.1, 0.05)), walls)
    guess = (0.2, 0.0, 0.0)                      # keyframe 6's estimate, in 5's frame
    a = verify(lazy, scan, guess, 1.0, 0.2, config)
    b = verify(eager, scan, guess, 1.0, 0.2, config)
    assert a is not None and a == b
    assert lazy._voxels is not None              # built for the ICP


def test_search_gives_the_same_closures_whatever_the_padded_levels_kept(monkeypatch):
    from aslam_slam.core import global_pass
    rng = np.random.default_rng(7)
    room = np.concatenate([np.column_stack((np.linspace(-6, 6, 240), np.full(240, y)))
                           for y in (-3.0, 3.0)]
                          + [np.column_stack((np.full(120, x), np.linspace(-3, 3, 120)))
                             for x in (-6.0, 6.0)] + [rng.uniform(-5, 5, (60, 2))])
    true = np.array([(4 * math.cos(a), 2 * math.sin(a), a + math.pi / 2)
                     for a in np.linspace(0, 4 * math.pi, 48, endpoint=False)])
    est = true + rng.normal(0, [0.3, 0.3, 0.02], true.shape)
    scans = [se2.transform_points(se2.inverse(tuple(p)), room).astype(np.float32)
             for p in true]
    travel = np.arange(len(true), dtype=float) * 0.5
    config = GlobalPassConfig(every=4, max_candidates=3, window_xy_m=2.0)
    found = {}
    for kept in (1, 16):
        monkeypatch.setattr(global_pass, 'PADDED_KEPT', kept)
        found[kept] = search(est, scans, travel, config, config.search_radius_m,
                             config.window_xy_m, config.window_yaw_rad)
    assert len(found[16]) >= 5
    assert found[1] == found[16]


def test_an_offline_run_with_the_pass_skips_the_grid_rebuild_before_it():
    """The pass rebuilds the grid at its poses: the rebuild before it was thrown away."""
    from aslam_slam import pipeline
    from aslam_slam.core.slam import Slam, SlamConfig
    from aslam_slam.datasets import carmen
    from aslam_testing import SHARED
    rec = carmen.read(SHARED / 'data' / 'logs' / 'intel-corrected.log.gz').subset(0, 200)
    rebuilds, seen = [], []
    original = Slam.rebuild_grid

    def counting(self):
        rebuilds.append(self.global_closures)
        original(self)

    Slam.rebuild_grid = counting
    try:
        run = pipeline.run(rec, SlamConfig(), use_odometry=False,
                           after_scans=lambda slam: seen.append(slam._grid_current()))
    finally:
        Slam.rebuild_grid = original
    # online closures had moved keyframes: the old final rebuild before the pass would run
    assert run.finalize is not None and seen == [False]
    assert run.real_time_factor < run.real_time_factor_scans     # it counts the pass
    grid = run.slam.grid().to_ros_values(trinary=False).copy()
    run.slam.rebuild_grid()
    assert np.array_equal(grid, run.slam.grid().to_ros_values(trinary=False))
    assert rebuilds == [run.slam.global_closures]      # one rebuild: the pass's own

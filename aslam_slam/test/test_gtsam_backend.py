"""GTSAM as a back end: it agrees with the project's optimiser; both robust kernels hold."""

import numpy as np
import pytest

from aslam_common import se2
from aslam_slam.core.global_pass import GlobalPassConfig, optimize_robust
from aslam_slam.core.pose_graph import PoseGraph

gtsam_backend = pytest.importorskip('aslam_slam.core.gtsam_backend')
pytest.importorskip('gtsam')

ODO_SIGMA = np.array([0.05, 0.05, 0.01])
LOOP_INFO = np.diag(1.0 / np.array([0.05, 0.05, 0.02]) ** 2)


def _block_walk(n, rng):
    """Return n poses of a walk on a 1 m grid inside a 6 m × 6 m block (it revisits often)."""
    truth = [(0.0, 0.0, 0.0)]
    for _ in range(n - 1):
        steps = [se2.compose(se2.compose(truth[-1], (0.0, 0.0, t)), (1.0, 0.0, 0.0))
                 for t in rng.permutation((0.0, 0.0, np.pi / 2, -np.pi / 2))]
        truth.append(next(q for q in steps if max(abs(q[0]), abs(q[1])) <= 3.0))
    return np.array(truth)


def _graph(n=120, false_loops=0, seed=0):
    """Return (graph at the odometry poses, truth, indices of the false loop edges)."""
    rng = np.random.default_rng(seed)
    truth = _block_walk(n, rng)
    g = PoseGraph()
    odo = [tuple(truth[0])]
    edges = []
    for k in range(1, n):
        z = np.array(se2.relative(tuple(truth[k - 1]), tuple(truth[k]))) + rng.normal(0, ODO_SIGMA)
        odo.append(se2.compose(odo[-1], tuple(z)))
        edges.append((k - 1, k, z, np.diag(1.0 / ODO_SIGMA ** 2), False))
    for j in range(15, n):
        near = np.flatnonzero(np.hypot(*(truth[:j - 10, :2] - truth[j, :2]).T) < 0.5)
        if len(near):
            i = int(near[0])
            z = np.array(se2.relative(tuple(truth[i]), tuple(truth[j])))
            edges.append((i, j, z + rng.normal(0, [0.02, 0.02, 0.01]), LOOP_INFO, True))
    false = []
    for _ in range(false_loops):
        i, j = sorted(int(v) for v in rng.choice(n, 2, replace=False))
        false.append(len(edges))
        edges.append((i, j, np.array((rng.uniform(-3, 3), rng.uniform(-3, 3),
                                      rng.uniform(-np.pi, np.pi))), LOOP_INFO, True))
    for p in odo:
        g.add_node(p)
    for i, j, z, info, loop in edges:
        g.add_edge(i, j, z, info, loop=loop, robust=loop)
    return g, truth, false


def _error(poses, truth):
    """Return the RMS position error (m) and the largest heading error (rad)."""
    d = poses - truth
    return (float(np.sqrt(np.mean(d[:, 0] ** 2 + d[:, 1] ** 2))),
            float(np.abs(se2.wrap_angle(d[:, 2])).max()))


def test_gtsam_and_the_project_agree_on_a_clean_graph():
    g, truth, _ = _graph()
    assert g.loop_count >= 10
    start = g.poses.copy()
    lm = gtsam_backend.optimize_lm(g, 'none')
    isam = gtsam_backend.optimize_isam2(g, 'none')
    np.testing.assert_array_equal(g.poses, start)           # GTSAM leaves the graph alone
    g.optimize(50, tolerance=1e-10, symmetric=True)
    assert _error(start, truth)[0] > 0.3                    # there was drift to remove
    for poses in (lm, isam):
        d = poses - g.poses
        assert np.abs(d[:, :2]).max() < 1e-3
        assert np.abs(se2.wrap_angle(d[:, 2])).max() < 1e-3
    assert _error(g.poses, truth)[0] < 0.15


@pytest.mark.parametrize('optimise', ['aslam dcs', 'gtsam dcs', 'gtsam cauchy', 'isam2 dcs'])
def test_robust_kernels_reject_injected_false_closures(optimise):
    g, truth, false = _graph(false_loops=8, seed=0)     # 8 false among 83 loop edges
    initial = g.poses.copy()
    plain = PoseGraph()
    for p in initial:
        plain.add_node(p)
    for e in g.edges:
        plain.add_edge(e.i, e.j, e.z, e.information, e.loop)
    plain.optimize(30, symmetric=True)
    assert _error(plain.poses, truth)[0] > 1.0              # least squares is pulled apart
    if optimise == 'aslam dcs':
        poses = optimize_robust(g, GlobalPassConfig()).poses
    elif optimise == 'gtsam dcs':
        poses = gtsam_backend.optimize_lm_schedule(g, GlobalPassConfig().phi_schedule)
    elif optimise == 'gtsam cauchy':
        poses = gtsam_backend.optimize_lm(g, 'cauchy', 1.0)
    else:
        poses = gtsam_backend.optimize_isam2(g, 'dcs', 1.0, initial=initial)
    xy, yaw = _error(poses, truth)
    assert xy < 0.3 and yaw < 0.1, (xy, yaw)                # clean least squares: 0.10 m
    check = PoseGraph()
    for p in poses:
        check.add_node(p)
    for e in g.edges:
        check.add_edge(e.i, e.j, e.z, e.information, e.loop)
    assert np.all(check.edge_chi2()[false] > 100.0)        # every false closure left out


def test_unknown_kernel_is_refused():
    with pytest.raises(ValueError, match='unknown kernel'):
        gtsam_backend.robust_model(np.eye(3), 'tukey-ish', 1.0)

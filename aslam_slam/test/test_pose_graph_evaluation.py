"""Pose graph optimisation and trajectory evaluation (alignment, ATE, TUM, revisits)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_common import se2
from aslam_slam import evaluation
from aslam_slam.core.pose_graph import PoseGraph

INFO = np.diag([400.0, 400.0, 2500.0])


def _square(laps=1, side=10):
    true = [(0.0, 0.0, 0.0)]
    for k in range(4 * side * laps):
        turn = math.pi / 2 if k % side == side - 1 else 0.0
        true.append(se2.compose(true[-1], (1.0, 0.0, turn)))
    return true


def _odometry(true, seed=0, sigma=(0.03, 0.03, 0.01)):
    rng = np.random.default_rng(seed)
    est = [true[0]]
    for a, b in zip(true[:-1], true[1:]):
        z = se2.relative(a, b)
        est.append(se2.compose(est[-1], tuple(np.add(z, rng.normal(0.0, sigma)))))
    return est


def test_jacobians_match_finite_differences():
    g = PoseGraph()
    for p in ((0.3, -0.2, 0.4), (1.5, 0.7, -0.9)):
        g.add_node(p)
    g.add_edge(0, 1, (1.0, 0.5, -1.0), INFO)
    _, _, err, a, b, _, _ = g._linearise(g.poses)
    eps = 1e-6
    for node, jac in ((0, a), (1, b)):
        for d in range(3):
            moved = g.poses.copy()
            moved[node, d] += eps
            num = (g._linearise(moved)[2][0] - err[0]) / eps
            assert np.allclose(num, jac[0][:, d], atol=1e-5)


def test_a_loop_closure_removes_the_drift_of_a_square():
    true = _square()
    est = _odometry(true)
    g = PoseGraph()
    for p in est:
        g.add_node(p)
    for k in range(1, len(est)):
        g.add_edge(k - 1, k, se2.relative(est[k - 1], est[k]), INFO)
    t = np.array(true)
    drift = np.hypot(*(g.poses[:, :2] - t[:, :2]).T).max()
    g.add_edge(0, len(est) - 1, se2.relative(true[0], true[-1]), INFO, loop=True)
    assert g.optimize() >= 1
    fixed = np.hypot(*(g.poses[:, :2] - t[:, :2]).T).max()
    assert drift > 0.5 and fixed < drift / 3
    assert g.poses[0] == pytest.approx(est[0], abs=1e-6)       # first node is fixed
    assert g.loop_count == 1


def test_an_inconsistent_loop_edge_is_pruned():
    true = _square(laps=2)
    est = _odometry(true, seed=2, sigma=(0.01, 0.01, 0.002))
    g = PoseGraph()
    for p in est:
        g.add_node(p)
    for k in range(1, len(est)):
        g.add_edge(k - 1, k, se2.relative(est[k - 1], est[k]), INFO)
    n = 40
    for i in range(0, n, 5):                                   # second lap sees the first
        g.add_edge(i, i + n, se2.relative(true[i], true[i + n]), INFO, loop=True)
    g.add_edge(10, 30 + n, (3.0, 2.0, 1.0), INFO, loop=True)   # a wrong closure
    g.optimize()
    removed = g.prune_loops(max_chi2=50.0)
    assert [(e.i, e.j) for e in removed] == [(10, 30 + n)]
    t = np.array(true)
    assert np.hypot(*(g.poses[:, :2] - t[:, :2]).T).max() < 0.3


@settings(max_examples=40, deadline=None)
@given(st.floats(-20, 20), st.floats(-20, 20), st.floats(-math.pi, math.pi))
def test_alignment_recovers_a_rigid_motion(x, y, yaw):
    rng = np.random.default_rng(0)
    ref = rng.uniform(-10, 10, (30, 2))
    inv = se2.inverse((x, y, yaw))
    est = se2.transform_points(inv, ref)                      # est = T⁻¹ ref
    tf = evaluation.align_se2(est, ref)
    assert tf[0] == pytest.approx(x, abs=1e-6) and tf[1] == pytest.approx(y, abs=1e-6)
    assert abs(float(se2.wrap_angle(tf[2] - yaw))) < 1e-6


def test_ate_is_zero_for_a_moved_copy_and_reports_drift(tmp_path):
    t = np.arange(50) * 0.1
    ref = np.column_stack((t, np.cos(t), np.sin(t), t))
    moved = ref.copy()
    moved[:, 1:3] = se2.transform_points((3.0, -1.0, 0.5), ref[:, 1:3])
    moved[:, 3] += 0.5
    assert evaluation.ate(moved, ref)['rmse_m'] < 1e-9
    assert evaluation.ate(moved, ref, align=False)['rmse_m'] > 1.0
    bent = ref.copy()
    bent[25:, 1] += 0.2
    res = evaluation.ate(bent, ref)
    assert 0.05 < res['rmse_m'] < 0.2 and res['pairs'] == 50
    path = tmp_path / 'trajectory.tum'
    evaluation.write_tum(path, moved)
    first = path.read_text().splitlines()[0].split()
    assert len(first) == 8 and float(first[3]) == 0.0        # t x y z qx qy qz qw
    back = evaluation.read_tum(path)
    assert np.allclose(back[:, :3], moved[:, :3], atol=1e-6)
    assert np.allclose(se2.wrap_angle(back[:, 3] - moved[:, 3]), 0.0, atol=1e-6)
    with pytest.raises(ValueError):
        evaluation.ate(ref + [100.0, 0, 0, 0], ref)            # no common stamps


def test_revisit_consistency_exposes_a_broken_loop():
    """A room scanned on two passes: consistent poses agree, a 0.5 m break does not."""
    a = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    walls = np.column_stack((4.0 * np.cos(a), 2.5 * np.sin(a)))
    poses, scans = [], []
    for k in range(120):
        p = (0.02 * (k % 60), 0.0, 0.0)
        poses.append(p)
        scans.append(se2.transform_points(se2.inverse(p), walls))
    good = evaluation.revisit_consistency(poses, scans, min_gap_scans=50)
    broken_poses = [(x + 0.5, y, th + 0.05) if k >= 60 else (x, y, th)
                    for k, (x, y, th) in enumerate(poses)]
    broken = evaluation.revisit_consistency(broken_poses, scans, min_gap_scans=50, radius_m=1.0)
    assert good['pairs'] > 10 and broken['pairs'] > 10
    assert good['median_m'] < 0.05 and good['inlier_fraction'] > 0.9
    assert broken['median_m'] > 0.2 and broken['inlier_fraction'] < 0.6


def test_drifted_odometry_is_reproducible_and_drifts():
    true = np.array(_square())
    a = evaluation.drifted_odometry(true, seed=4)
    b = evaluation.drifted_odometry(true, seed=4)
    assert np.array_equal(a, b)
    assert np.hypot(*(a[-1, :2] - true[-1, :2])) > 0.3

"""The drift model (issue 21): seeded, exact at zero noise, its statistics, metres on Intel."""

import math

import numpy as np
import pytest

from aslam_common import se2
from aslam_slam import evaluation
from aslam_slam.datasets import carmen, drift


def _square_path(steps=400, step_m=0.5):
    """Return a path of straight runs and turns (x, y, yaw), like scan poses."""
    poses = [(0.0, 0.0, 0.0)]
    for k in range(steps):
        turn = math.radians(30.0) if k % 20 == 19 else 0.0
        poses.append(se2.compose(poses[-1], (step_m, 0.05 * step_m, turn)))
    return np.array(poses)


def _steps(poses):
    return np.array([se2.relative(tuple(a), tuple(b)) for a, b in zip(poses[:-1], poses[1:])])


def test_same_seed_same_odometry_other_seed_other():
    path = _square_path()
    a = drift.drift(path, seed=1)
    assert np.array_equal(a, drift.drift(path, seed=1))
    b = drift.drift(path, seed=2)
    assert np.abs(a - b).max() > 0.1
    assert np.array_equal(a[0], path[0])           # re-integrated from the first pose


def test_zero_noise_is_the_identity():
    path = _square_path()
    out = drift.drift(path, seed=3, model=drift.NONE)
    np.testing.assert_allclose(out[:, :2], path[:, :2], atol=1e-9)
    np.testing.assert_allclose(se2.wrap_angle(out[:, 2] - path[:, 2]), 0.0, atol=1e-9)


def test_statistics_over_many_steps_match_the_model():
    n, step = 20000, 0.8
    path = np.column_stack((np.arange(n + 1) * step, np.zeros(n + 1), np.zeros(n + 1)))
    true = _steps(path)
    got = _steps(drift.drift(path, seed=7))
    m = drift.DriftModel()
    fwd = got[:, 0] / true[:, 0] - 1.0
    assert abs(fwd.mean()) < 4 * m.forward_scale_sigma / math.sqrt(n)
    assert fwd.std() == pytest.approx(m.forward_scale_sigma, rel=0.03)
    # a straight path has no lateral component: what is left is the slip, N(0, 0.01)·d
    slip = got[:, 1] / step
    assert slip.std() == pytest.approx(m.lateral_slip_sigma, rel=0.03)
    yaw = got[:, 2] - true[:, 2]
    assert yaw.mean() == pytest.approx(m.yaw_bias_rad_per_m * step, abs=4 * m.yaw_sigma_rad
                                       / math.sqrt(n))
    assert yaw.std() == pytest.approx(m.yaw_sigma_rad, rel=0.03)


def test_lateral_scale_applies_to_sideways_steps():
    n = 20000
    path = np.column_stack((np.zeros(n + 1), np.arange(n + 1) * 0.5, np.zeros(n + 1)))
    model = drift.DriftModel(0.0, 0.02, 0.0, 0.0, 0.0)
    got = _steps(drift.drift(path, seed=5, model=model))
    assert (got[:, 1] / 0.5 - 1.0).std() == pytest.approx(0.02, rel=0.03)
    np.testing.assert_allclose(got[:, 0], 0.0, atol=1e-9)


def test_odometry_alone_on_intel_is_metres_off():
    from aslam_testing import SHARED
    rec = carmen.read(SHARED / 'data' / 'logs' / 'intel-corrected.log.gz')
    ref = rec.reference
    for seed in drift.SEEDS:
        odo = drift.drifted_recording(rec, seed)
        traj = np.array([(o.stamp_s, *o.pose) for o in odo.odometry])
        ate = evaluation.ate(traj, ref)['rmse_m']
        assert 1.0 < ate < 50.0, (seed, ate)


def test_recording_without_reference_is_refused():
    from aslam_slam.datasets.recording import Recording
    with pytest.raises(ValueError, match='no reference'):
        drift.drifted_recording(Recording('x', []), 1)

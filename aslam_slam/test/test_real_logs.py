"""SLAM on real LiDAR logs and in simulation, against references, odometry and itself.

Subsets of the logs keep this quick; bench/bench_slam.py runs the full logs for the figures.
"""

import dataclasses

import numpy as np
import pytest

from aslam_slam import evaluation, pipeline
from aslam_slam.core.registration import RegistrationConfig
from aslam_slam.core.slam import SlamConfig
from aslam_slam.datasets import breezy, carmen
from aslam_slam.datasets.recording import OdometrySample


@pytest.fixture(scope='module')
def logs():
    from aslam_testing import SHARED
    return SHARED / 'data' / 'logs'


@pytest.fixture(scope='module')
def intel(logs):
    return carmen.read(logs / 'intel-corrected.log.gz')


def _odometry_at(recording, stamps):
    t = np.array([o.stamp_s for o in recording.odometry])
    poses = np.array([o.pose for o in recording.odometry])
    idx = np.clip(np.searchsorted(t, stamps), 0, len(t) - 1)
    return poses[idx]


def test_intel_from_scans_alone(intel):
    """Intel's poses are GMapping-corrected: a reference for a run without odometry.

    The first half of the log has ambiguous corridor matches (a close runner-up ~0.5–1 m
    away); one kept as a stiff edge would cost decimetres here.
    """
    sub = intel.subset(0, 450)
    run = pipeline.run(sub, SlamConfig(), use_odometry=False)
    slam = run.slam
    assert not slam.config.use_odometry and slam.loop_closures > 100
    assert slam.ambiguous_matches >= 5 and slam.local_map_rebuilds > 50
    ate = evaluation.ate(slam.trajectory(), sub.reference)
    assert ate['rmse_m'] < 0.15, ate         # measured 0.099 on this subset (full log: bench)


def test_intel_with_drifted_odometry(intel):
    ref = intel.reference
    drift = evaluation.drifted_odometry(ref[:, 1:], seed=1)
    rec = dataclasses.replace(intel, odometry=[OdometrySample(t, tuple(p))
                                               for t, p in zip(ref[:, 0], drift)])
    sub = rec.subset(0, 300)
    run = pipeline.run(sub, SlamConfig())
    slam_ate = evaluation.ate(run.slam.trajectory(), sub.reference)['rmse_m']
    odom_ate = evaluation.ate(np.column_stack((ref[:300, 0], drift[:300])),
                              sub.reference)['rmse_m']
    assert odom_ate > 2.0                    # the drift is real
    assert slam_ate < 0.12, slam_ate         # measured 0.076


def test_mit_csail_loops_close_where_odometry_breaks_them(logs):
    rec = carmen.read(logs / 'mit-csail.clf').subset(0, 1000)
    run = pipeline.run(rec, SlamConfig())
    slam = run.slam
    traj = slam.trajectory()
    odo = np.array([o.pose for o in rec.odometry])
    # sane: about the odometry's path length, no jumps the odometry does not have
    assert 0.9 < evaluation.path_length(traj[:, 1:3]) / evaluation.path_length(odo[:, :2]) < 1.15
    steps = np.hypot(*np.diff(traj[:, 1:3], axis=0).T)
    odo_steps = np.hypot(*np.diff(odo[:, :2], axis=0).T)
    assert steps.max() < odo_steps.max() + 0.3
    assert slam.loop_closures > 10
    points = slam.keyframe_points()
    mine = evaluation.revisit_consistency(slam.keyframe_poses(), points, min_gap_scans=30,
                                          radius_m=2.0)
    raw = evaluation.revisit_consistency(_odometry_at(rec, slam.keyframe_stamps()), points,
                                         min_gap_scans=30, radius_m=2.0)
    assert mine['pairs'] >= 4 and raw['pairs'] >= 4
    assert mine['median_m'] < 0.1 and mine['inlier_fraction'] > 0.5, mine
    assert raw['median_m'] > 2 * mine['median_m'], raw      # odometry: walls doubled


def test_breezyslam_exp1_with_its_wheel_ticks(logs):
    rec = breezy.read(logs / 'exp1.dat')
    run = pipeline.run(rec, SlamConfig(range_max_m=6.0, no_return_clear_m=0.0))
    traj = run.slam.trajectory()
    odo = np.array([o.pose for o in rec.odometry])
    ratio = evaluation.path_length(traj[:, 1:3]) / evaluation.path_length(odo[:, :2])
    assert 0.95 < ratio < 1.2, ratio
    assert run.slam.keyframes > 50
    own = evaluation.revisit_consistency(run.slam.keyframe_poses(), run.slam.keyframe_points(),
                                         min_gap_scans=20)
    assert own['pairs'] >= 1 and own['median_m'] < 0.1, own
    grid = run.slam.grid()
    assert grid.width * grid.resolution < 30.0 and grid.height * grid.resolution < 30.0


def test_sim_corridor_with_wheel_slip():
    """The paper's site in aslam_sim: 30 m down the corridor, LoRa-rate odometry, slip."""
    from aslam_sim.slam_recording import odometry_in_world, simulate
    rec = simulate('paper_corridor')
    assert rec.notes['collisions'] == 0 and rec.notes['distance_m'] > 30.0
    run = pipeline.run(rec, SlamConfig(initial_pose=rec.notes['start_pose']))
    traj = run.slam.trajectory()
    err = np.hypot(*(traj[:, 1:3] - rec.reference[:, 1:3]).T)
    odo = odometry_in_world(rec)
    i, j = evaluation.associate(rec.reference[:, 0], odo[:, 0], 0.005)
    odo_err = np.hypot(*(odo[j, 1:3] - rec.reference[i, 1:3]).T)
    assert odo_err[-1] > 0.5                              # uncorrected: slip drift
    assert err[-1] < 0.10 and np.sqrt(np.mean(err ** 2)) < 0.06, (err[-1], err.max())


def test_noise_free_corridor_drive_has_no_heading_bias():
    """Exact scans and exact odometry must give the exact path, not a steady yaw offset.

    Point-to-point ICP against the sparse map of the first scans used to turn the pose by
    0.009 rad in the first 2 m and keep it (0.22 m off after 30 m): the warm-up polish the
    robot's config turns on for its 360° scanner.
    """
    from aslam_sim.slam_recording import simulate
    rec = simulate('paper_corridor', noise_std_m=0.0, slip_noise=0.0, slip_bias=0.0)
    config = SlamConfig(initial_pose=rec.notes['start_pose'],
                        registration=RegistrationConfig(refine_warmup_m=3.0))
    run = pipeline.run(rec, config)
    traj = run.slam.trajectory()
    dyaw = np.angle(np.exp(1j * (traj[:, 3] - rec.reference[:, 3])))
    err = np.hypot(*(traj[:, 1:3] - rec.reference[:, 1:3]).T)
    assert np.median(np.abs(dyaw)) < 0.001, np.median(dyaw)
    assert err[-1] < 0.02 and err.max() < 0.03, (err[-1], err.max())


def test_featureless_corridor_keeps_the_odometry_distance():
    """KISS-ICP alone sees 30 m of a plain corridor as ~10 m; the odometry prior fixes it."""
    from aslam_sim.slam_recording import STRAIGHT_ROUTE, featureless_corridor, simulate
    rec = simulate(featureless_corridor(), STRAIGHT_ROUTE, range_max_m=12.0)
    run = pipeline.run(rec, SlamConfig(range_max_m=12.0))
    end = run.slam.trajectory()[-1]
    truth = rec.reference[-1]
    assert truth[1] > 29.5
    assert abs(end[1] - truth[1]) < 0.3 and abs(end[2] - truth[2]) < 0.1, (end, truth)
    kiss, _ = evaluation.plain_kiss_icp(rec, 12.0)
    assert kiss[-1, 0] < 0.6 * truth[1]                # plain KISS-ICP: pulled back

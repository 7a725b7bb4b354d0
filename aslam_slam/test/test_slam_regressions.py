"""Regressions of the SLAM core seen in the end-to-end demo, reproduced offline in aslam_sim."""

import numpy as np

from aslam_slam import pipeline
from aslam_slam.core.slam import Slam, SlamConfig


def _feed_with_late_odometry(rec, hold_from_s, hold_to_s):
    """Feed rec to a Slam, odometry stamped in [hold_from_s, hold_to_s) arriving only then.

    As in the loaded demo: the scan backlog starved the /odom callback, so scans were
    processed without usable odometry (stale), and the held samples came in a burst.
    """
    slam = Slam(SlamConfig(initial_pose=rec.notes['start_pose']))
    held = []
    for kind, item in rec.events():
        if kind == 'odom':
            if hold_from_s <= item.stamp_s < hold_to_s:
                held.append(item)
            else:
                slam.add_odometry(item.stamp_s, item.pose, item.twist)
            continue
        if held and item.stamp_s >= hold_to_s:
            for o in held:
                slam.add_odometry(o.stamp_s, o.pose, o.twist)
            held = []
        slam.process_scan(item.stamp_s, item.ranges_m, item.angles_rad, rec.laser_mount)
    return slam


def test_odometry_resuming_after_a_stale_gap_does_not_jump_along_the_corridor():
    """Demo paper_corridor: after ~10 s of stale /odom the pose jumped +3.4 m along x.

    The scans without odometry moved the registration on their own; the first scan with
    odometry again took the whole gap's odometry as its motion prior (the odometry of the
    last scan that had some), so it predicted metres ahead and ICP locked on there.
    """
    from aslam_sim.slam_recording import simulate
    rec = simulate('paper_corridor', ((14.0, 0.8), (20.0, 0.8), (22.0, 1.4)), speed_mps=0.3,
                   scan_hz=5.0, odom_hz=1.0)
    assert rec.notes['collisions'] == 0
    t0 = rec.scans[0].stamp_s
    slam = _feed_with_late_odometry(rec, t0 + 6.0, t0 + 16.0)
    traj = slam.trajectory()
    err = np.hypot(*(traj[:, 1:3] - rec.reference[:, 1:3]).T)
    assert err.max() < 0.25, (err.max(), traj[np.argmax(err)], rec.reference[np.argmax(err)])


def test_a_sample_with_a_wrong_twist_does_not_make_the_pose_jump_back():
    """Demo small_rooms under load: one /odom sample's twist ~4x too high, pose jumped 1.3 m.

    The scans past that sample got priors extrapolated at that twist, which ICP rejected
    scan by scan (the room constrains every direction). The next sample put the odometry
    ~0.9 m behind the extrapolation, and the prior starting from the extrapolated value
    took all of it back in one scan: a jump ICP could not undo. The pose is right, so the
    prior must start from the odometry as known now when the two are that far apart.
    Here the twist is 6x too high (the demo's was at the start of a drive, from rest; at
    cruise speed ICP undid 3.5x): the old prior start gave 1.1–1.6 m of error.
    """
    from dataclasses import replace

    from aslam_sim.slam_recording import simulate
    rec = simulate('small_rooms', ((0.6, 0.6), (2.6, 1.1), (4.6, 1.7)), speed_mps=0.35,
                   scan_hz=5.0, odom_hz=1.0)
    assert rec.notes['collisions'] == 0
    moving = [i for i, o in enumerate(rec.odometry) if np.hypot(*o.twist[:2]) > 0.1]
    bad = moving[0]
    odometry = list(rec.odometry)
    odometry[bad] = replace(odometry[bad], twist=tuple(6.0 * v for v in odometry[bad].twist))
    run = pipeline.run(replace(rec, odometry=odometry), SlamConfig(),
                       initial_pose=rec.notes['start_pose'], finalize=False)
    traj = run.slam.trajectory()
    err = np.hypot(*(traj[:, 1:3] - rec.reference[:, 1:3]).T)
    assert err.max() < 0.2, (err.max(), traj[np.argmax(err)], rec.reference[np.argmax(err)])

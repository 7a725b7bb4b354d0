"""Regressions of the SLAM core seen in the end-to-end demo, reproduced offline in aslam_sim."""

import numpy as np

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

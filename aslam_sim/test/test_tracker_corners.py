"""The on-board path tracker does not cut sharp corners (pure pursuit cut them by ~0.12 m)."""

import math

import numpy as np
import pytest

from aslam_sim.base_firmware.tracker import PathTracker, TrackerConfig
from aslam_sim.robot import RobotLimits, integrate_pose


def drive(points, config, dt=0.01, limit_s=60.0, start=(0.0, 0.0, 0.0)):
    """Return (max distance [m] of the robot from the polyline, time [s] to finish)."""
    acc = RobotLimits().max_lin_acc_mps2 * dt
    pose, v = start, np.zeros(3)
    tracker = PathTracker(points, 0.25, config, pose)
    pts = np.asarray(points, float)
    worst, t = 0.0, 0.0
    while not tracker.done and t < limit_s:
        v = v + np.clip(np.array(tracker.command(pose)) - v, -acc, acc)
        pose = integrate_pose(pose, *v, dt)
        t += dt
        p = np.array(pose[:2])
        ab = pts[1:] - pts[:-1]
        s = np.clip(((p - pts[:-1]) * ab).sum(axis=1) / (ab * ab).sum(axis=1), 0.0, 1.0)
        worst = max(worst, float(np.hypot(*(pts[:-1] + s[:, None] * ab - p).T).min()))
    return worst, t if tracker.done else math.inf


def test_l_shaped_path_is_tracked_within_a_few_cm():
    path = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (2.0, 1.5)]
    worst, t = drive(path, TrackerConfig())
    assert worst < 0.04 and t < 15.0
    cutting, _ = drive(path, TrackerConfig(corner_angle_rad=math.pi))   # no corner handling
    assert cutting > 0.08


def test_very_gentle_bends_and_straight_lines_unchanged():
    straight = drive([(0.0, 0.0), (2.0, 0.0)], TrackerConfig())
    assert straight[0] < 1e-6 and straight[1] < 10.0
    gentle = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.05), (3.0, 0.08)]     # 2.9 and 1.1 deg turns
    assert drive(gentle, TrackerConfig()) == drive(gentle, TrackerConfig(corner_angle_rad=3.0))


@pytest.mark.parametrize('turn_deg', [5, 10, 20, 35, 60])
def test_a_bend_of_any_angle_is_cut_by_less_than_2_5_cm_at_little_cost_in_time(turn_deg):
    """A 20 degree bend was cut by 4.9 cm (look-ahead stopped only at turns over 20 degrees)."""
    th = math.radians(turn_deg)
    path = [(0.0, 0.0), (1.0, 0.0), (1.0 + math.cos(th), math.sin(th))]
    worst, t = drive(path, TrackerConfig())
    old, t_old = drive(path, TrackerConfig(corner_angle_rad=0.35))
    assert worst < 0.025 and t <= t_old + 0.1
    if 10 <= turn_deg <= 20:
        assert old > 0.024                  # what the 0.35 rad threshold let pure pursuit do


def test_a_path_that_starts_behind_the_robot_is_joined_not_stalled_on():
    """Re-planned while driving, a path starts where the robot was ~1 s earlier (LoRa).

    The robot is already past the first waypoint, and here on the corner after it: the
    tracker waited for the first waypoint forever (standing still: the base reported a
    stall and the goal was given up), or turned back to it.
    """
    path = [(0.0, 0.0), (0.18, 0.0), (0.43, 0.23), (0.58, 0.53), (0.66, 0.71)]
    worst, t = drive(path, TrackerConfig(), start=(0.18, 0.0, 0.0))
    assert t < 10.0 and worst < 0.05
    worst, t = drive(path, TrackerConfig(), start=(0.22, 0.03, 0.0))   # off it, past the corner
    assert t < 10.0

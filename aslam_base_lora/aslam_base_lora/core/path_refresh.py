"""Keep a map-frame path where the planner put it while SLAM corrects the odometry drift.

The base follows its path in its own odometry frame; the host moved the path from map to
odom with the map->odom of the moment it was sent. While the robot drives, wheel slip makes
the odometry drift and SLAM corrects map->odom, so the path the base follows slides away
from the planned one: in the simulator, with mecanum slip, 0.1–0.15 m within a few metres,
enough to touch a wall past the planner's 0.04 m margin. ``drift_m`` says how far the
path just ahead of the robot (``points_ahead``: the next few metres, where an error makes
it touch something before the next refresh could fix it) has moved in odom since the path
was sent; past a threshold the driver sends the rest again, moved with the current
map->odom. Far waypoints are left out of the measure: a heading correction of 0.0025 rad
moves a waypoint 20 m ahead by 5 cm, and re-sending for that each time wastes air time.
"""

import math

import numpy as np


def to_odom(points_map, map_odom):
    """Return (N, 2) odom-frame points of map-frame points, map_odom = odom's pose in map."""
    pts = np.asarray(points_map, dtype=float).reshape(-1, 2)
    x, y, th = map_odom
    c, s = math.cos(th), math.sin(th)
    d = pts - (x, y)
    return np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))


def drift_m(points_map, sent_map_odom, now_map_odom):
    """Return how far (max, m) the points moved in odom between the two map->odom poses."""
    pts = np.asarray(points_map, dtype=float).reshape(-1, 2)
    if not len(pts):
        return 0.0
    moved = to_odom(pts, now_map_odom) - to_odom(pts, sent_map_odom)
    return float(np.hypot(moved[:, 0], moved[:, 1]).max())


def points_ahead(robot_xy, waypoints, horizon_m, step_m=0.25):
    """Return (N, 2) points every step_m along robot -> waypoints..., up to horizon_m.

    The last point is where the horizon (or the path) ends.
    """
    pts = np.vstack((np.asarray(robot_xy, float).reshape(1, 2),
                     np.asarray(waypoints, float).reshape(-1, 2)))
    cum = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))))
    end = min(float(horizon_m), float(cum[-1]))
    along = np.append(np.arange(0.0, end, step_m), end)
    return np.column_stack((np.interp(along, cum, pts[:, 0]), np.interp(along, cum, pts[:, 1])))


def mean_pose(samples):
    """Return the mean (x, y, yaw) of [(t, (x, y, yaw)), ...] (circular mean for yaw).

    map->odom from SLAM jitters by a few centimetres from scan to scan (the odometry at the
    scan stamp is interpolated or extrapolated from ~1 Hz telemetry), while the drift it
    corrects grows slowly: the refresh acts on the mean of the last seconds, not on jitter.
    """
    poses = np.array([p for _, p in samples], dtype=float).reshape(-1, 3)
    yaw = math.atan2(float(np.sin(poses[:, 2]).mean()), float(np.cos(poses[:, 2]).mean()))
    return float(poses[:, 0].mean()), float(poses[:, 1].mean()), yaw

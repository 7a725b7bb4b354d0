"""map→odom without tf2: from SLAM's corrected pose and the wheel odometry at the same time.

T_map_odom = T_map_base · T_odom_base⁻¹, with T_odom_base interpolated at the stamp of the
SLAM pose from the buffered /odom messages (LoRa telemetry arrives at ~1–2 Hz, SLAM poses per
scan). Used to send the base its path in the odom frame, so the base never needs /tf.
"""

from collections import deque
import math

import numpy as np


def compose(a, b):
    """Return the SE(2) pose a ⊕ b, poses as (x, y, yaw)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], _wrap(a[2] + b[2]))


def inverse(a):
    """Return the SE(2) inverse of a = (x, y, yaw)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


def _wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def transform_points(pose, xy):
    """Return points (N, 2) moved by pose (x, y, yaw)."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack([pose[0] + c * xy[:, 0] - s * xy[:, 1],
                            pose[1] + s * xy[:, 0] + c * xy[:, 1]])


class MapOdomEstimator:
    """Keep recent odometry; turn each SLAM pose into the current map→odom transform."""

    def __init__(self, max_age_s=5.0, max_samples=200):
        self.max_age_s = max_age_s
        self.odom = deque(maxlen=max_samples)        # (t, x, y, yaw), increasing t
        self.map_to_odom = None
        self.stamp = None

    def add_odom(self, t, pose):
        if self.odom and t <= self.odom[-1][0]:
            if t < self.odom[-1][0]:
                self.odom.clear()                   # time went back (sim restart): start over
            else:
                return
        self.odom.append((float(t), *map(float, pose)))

    def odom_at(self, t):
        """Return the odometry pose interpolated at t, or None outside the buffered range."""
        if not self.odom:
            return None
        first, last = self.odom[0], self.odom[-1]
        if t < first[0] - 1e-9 or t > last[0] + self.max_age_s:
            return None
        if t >= last[0]:
            return last[1:]                         # held: the base reports about once a second
        for a, b in zip(self.odom, list(self.odom)[1:]):
            if a[0] <= t <= b[0]:
                f = (t - a[0]) / (b[0] - a[0]) if b[0] > a[0] else 0.0
                yaw = a[3] + f * _wrap(b[3] - a[3])
                return (a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]), _wrap(yaw))
        return None

    def add_slam_pose(self, t, pose):
        """Update map→odom from SLAM's pose of base_link in map at time t; return it or None."""
        odom = self.odom_at(t)
        if odom is None:
            return None
        self.map_to_odom = compose(tuple(map(float, pose)), inverse(odom))
        self.stamp = float(t)
        return self.map_to_odom

    def set_map_to_odom(self, t, transform):
        """Take map→odom straight from /tf when it is available."""
        self.map_to_odom = tuple(map(float, transform))
        self.stamp = float(t)

    def map_to_odom_points(self, xy):
        """Return map-frame points (N, 2) in the odom frame, or None without an estimate."""
        if self.map_to_odom is None:
            return None
        return transform_points(inverse(self.map_to_odom), xy)


def truncate_polyline(xy, max_length_m):
    """Return the first max_length_m of a polyline (N, 2), ending on an interpolated point."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    if max_length_m <= 0 or len(xy) < 2:
        return xy
    seg = np.hypot(*np.diff(xy, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= max_length_m:
        return xy
    k = int(np.searchsorted(cum, max_length_m))          # cum[k-1] < max <= cum[k]
    f = (max_length_m - cum[k - 1]) / seg[k - 1] if seg[k - 1] > 0 else 0.0
    end = xy[k - 1] + f * (xy[k] - xy[k - 1])
    return np.vstack([xy[:k], end])

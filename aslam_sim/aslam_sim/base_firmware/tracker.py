"""Holonomic pure-pursuit path tracking as the base runs it on board, in its odometry frame.

The base chases a look-ahead point on the path, translating towards it in its body frame
(mecanum: no need to turn first) while holding the heading it had when the path started.
Speed ramps down near the last waypoint so the robot stops on it. The look-ahead point never
passes a corner (turn > corner_angle_rad) before the robot is within corner_radius_m of it,
and the robot slows down for it: pure pursuit would otherwise cut the corner by up to half
the look-ahead, which is where planned paths pass closest to walls (doors, wall ends). A
corner is any turn over 4 degrees (0.07 rad). With corners only above 20 degrees, a 20 degree
bend was cut by 4.9 cm, which in a 0.60 m entrance takes a 0.50 m robot onto the wall end; a
bend under 4 degrees is cut by about 1 cm at most.
"""

from dataclasses import dataclass
import math

import numpy as np


def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class TrackerConfig:
    lookahead_m: float = 0.25
    goal_tolerance_m: float = 0.05
    waypoint_radius_m: float = 0.15
    max_speed_mps: float = 0.4
    max_wz_radps: float = 1.0
    decel_mps2: float = 0.5
    heading_gain: float = 1.5
    corner_angle_rad: float = 0.07
    corner_radius_m: float = 0.05
    corner_speed_mps: float = 0.08


class PathTracker:
    """Follow a polyline of (x, y) waypoints; ``command(pose)`` -> body twist and progress."""

    def __init__(self, waypoints_xy, speed_mps, config, start_pose):
        self.points = np.asarray(waypoints_xy, dtype=float).reshape(-1, 2)
        self.cfg = config
        self.speed_mps = min(speed_mps, config.max_speed_mps)
        self.heading_rad = start_pose[2]
        self.index = 0              # next waypoint to reach
        self.done = False
        self.corner = np.zeros(len(self.points), bool)    # sharp turn at this waypoint
        if len(self.points) > 2:
            d_in = self.points[1:-1] - self.points[:-2]
            d_out = self.points[2:] - self.points[1:-1]
            turn = np.arctan2(d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0],
                              (d_in * d_out).sum(axis=1))
            self.corner[1:-1] = np.abs(turn) > config.corner_angle_rad

    def remaining_m(self, pose):
        """Distance left along the path from pose [m] (to the next waypoint, then the rest)."""
        p = np.array(pose[:2])
        rest = self.points[self.index:]
        if not len(rest):
            return 0.0
        along = np.sum(np.hypot(*np.diff(rest, axis=0).T)) if len(rest) > 1 else 0.0
        return float(np.hypot(*(rest[0] - p)) + along)

    def _advance(self, p):
        last = len(self.points) - 1
        while self.index < last:
            a = self.points[self.index]
            radius = self.cfg.corner_radius_m if self.corner[self.index] else \
                self.cfg.waypoint_radius_m
            near = np.hypot(*(p - a)) < radius
            # beyond the waypoint along the segment that leads to it (corner already cut); the
            # first one along the segment leaving it: a path planned from where the robot was
            # before the path got to it starts behind the robot, which must not turn back
            if self.index > 0:
                passed = np.dot(p - a, a - self.points[self.index - 1]) > 0.0
            else:
                passed = np.dot(p - a, self.points[1] - a) > 0.0
            if not (near or passed):
                break
            self.index += 1

    def _lookahead(self, p):
        """Point at lookahead distance along the path from the next waypoint onwards."""
        for j in range(self.index, len(self.points)):
            if np.hypot(*(self.points[j] - p)) >= self.cfg.lookahead_m or self.corner[j]:
                if j == self.index or self.corner[j]:
                    return self.points[j]
                a, b = self.points[j - 1], self.points[j]
                return self._circle_hit(p, a, b)
        return self.points[-1]

    def _circle_hit(self, p, a, b):
        d, f = b - a, a - p
        aa, bb = np.dot(d, d), 2 * np.dot(f, d)
        cc = np.dot(f, f) - self.cfg.lookahead_m ** 2
        disc = bb * bb - 4 * aa * cc
        if aa <= 0 or disc < 0:
            return b
        t = (-bb + math.sqrt(disc)) / (2 * aa)
        return a + min(max(t, 0.0), 1.0) * d

    def command(self, pose):
        """Return (vx, vy, wz) in the body frame for the odometry pose (x, y, yaw)."""
        x, y, yaw = pose
        p = np.array([x, y])
        goal = self.points[-1]
        if np.hypot(*(goal - p)) <= self.cfg.goal_tolerance_m and (
                self.index >= len(self.points) - 1):
            self.index = len(self.points) - 1
            self.done = True
            return 0.0, 0.0, 0.0
        self._advance(p)
        target = self._lookahead(p)
        delta = target - p
        dist = float(np.hypot(*delta))
        if dist < 1e-9:
            return 0.0, 0.0, 0.0
        to_goal = self.remaining_m(pose)
        speed = min(self.speed_mps, math.sqrt(2.0 * self.cfg.decel_mps2 * to_goal) + 0.02)
        if self.corner[self.index]:
            to_corner = float(np.hypot(*(self.points[self.index] - p)))
            speed = min(speed, math.sqrt(2.0 * self.cfg.decel_mps2 * to_corner)
                        + self.cfg.corner_speed_mps)
        c, s = math.cos(yaw), math.sin(yaw)
        wx, wy = delta / dist * speed
        wz = self.cfg.heading_gain * _wrap(self.heading_rad - yaw)
        wz = max(-self.cfg.max_wz_radps, min(self.cfg.max_wz_radps, wz))
        return c * wx + s * wy, -s * wx + c * wy, wz

"""Wheel odometry: integrate encoder angles through mecanum forward kinematics on SE(2)."""

import math

import numpy as np

from .kinematics import body_velocity


def wrap_angle(angle_rad):
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def integrate_twist(pose, twist, dt_s):
    """Exact SE(2) update of pose (x, y, yaw) by a constant body twist (vx, vy, wz) over dt_s.

    The body moves on a circular arc when wz != 0; integrating the arc (not an Euler step)
    keeps long telemetry gaps from bending the estimate.
    """
    x, y, yaw = pose
    vx, vy, wz = twist
    dtheta = wz * dt_s
    if abs(dtheta) < 1e-9:
        a, b = 1.0 - dtheta * dtheta / 6.0, dtheta / 2.0
    else:
        a, b = math.sin(dtheta) / dtheta, (1.0 - math.cos(dtheta)) / dtheta
    dx_body = (a * vx - b * vy) * dt_s
    dy_body = (b * vx + a * vy) * dt_s
    c, s = math.cos(yaw), math.sin(yaw)
    return (x + c * dx_body - s * dy_body, y + s * dx_body + c * dy_body,
            wrap_angle(yaw + dtheta))


def interpolate_pose(history, t_s, max_gap_s=2.0):
    """Pose at t_s from a time-sorted [(t_s, (x, y, yaw)), ...], or None if not bracketed.

    Linear in x, y and (shortest-way) yaw between the two samples around t_s; samples more
    than max_gap_s apart are not trusted.
    """
    for (t0, p0), (t1, p1) in zip(history, list(history)[1:]):
        if t0 <= t_s <= t1:
            if t1 - t0 > max_gap_s:
                return None
            a = 0.0 if t1 == t0 else (t_s - t0) / (t1 - t0)
            dyaw = wrap_angle(p1[2] - p0[2])
            return (p0[0] + a * (p1[0] - p0[0]), p0[1] + a * (p1[1] - p0[1]),
                    wrap_angle(p0[2] + a * dyaw))
    if history and abs(history[-1][0] - t_s) < 1e-6:
        return history[-1][1]
    return None


class WheelOdometry:
    """Dead reckoning from cumulative wheel encoder angles (FL, FR, RR, RL) [rad].

    ``update`` takes the encoder readings and their time; the wheel speeds are the angle
    differences over the interval, so wheel slip shows up as drift, as on real hardware.
    """

    def __init__(self, geometry, pose=(0.0, 0.0, 0.0)):
        self.geometry = geometry
        self.pose = tuple(float(v) for v in pose)
        self.twist = (0.0, 0.0, 0.0)
        self.wheel_radps = np.zeros(4)
        self.distance_m = 0.0
        self._last_angles = None
        self._last_t = None

    @property
    def last_update_s(self):
        """Time of the last encoder reading [s] (None before the first)."""
        return self._last_t

    def reset(self, pose=(0.0, 0.0, 0.0)):
        self.pose = tuple(float(v) for v in pose)
        self.twist = (0.0, 0.0, 0.0)
        self.distance_m = 0.0

    def update(self, wheel_angles_rad, t_s):
        """Integrate encoder angles read at t_s; return the new pose (x, y, yaw)."""
        angles = np.asarray(wheel_angles_rad, dtype=float)
        if self._last_angles is None:
            self._last_angles, self._last_t = angles.copy(), float(t_s)
            return self.pose
        dt = float(t_s) - self._last_t
        if dt <= 0.0:
            return self.pose
        delta = angles - self._last_angles
        self._last_angles, self._last_t = angles.copy(), float(t_s)
        # The displacement over the interval is exact for constant wheel speeds.
        dx, dy, dth = body_velocity(delta, self.geometry)
        self.pose = integrate_twist(self.pose, (dx, dy, dth), 1.0)
        self.twist = (dx / dt, dy / dt, dth / dt)
        self.wheel_radps = delta / dt
        self.distance_m += math.hypot(dx, dy)
        return self.pose

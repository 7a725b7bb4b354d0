"""Mecanum kinematics, paper eq. (1) inverse and eq. (2) forward, in ros2_controllers' conventions.

Wheel order is mecanum_drive_controller's ``WheelIndex``: FL=0, FR=1, RR=2, RL=3 (clockwise
from front-left). Positive wheel speed rolls the robot forward; rollers in the usual 45-degree
"X" arrangement. ``l`` and ``b`` are the half wheelbase and half track [m] (the distances from
the centre to the wheel contact points along x and y); ros2_controllers' parameter
``sum_of_robot_center_projection_on_X_Y_axis`` is ``l + b``. Body velocities are REP 103
(x forward, y left, wz counter-clockwise) at the kinematic centre.

    w_FL = (vx - vy - (l+b) wz) / r        vx = r/4      ( w_FL + w_FR + w_RR + w_RL)
    w_FR = (vx + vy + (l+b) wz) / r        vy = r/4      (-w_FL + w_FR - w_RR + w_RL)
    w_RR = (vx - vy + (l+b) wz) / r        wz = r/(4(l+b)) (-w_FL + w_FR + w_RR - w_RL)
    w_RL = (vx + vy - (l+b) wz) / r

The forward map is the pseudo-inverse of the inverse map (its columns are orthogonal), so a
wheel-speed vector with a "fighting" component (slip, one wheel stalled) is projected onto the
nearest rigid body motion.
"""

from dataclasses import dataclass

import numpy as np

FL, FR, RR, RL = 0, 1, 2, 3
WHEEL_NAMES = ('front_left', 'front_right', 'rear_right', 'rear_left')


@dataclass(frozen=True)
class MecanumGeometry:
    """Wheel radius r and half-dimensions l (along x) and b (along y), all in metres."""

    wheel_radius_m: float = 0.05
    l_m: float = 0.2
    b_m: float = 0.15

    def __post_init__(self):
        for name in ('wheel_radius_m', 'l_m', 'b_m'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')

    @property
    def lever_m(self):
        """Return l + b, the lever arm of a wheel about the centre for yaw [m]."""
        return self.l_m + self.b_m

    def inverse_matrix(self):
        """4x3 matrix J with wheel_speeds = J @ (vx, vy, wz) [rad/s per m/s, rad/s]."""
        L = self.lever_m
        return np.array([[1.0, -1.0, -L],
                         [1.0, 1.0, L],
                         [1.0, -1.0, L],
                         [1.0, 1.0, -L]]) / self.wheel_radius_m


def wheel_speeds(vx_mps, vy_mps, wz_radps, geometry):
    """Paper eq. (1): wheel angular speeds (FL, FR, RR, RL) [rad/s] from a body twist."""
    r, L = geometry.wheel_radius_m, geometry.lever_m
    return np.array([(vx_mps - vy_mps - L * wz_radps) / r,
                     (vx_mps + vy_mps + L * wz_radps) / r,
                     (vx_mps - vy_mps + L * wz_radps) / r,
                     (vx_mps + vy_mps - L * wz_radps) / r])


def body_velocity(wheel_radps, geometry):
    """Paper eq. (2): body twist (vx, vy, wz) from wheel speeds (FL, FR, RR, RL) [rad/s]."""
    w_fl, w_fr, w_rr, w_rl = (float(v) for v in wheel_radps)
    r, L = geometry.wheel_radius_m, geometry.lever_m
    vx = r / 4.0 * (w_fl + w_fr + w_rr + w_rl)
    vy = r / 4.0 * (-w_fl + w_fr - w_rr + w_rl)
    wz = r / (4.0 * L) * (-w_fl + w_fr + w_rr - w_rl)
    return vx, vy, wz


def limit_twist(vx_mps, vy_mps, wz_radps, geometry, max_vx_mps, max_vy_mps, max_wz_radps,
                max_wheel_radps=None):
    """Scale a twist uniformly so every axis and every wheel stays within its limit.

    Uniform scaling keeps the direction of motion, which matters for a holonomic base:
    clipping each axis separately would bend the path.
    """
    scale = 1.0
    for value, limit in ((vx_mps, max_vx_mps), (vy_mps, max_vy_mps), (wz_radps, max_wz_radps)):
        if limit is not None and abs(value) > limit:
            scale = min(scale, limit / abs(value))
    if max_wheel_radps is not None:
        peak = float(np.max(np.abs(wheel_speeds(vx_mps, vy_mps, wz_radps, geometry))))
        if peak > max_wheel_radps:
            scale = min(scale, max_wheel_radps / peak)
    return vx_mps * scale, vy_mps * scale, wz_radps * scale

"""Holonomic (mecanum) robot body: limits, seeded wheel slip, encoders, disc collisions.

Wheel order and signs follow ros2_controllers' mecanum_drive_controller (FL, FR, RR, RL;
reference/ros2_conventions.md §4.3) with L = lx + ly:

    w_FL = (vx - vy - L wz) / r      w_FR = (vx + vy + L wz) / r
    w_RR = (vx - vy + L wz) / r      w_RL = (vx + vy - L wz) / r

The encoders (``wheel_angles_rad``) measure the commanded wheel motion; the body really moves
by those wheel speeds times (1 + bias + noise) per wheel, so odometry integrated from the
encoders drifts from ``true_pose`` like a real mecanum base on a slippery floor.

Walking people (discs passed to ``step``) stop the body like a wall when its own motion takes
it into one: that counts in ``collisions`` (and ``people_collisions``). A person walking into
the robot is not the robot's fault: such contacts count in ``people_contacts`` only.
"""

from dataclasses import dataclass
import math

import numpy as np

from aslam_common.params import check_fields, param

CONTACT_MARGIN_M = 0.02   # a contact ends once the body is this far clear of every wall


@dataclass
class RobotLimits:
    """Body speed and acceleration limits (the sim node's max_* parameters)."""

    max_vx_mps: float = param(0.5, 'body x speed limit', unit='m/s', gt=0.0)
    max_vy_mps: float = param(0.5, 'body y speed limit', unit='m/s', gt=0.0)
    max_wz_radps: float = param(1.5, 'yaw rate limit', unit='rad/s', gt=0.0)
    max_lin_acc_mps2: float = param(1.0, 'linear acceleration limit', unit='m/s^2', gt=0.0)
    max_ang_acc_radps2: float = param(3.0, 'angular acceleration limit', unit='rad/s^2', gt=0.0)

    def validate(self):
        """Raise ParameterError unless every limit is in range (> 0)."""
        check_fields(self)


@dataclass
class WheelGeometry:
    """Mecanum wheel radius r and half-dimensions l, b (the sim node's wheel_* parameters)."""

    radius_m: float = param(0.05, 'mecanum wheel radius r', unit='m', gt=0.0)
    lx_m: float = param(0.2, 'half wheelbase l: centre to axle along x', unit='m', gt=0.0)
    ly_m: float = param(0.2, 'half track b: centre to wheel along y', unit='m', gt=0.0)

    @property
    def sum_lx_ly_m(self):
        return self.lx_m + self.ly_m

    def validate(self):
        """Raise ParameterError unless every dimension is > 0."""
        check_fields(self)


@dataclass
class SlipModel:
    """Wheel slip (the sim node's slip_* parameters)."""

    noise_std: float = param(0.02, "multiplicative white noise on each wheel's true speed",
                             unit='fraction', low=0.0)
    bias_std: float = param(0.01, 'per-wheel constant scale error std, drawn once from the seed',
                            unit='fraction', low=0.0)


def wheel_speeds(vx, vy, wz, geometry):
    """Return wheel angular speeds (rad/s) FL, FR, RR, RL for a body twist (inverse kinematics)."""
    return np.array(_wheel_speeds_f(vx, vy, wz, geometry))


def body_twist(w, geometry):
    """Return the body twist (vx, vy, wz) from wheel speeds FL, FR, RR, RL (forward kinematics)."""
    return tuple(float(v) for v in _body_twist_f(w, geometry))


def _wheel_speeds_f(vx, vy, wz, geometry):
    """Return wheel_speeds as a list of floats (the 100 Hz loop's form, no array)."""
    r, L = geometry.radius_m, geometry.lx_m + geometry.ly_m
    return [(vx - vy - L * wz) / r, (vx + vy + L * wz) / r,
            (vx - vy + L * wz) / r, (vx + vy - L * wz) / r]


def _body_twist_f(w, geometry):
    """Return body_twist's (vx, vy, wz) for wheel speeds in any sequence (no float cast)."""
    r, L = geometry.radius_m, geometry.lx_m + geometry.ly_m
    fl, fr, rr, rl = w
    return (r / 4.0 * (fl + rl + rr + fr), r / 4.0 * (-fl + rl - rr + fr),
            r / (4.0 * L) * (-fl - rl + rr + fr))


def integrate_pose(pose, vx, vy, wz, dt_s):
    """Advance a pose by a body-frame twist over dt (midpoint heading, exact for small dt)."""
    x, y, th = pose
    mid = th + 0.5 * wz * dt_s
    c, s = math.cos(mid), math.sin(mid)
    x += (c * vx - s * vy) * dt_s
    y += (s * vx + c * vy) * dt_s
    th = math.atan2(math.sin(th + wz * dt_s), math.cos(th + wz * dt_s))
    return (float(x), float(y), float(th))


def _body_twist_between(a, b, dt_s):
    """Return the body-frame twist (vx, vy, wz) that moves pose a to pose b in dt_s."""
    dth = math.atan2(math.sin(b[2] - a[2]), math.cos(b[2] - a[2]))
    mid = a[2] + 0.5 * dth
    c, s = math.cos(mid), math.sin(mid)
    dx, dy = b[0] - a[0], b[1] - a[1]
    return ((c * dx + s * dy) / dt_s, (-s * dx + c * dy) / dt_s, dth / dt_s)


def _ramp(current, target, max_delta):
    return current + max(-max_delta, min(max_delta, target - current))


class RobotBody:
    """A disc-footprint holonomic base moving in a World; not thread-safe (Simulation locks)."""

    def __init__(self, world, start_pose=None, radius_m=0.25, limits=None, geometry=None,
                 slip=None, seed=0):
        if not radius_m > 0:
            raise ValueError(f'radius_m must be > 0, got {radius_m}')
        self.world = world
        self.radius_m = float(radius_m)
        self.limits = limits or RobotLimits()
        self.geometry = geometry or WheelGeometry()
        self.slip = slip or SlipModel()
        for name in ('max_vx_mps', 'max_vy_mps', 'max_wz_radps', 'max_lin_acc_mps2',
                     'max_ang_acc_radps2'):
            if not getattr(self.limits, name) > 0:
                raise ValueError(f'limits.{name} must be > 0')
        if not (self.geometry.radius_m > 0 and self.geometry.sum_lx_ly_m > 0):
            raise ValueError('wheel radius and lx + ly must be > 0')
        if self.slip.noise_std < 0 or self.slip.bias_std < 0:
            raise ValueError('slip noise_std and bias_std must be >= 0')
        self._rng = np.random.default_rng(seed)
        self._bias = self._rng.normal(0.0, self.slip.bias_std, 4)
        self._bias_f = self._bias.tolist()
        pose = world.start_pose if start_pose is None else start_pose
        self.true_pose = tuple(float(v) for v in pose)
        self.start_pose = self.true_pose
        self.odom_pose = (0.0, 0.0, 0.0)         # odometry frame starts at the start pose
        self.wheel_angles_rad = np.zeros(4)
        self.commanded_velocity = (0.0, 0.0, 0.0)  # after the acceleration ramp
        self.body_velocity = (0.0, 0.0, 0.0)       # true twist, slip included
        self.target_velocity = (0.0, 0.0, 0.0)     # set by set_body_velocity, clipped
        self.collisions = 0
        self.stopped_by_collision = False
        self.people_collisions = 0    # contacts the robot's motion made (also in collisions)
        self.people_contacts = 0      # persons who walked into the robot (not in collisions)
        self._person_contact = set()  # disc indices in contact now
        self.distance_travelled_m = 0.0
        self.start_collision_free = world.is_free_disc(self.true_pose[0], self.true_pose[1],
                                                       self.radius_m)

    def _slide(self, new_pose):
        """Return new_pose without the part of the move into the wall touched, or None.

        None when the move does not push into the nearest wall (another one blocks it: a
        corner) or the slide still touches a wall.
        """
        x0, y0 = self.true_pose[:2]
        normal = self.world.contact_normal(x0, y0, self.radius_m + CONTACT_MARGIN_M)
        if normal is None:
            return None
        dx, dy = new_pose[0] - x0, new_pose[1] - y0
        inward = dx * normal[0] + dy * normal[1]
        if inward >= 0.0:
            return None
        x, y = x0 + dx - inward * normal[0], y0 + dy - inward * normal[1]
        if (x, y) == (x0, y0) or not self.world.is_free_disc(x, y, self.radius_m):
            return None
        return (float(x), float(y), new_pose[2])

    def set_body_velocity(self, vx, vy, wz):
        """Set the wanted body-frame twist (m/s, m/s, rad/s), clipped to the limits."""
        lim = self.limits
        self.target_velocity = (
            float(np.clip(vx, -lim.max_vx_mps, lim.max_vx_mps)),
            float(np.clip(vy, -lim.max_vy_mps, lim.max_vy_mps)),
            float(np.clip(wz, -lim.max_wz_radps, lim.max_wz_radps)))

    def step(self, dt_s, discs=None):
        """Advance dt_s: ramp towards the target twist, move unless that collides.

        discs: optional (N, 3) x, y, radius of people, in the same order every step (the
        index is the person); None behaves exactly as a world without people.
        """
        if discs is None:
            self._move(dt_s, None)
            return
        # a few persons: plain floats beat numpy's per-call overhead at 100 Hz
        discs = discs.tolist() if isinstance(discs, np.ndarray) else [list(d) for d in discs]
        self._move(dt_s, discs)
        self._update_person_contacts(discs)

    def _into_person(self, new_pose, discs):
        """Return True (and count new collisions) if new_pose moves the body into a person."""
        (nx, ny), (ox, oy) = new_pose[:2], self.true_pose[:2]
        hit = False
        for i, (px, py, pr) in enumerate(discs):
            d_new = math.hypot(px - nx, py - ny)
            if d_new < self.radius_m + pr and d_new < math.hypot(px - ox, py - oy):
                hit = True
                if i not in self._person_contact:      # count each contact event once
                    self._person_contact.add(i)
                    self.collisions += 1
                    self.people_collisions += 1
        return hit

    def _update_person_contacts(self, discs):
        """Count persons newly touching the body; end contacts once CONTACT_MARGIN_M clear."""
        x, y = self.true_pose[:2]
        for i, (px, py, pr) in enumerate(discs):
            d = math.hypot(px - x, py - y)
            if d < self.radius_m + pr:
                if i not in self._person_contact:
                    self._person_contact.add(i)
                    self.people_contacts += 1
            elif i in self._person_contact and d >= self.radius_m + pr + CONTACT_MARGIN_M:
                self._person_contact.discard(i)
        for i in [i for i in self._person_contact if i >= len(discs)]:
            self._person_contact.discard(i)

    def _move(self, dt_s, discs):
        lim = self.limits
        cvx, cvy, cwz = self.commanded_velocity
        tvx, tvy, twz = self.target_velocity
        cvx = _ramp(cvx, tvx, lim.max_lin_acc_mps2 * dt_s)
        cvy = _ramp(cvy, tvy, lim.max_lin_acc_mps2 * dt_s)
        cwz = _ramp(cwz, twz, lim.max_ang_acc_radps2 * dt_s)
        self.commanded_velocity = (cvx, cvy, cwz)
        geo = self.geometry
        w_cmd = _wheel_speeds_f(cvx, cvy, cwz, geo)
        if not any(w != 0.0 for w in w_cmd):
            self.body_velocity = (0.0, 0.0, 0.0)
            return
        if self.slip.noise_std:
            noise = self._rng.normal(0.0, self.slip.noise_std, 4).tolist()
            w_true = [w * (1.0 + b + n) for w, b, n in zip(w_cmd, self._bias_f, noise)]
        else:
            w_true = [w * (1.0 + b + 0.0) for w, b in zip(w_cmd, self._bias_f)]
        vx, vy, wz = _body_twist_f(w_true, geo)
        new_pose = integrate_pose(self.true_pose, vx, vy, wz, dt_s)
        translating = (new_pose[0], new_pose[1]) != self.true_pose[:2]
        if translating and not self.world.is_free_disc(new_pose[0], new_pose[1], self.radius_m):
            if not self.stopped_by_collision:   # count each contact event once
                self.collisions += 1
            self.stopped_by_collision = True
            slid = self._slide(new_pose)
            if slid is None:
                # the body stops dead and the wheels stall: encoders do not turn
                self.commanded_velocity = (0.0, 0.0, 0.0)
                self.body_velocity = (0.0, 0.0, 0.0)
                return
            # it slides along the wall; the push into it stalls: the encoders see the slide
            new_pose = slid
            vx, vy, wz = _body_twist_between(self.true_pose, new_pose, dt_s)
            w_cmd = _wheel_speeds_f(vx, vy, wz, geo)
        if discs is not None and self._into_person(new_pose, discs):
            # a person in the way: the body stops dead and the wheels stall, as at a wall
            self.commanded_velocity = (0.0, 0.0, 0.0)
            self.body_velocity = (0.0, 0.0, 0.0)
            return
        if self.stopped_by_collision and self.world.is_free_disc(
                new_pose[0], new_pose[1], self.radius_m + CONTACT_MARGIN_M):
            self.stopped_by_collision = False      # clear of the wall: the contact is over
        self.distance_travelled_m += math.hypot(new_pose[0] - self.true_pose[0],
                                                new_pose[1] - self.true_pose[1])
        self.true_pose = new_pose
        self.body_velocity = (vx, vy, wz)
        self.wheel_angles_rad = self.wheel_angles_rad + np.array(w_cmd) * dt_s
        ovx, ovy, owz = _body_twist_f(w_cmd, geo)
        self.odom_pose = integrate_pose(self.odom_pose, ovx, ovy, owz, dt_s)

    def odom_in_world(self):
        """Return the encoder odometry pose expressed in the world frame (start pose = origin)."""
        sx, sy, sth = self.start_pose
        ox, oy, oth = self.odom_pose
        c, s = math.cos(sth), math.sin(sth)
        th = math.atan2(math.sin(sth + oth), math.cos(sth + oth))
        return (sx + c * ox - s * oy, sy + s * ox + c * oy, th)

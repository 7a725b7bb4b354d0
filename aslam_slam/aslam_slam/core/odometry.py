"""Wheel odometry at any scan stamp: interpolation between samples, extrapolation past them.

Over LoRa the base reports odometry only 1–2 times a second, stamped with its measurement
time and carrying the body twist. A scan newer than the latest sample gets the latest pose
moved on at that constant body twist (bounded by ``max_extrapolation_s``); a scan between
two samples gets the pose interpolated between them.
"""

import bisect
import math

from aslam_common import se2


def integrate_twist(pose, twist, dt_s):
    """Move pose for dt_s at a constant body twist (vx, vy, wz): the exact SE(2) arc."""
    vx, vy, wz = twist
    dth = wz * dt_s
    if abs(dth) < 1e-9:
        dx, dy = vx * dt_s, vy * dt_s
    else:
        # Closed-form integral of a constant body twist (V·exp of the se(2) generator).
        s, c = math.sin(dth), math.cos(dth)
        dx = (vx * s - vy * (1.0 - c)) / wz
        dy = (vx * (1.0 - c) + vy * s) / wz
    return se2.compose(pose, (dx, dy, dth))


class OdometryBuffer:
    """A short time-ordered history of odometry poses (odom frame) with their body twists."""

    def __init__(self, max_age_s=60.0, max_extrapolation_s=1.5):
        self.max_age_s = max_age_s
        self.max_extrapolation_s = max_extrapolation_s
        self._t = []
        self._samples = []     # (pose, twist or None)
        self.rejected = 0      # samples older than the history: ignored

    def __len__(self):
        return len(self._t)

    @property
    def latest_stamp(self):
        return self._t[-1] if self._t else None

    @property
    def earliest_stamp(self):
        return self._t[0] if self._t else None

    def add(self, stamp_s, pose, twist=None):
        """Store one odometry sample; out-of-order samples are inserted in place."""
        if self._t and stamp_s < self._t[0]:
            self.rejected += 1
            return
        i = bisect.bisect_right(self._t, stamp_s)
        if i > 0 and self._t[i - 1] == stamp_s:
            self._samples[i - 1] = (tuple(pose), None if twist is None else tuple(twist))
            return
        self._t.insert(i, stamp_s)
        self._samples.insert(i, (tuple(pose), None if twist is None else tuple(twist)))
        cutoff = self._t[-1] - self.max_age_s
        while len(self._t) > 2 and self._t[1] < cutoff:
            del self._t[0]
            del self._samples[0]

    def pose_at(self, stamp_s):
        """Return the odom-frame pose at stamp_s, or None when there is no odometry yet."""
        if not self._t:
            return None
        if stamp_s <= self._t[0]:
            return self._samples[0][0]
        i = bisect.bisect_left(self._t, stamp_s)
        if i < len(self._t):
            t0, t1 = self._t[i - 1], self._t[i]
            p0, p1 = self._samples[i - 1][0], self._samples[i][0]
            f = (stamp_s - t0) / (t1 - t0)
            dyaw = float(se2.wrap_angle(p1[2] - p0[2]))
            return (p0[0] + f * (p1[0] - p0[0]), p0[1] + f * (p1[1] - p0[1]),
                    float(se2.wrap_angle(p0[2] + f * dyaw)))
        dt = min(stamp_s - self._t[-1], self.max_extrapolation_s)
        return integrate_twist(self._samples[-1][0], self._latest_twist(), dt)

    def _latest_twist(self):
        pose, twist = self._samples[-1]
        if twist is not None:
            return twist
        if len(self._t) < 2:
            return (0.0, 0.0, 0.0)
        dt = self._t[-1] - self._t[-2]
        d = se2.relative(self._samples[-2][0], pose)
        return (d[0] / dt, d[1] / dt, d[2] / dt)

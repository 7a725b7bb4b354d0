"""The one interface every log reader returns: scans, odometry, reference poses, mount."""

from dataclasses import dataclass, field
import heapq

import numpy as np


@dataclass
class Scan:
    """One planar scan; ranges follow LaserScan semantics (inf = no return, nan = invalid)."""

    stamp_s: float
    ranges_m: np.ndarray          # float32 (N,)
    angle_min_rad: float
    angle_increment_rad: float
    range_min_m: float = 0.0
    range_max_m: float = float('inf')

    @property
    def angles_rad(self):
        return self.angle_min_rad + self.angle_increment_rad * np.arange(len(self.ranges_m))


@dataclass
class OdometrySample:
    """Wheel odometry: base pose in the odom frame, with the body twist when known."""

    stamp_s: float
    pose: tuple                   # (x, y, yaw)
    twist: tuple = None           # (vx, vy, wz) body frame, or None


@dataclass
class Recording:
    """A recorded run: what a reader of any format returns."""

    name: str
    scans: list
    odometry: list = field(default_factory=list)
    reference: np.ndarray = None  # (K, 4) t, x, y, yaw of the base (the log's own poses)
    laser_mount: tuple = (0.0, 0.0, 0.0)   # base_link → laser
    notes: dict = field(default_factory=dict)

    @property
    def duration_s(self):
        stamps = [s.stamp_s for s in self.scans]
        return (max(stamps) - min(stamps)) if len(stamps) > 1 else 0.0

    def events(self):
        """Yield ('odom', OdometrySample) and ('scan', Scan) in time order (odom first on ties)."""
        odom = ((o.stamp_s, 0, i, 'odom', o) for i, o in enumerate(self.odometry))
        scans = ((s.stamp_s, 1, i, 'scan', s) for i, s in enumerate(self.scans))
        for _, _, _, kind, item in heapq.merge(odom, scans):
            yield kind, item

    def subset(self, first, count):
        """Return a Recording of scans [first, first + count) and the odometry they span."""
        scans = self.scans[first:first + count]
        if not scans:
            return Recording(self.name, [], [], None, self.laser_mount, dict(self.notes))
        t0, t1 = scans[0].stamp_s, scans[-1].stamp_s
        odom = [o for o in self.odometry if t0 - 1.0 <= o.stamp_s <= t1]
        ref = None
        if self.reference is not None:
            m = (self.reference[:, 0] >= t0) & (self.reference[:, 0] <= t1)
            ref = self.reference[m]
        return Recording(self.name, scans, odom, ref, self.laser_mount, dict(self.notes))

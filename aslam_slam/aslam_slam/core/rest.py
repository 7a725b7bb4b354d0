"""Rest keyframes: the scan taken where the robot came to a stop goes into the map.

Keyframes come every map_update_distance of travel, so the robot usually stops at a goal
some way past the last one, and the view from the goal itself (the reason it drove there)
would never reach the map. A RestDetector watches the motion from scan to scan; once the
robot has been still for ``scans`` consecutive scans, that scan is due as a keyframe if the
robot stands at least ``distance_m`` (or ``angle_rad``) from the last keyframe. One per stop.
"""

from dataclasses import dataclass, fields
import math

from aslam_common.params import check_fields, param


@dataclass(frozen=True)
class RestConfig:
    """When a stop earns a keyframe; distance_m = 0 turns rest keyframes off."""

    distance_m: float = param(
        0.0, 'also integrate the scan where the robot comes to rest (still for 2 scans) at '
        'least this far from the last integrated one: the view from each goal (0 = off)',
        unit='m', low=0.0)
    angle_rad: float = param(0.2, '... or turned at least this far', unit='rad', low=0.0)
    step_m: float = 0.01          # a scan moved less than this from the previous one ...
    step_rad: float = 0.01        # ... and turned less than this is still
    scans: int = 2                # this many still scans in a row: the robot is at rest

    def validate(self):
        """Raise ValueError naming the first setting out of range."""
        check_fields(self)
        for f in fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f'invalid rest setting {f.name}: {value!r} (must be >= 0)')
        if self.scans < 1:
            raise ValueError(f'invalid rest setting scans: {self.scans!r} (must be >= 1)')
        return self


class RestDetector:
    """Counts still scans; says once per stop when the stop is far enough for a keyframe."""

    def __init__(self, config=RestConfig()):
        self.config = config.validate()
        self._still = 0

    @property
    def enabled(self):
        return self.config.distance_m > 0.0

    def update(self, step, since_keyframe):
        """Return True when this scan should become a rest keyframe.

        step: (dx, dy, dyaw) from the previous scan; since_keyframe: (dx, dy, dyaw) from the
        last keyframe. True at most once per stop: on the scan that completes ``scans``
        still scans in a row, if the robot is then far enough from the last keyframe.
        """
        c = self.config
        still = math.hypot(step[0], step[1]) < c.step_m and abs(step[2]) < c.step_rad
        self._still = self._still + 1 if still else 0
        if not self.enabled or self._still != c.scans:
            return False
        return (math.hypot(since_keyframe[0], since_keyframe[1]) >= c.distance_m
                or abs(since_keyframe[2]) >= c.angle_rad)

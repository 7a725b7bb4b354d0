"""Playback timing and topic mapping for the bag player (no rclpy).

Bag time maps to wall (monotonic) time linearly: ``wall = wall_start + (t - bag_start) / rate``.
The player sleeps until each message's wall time and publishes it; it never drops a message
that is late, it only reports how late it was.
"""

from dataclasses import dataclass, field


@dataclass
class PlaybackClock:
    """Linear map between bag time (ns) and wall time (s) at a playback rate."""

    rate: float
    bag_start_ns: int
    wall_start_s: float

    def __post_init__(self):
        if not self.rate > 0:
            raise ValueError(f'playback rate must be > 0, got {self.rate}')

    def wall_time_of(self, bag_ns):
        """Wall time (s) at which bag time bag_ns is due."""
        return self.wall_start_s + (bag_ns - self.bag_start_ns) * 1e-9 / self.rate

    def bag_time_at(self, wall_s):
        """Bag time (ns) that wall time wall_s corresponds to."""
        return self.bag_start_ns + int(round((wall_s - self.wall_start_s) * self.rate * 1e9))


def parse_remaps(pairs):
    """Parse ['from:=to', ...] into {from: to}; raise ValueError on a malformed entry."""
    remaps = {}
    for pair in pairs or ():
        source, sep, target = pair.partition(':=')
        if not sep or not source.strip() or not target.strip():
            raise ValueError(f'bad remap {pair!r}: expected FROM:=TO')
        remaps[_absolute(source.strip())] = _absolute(target.strip())
    return remaps


def _absolute(name):
    return name if name.startswith('/') else '/' + name


@dataclass
class PlaybackStats:
    """What a replay did: messages published per topic and how late the worst one was."""

    published: dict = field(default_factory=dict)
    max_late_s: float = 0.0
    late_over_10ms: int = 0
    loops: int = 0

    def count(self, topic, late_s):
        self.published[topic] = self.published.get(topic, 0) + 1
        self.max_late_s = max(self.max_late_s, late_s)
        if late_s > 0.010:
            self.late_over_10ms += 1

    @property
    def total(self):
        return sum(self.published.values())

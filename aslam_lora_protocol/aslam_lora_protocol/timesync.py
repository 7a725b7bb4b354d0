"""Map the base's millisecond clock to host time from telemetry arrival times.

Each ODOM frame carries the base time of its measurement. Arrival = measurement + unknown
latency (>= the frame's time on air), so the offset host - base is estimated as the minimum
of (arrival - time_on_air - base_time) over a window of recent frames: the least-delayed
frames bound it from above, and the window lets the estimate follow clock drift.
"""

from collections import deque

JUMP_S = 5.0        # an offset this far from the others means one of the clocks jumped


class BaseClockMapper:
    """Host time [s] for base timestamps [ms, 32-bit wrapping]."""

    def __init__(self, window=20):
        self._offsets = deque(maxlen=window)
        self._wraps = 0
        self._last_ms = None

    def reset(self):
        self._offsets.clear()
        self._wraps, self._last_ms = 0, None

    def _unwrap(self, t_ms):
        if self._last_ms is not None and t_ms < self._last_ms - 0x80000000:
            self._wraps += 1
        self._last_ms = t_ms
        return (t_ms + self._wraps * 0x100000000) / 1000.0

    def observe(self, base_ms, arrival_s, toa_s=0.0):
        """Record one frame; return its measurement time in host seconds (<= arrival_s)."""
        base_s = self._unwrap(base_ms)
        offset = arrival_s - toa_s - base_s
        if self._offsets and abs(offset - min(self._offsets)) > JUMP_S:
            self._offsets.clear()   # a clock jumped (sim time started, base rebooted)
        self._offsets.append(offset)
        return max(0.0, min(arrival_s, base_s + min(self._offsets)))

    @property
    def offset_s(self):
        return min(self._offsets) if self._offsets else None

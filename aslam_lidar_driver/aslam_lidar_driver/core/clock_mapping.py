"""Map the device's 16-bit millisecond clock onto host (ROS) time, never going backwards.

The device stamps sectors with a 16-bit ms counter that wraps every 65.536 s. `unwrap` turns
it into a continuous count (steps of at most half a wrap between calls). Every received
profile gives an upper bound of the clock offset, host receive time - device time of its last
point (the data cannot arrive before it was measured); the target offset is a low quantile
(LOW_QUANTILE) of a sliding window, which rejects transport jitter. Not the minimum: on sim
time the host clock is the last /clock message, and under CPU load it can stand still for
a few profiles, which puts a few samples far too low (a demo's scans were stamped 0.48 s
early for the whole run). The applied offset follows the target down at once (a stamp is
never later than the data could have been measured) and up by RISE_FRACTION of the gap per
profile (at least MAX_RISE_S), so an expiring sample or a jittery host clock (sim time
arrives in /clock steps) does not make the stamps jump, and a bound that was too low is left
within seconds, not minutes (it rose by 0.5 ms a profile: 3 minutes for 0.48 s at 5 Hz).
Offsets more than JUMP_S away are taken over at once. Output stamps increase strictly, also
across reconnects and device reboots.
"""

import collections

WRAP_MS = 1 << 16
HALF_WRAP_MS = WRAP_MS // 2
MIN_STEP_S = 1e-6
LOW_QUANTILE = 0.2
RISE_FRACTION = 0.1
MAX_RISE_S = 0.0005
JUMP_S = 0.5


class DeviceClockMapping:
    """Device clock (16-bit ms) -> host seconds; one instance per driver, reset per link."""

    def __init__(self, window=64):
        self._window = collections.deque(maxlen=int(window))
        self._offset_s = None
        self._last_raw = None
        self._unwrapped_ms = 0
        self._last_stamp_s = None

    @property
    def offset_s(self):
        """Return the applied estimate of host time - device time, or None before data."""
        return self._offset_s

    def reset(self):
        """Forget the device clock (new connection, maybe a rebooted device); keep the floor."""
        self._window.clear()
        self._offset_s = None
        self._last_raw = None
        self._unwrapped_ms = 0

    def unwrap(self, raw_ms):
        """Return the continuous device time in ms for a raw 16-bit clock value."""
        raw_ms = int(raw_ms) & 0xFFFF
        if self._last_raw is None:
            self._unwrapped_ms = raw_ms
        else:
            step = (raw_ms - self._last_raw + HALF_WRAP_MS) % WRAP_MS - HALF_WRAP_MS
            self._unwrapped_ms += step
        self._last_raw = raw_ms
        return self._unwrapped_ms

    def observe(self, device_s, host_receive_s):
        """Record that data measured at device_s (unwrapped) arrived at host_receive_s."""
        self._window.append(host_receive_s - device_s)
        window = sorted(self._window)
        target = window[int(LOW_QUANTILE * (len(window) - 1))]
        offset = self._offset_s
        if offset is None or target <= offset or target - offset > JUMP_S:
            self._offset_s = target
        else:
            gap = target - offset
            self._offset_s = offset + min(gap, max(MAX_RISE_S, RISE_FRACTION * gap))

    def to_host(self, device_s):
        """Return the host time of an unwrapped device time, strictly after the last one."""
        offset = self.offset_s
        if offset is None:
            raise ValueError('to_host() before any observe()')
        stamp = device_s + offset
        if self._last_stamp_s is not None and stamp <= self._last_stamp_s:
            stamp = self._last_stamp_s + MIN_STEP_S
        self._last_stamp_s = stamp
        return stamp

    def stamp(self, ref_raw_ms, first_rel_s, last_rel_s, host_receive_s):
        """Map one profile: stamp (host s) of the ray at first_rel_s after clock ref_raw_ms.

        `last_rel_s` is the time of the profile's latest point relative to the same
        reference; it feeds the offset estimate together with the receive time.
        """
        ref_s = self.unwrap(ref_raw_ms) / 1000.0
        self.observe(ref_s + last_rel_s, host_receive_s)
        return self.to_host(ref_s + first_rel_s)

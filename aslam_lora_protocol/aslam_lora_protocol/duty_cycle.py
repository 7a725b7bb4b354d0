"""Regional airtime budget: EU868 duty cycle over a sliding window, US915 dwell time.

The budget is checked before every transmission. Checking the window that ends when the new
packet ends is enough for every window: with one radio (no overlapping packets) the busiest
window always ends at the end of some packet.
"""

import bisect
from dataclasses import dataclass
import math


@dataclass(frozen=True)
class SubBand:
    """One regulatory sub-band: duty-cycle limit over a window and an optional per-packet dwell."""

    region: str
    name: str
    label: str
    duty_limit: float
    window_s: float
    max_dwell_s: float | None = None


# ETSI EN 300 220 / CEPT ERC REC 70-03 (reference §5.5); US915 per FCC 15.247 dwell rule.
SUB_BANDS = {
    ('EU868', 'k'): SubBand('EU868', 'k', 'K 863-865 MHz (0.1%)', 0.001, 3600.0),
    ('EU868', 'g'): SubBand('EU868', 'g', 'g 865-868 MHz (1%)', 0.01, 3600.0),
    ('EU868', 'g1'): SubBand('EU868', 'g1', 'g1 868.0-868.6 MHz (1%)', 0.01, 3600.0),
    ('EU868', 'g2'): SubBand('EU868', 'g2', 'g2 868.7-869.2 MHz (0.1%)', 0.001, 3600.0),
    ('EU868', 'g3'): SubBand('EU868', 'g3', 'g3 869.4-869.65 MHz (10%)', 0.1, 3600.0),
    ('EU868', 'g4'): SubBand('EU868', 'g4', 'g4 869.7-870.0 MHz (1%)', 0.01, 3600.0),
    # Hopping module: only the 400 ms per-packet dwell limits a transmitter.
    ('US915', 'hopping'): SubBand('US915', 'hopping', 'FHSS (400 ms dwell)', 1.0, 20.0, 0.4),
    # Fixed-channel module: at most 400 ms on the one channel in any 20 s.
    ('US915', 'single_channel'): SubBand('US915', 'single_channel',
                                         'single channel (400 ms / 20 s)', 0.02, 20.0, 0.4),
}


def sub_band(region, name):
    """Return the SubBand for region ('EU868' | 'US915') and sub-band name, or raise ValueError."""
    key = (str(region).upper(), str(name).lower())
    if key not in SUB_BANDS:
        names = sorted(n for r, n in SUB_BANDS if r == key[0])
        if not names:
            raise ValueError(f"unknown region {region!r} (use 'EU868' or 'US915')")
        raise ValueError(f'unknown sub_band {name!r} for {key[0]} (use one of {names})')
    return SUB_BANDS[key]


class DutyCycleBudget:
    """Airtime accumulator over a sliding window; refuses packets that would exceed the limit.

    Times are the caller's clock in seconds (ROS time in the node, sim time in the emulator).
    ``window_s`` may be shortened for tests; the regulatory value is the band's default.
    Packets are kept for two windows with cumulative sums, so a query is O(log n) even with
    an hour of telemetry in the window.
    """

    def __init__(self, band, window_s=None):
        self.band = band
        self.window_s = float(window_s if window_s is not None else band.window_s)
        if self.window_s <= 0:
            raise ValueError('window_s must be > 0')
        self._starts, self._ends, self._cum = [], [], [0.0]
        self._head = 0              # packets before it are older than two windows
        self.deferred = 0           # packets refused by try_send
        self.total_airtime_s = 0.0

    @property
    def allowed_s(self):
        """Airtime allowed in one window [s]."""
        return self.band.duty_limit * self.window_s

    @property
    def last_end_s(self):
        return self._ends[-1] if self._ends else -math.inf

    def used_s(self, now_s, window_end_s=None):
        """Airtime inside the window ending at window_end_s (default now_s) [s]."""
        end = now_s if window_end_s is None else window_end_s
        start = end - self.window_s
        i = bisect.bisect_right(self._ends, start, self._head)
        j = bisect.bisect_left(self._starts, end, i)
        if i >= j:
            return 0.0
        total = self._cum[j] - self._cum[i]
        total -= max(0.0, start - self._starts[i])
        total -= max(0.0, self._ends[j - 1] - end)
        return max(0.0, total)

    def left_s(self, now_s):
        """Airtime still allowed in the window ending now [s]."""
        return max(0.0, self.allowed_s - self.used_s(now_s))

    def fits(self, toa_s):
        """Whether a packet of toa_s can ever be sent (dwell limit and window size)."""
        if self.band.max_dwell_s is not None and toa_s > self.band.max_dwell_s:
            return False
        return toa_s <= self.allowed_s

    def can_send(self, now_s, toa_s):
        """Whether a packet of toa_s starting at now_s keeps every window within the limit."""
        if not self.fits(toa_s):
            return False
        if now_s < self.last_end_s - 1e-9:
            return False    # the radio is still sending the previous packet
        return self.used_s(now_s, now_s + toa_s) + toa_s <= self.allowed_s + 1e-12

    def record(self, now_s, toa_s):
        """Account a packet sent at now_s lasting toa_s (packets must not overlap)."""
        start = max(float(now_s), self.last_end_s)
        self._starts.append(start)
        self._ends.append(start + toa_s)
        self._cum.append(self._cum[-1] + toa_s)
        self.total_airtime_s += toa_s
        self._forget(start - 2.0 * self.window_s)

    def _forget(self, before_s):
        while self._head < len(self._ends) and self._ends[self._head] < before_s:
            self._head += 1
        if self._head > 4096:
            h = self._head
            self._starts, self._ends = self._starts[h:], self._ends[h:]
            self._cum = self._cum[h:]
            self._head = 0

    def try_send(self, now_s, toa_s):
        """Record and return True if allowed, else count a deferral and return False."""
        if self.can_send(now_s, toa_s):
            self.record(now_s, toa_s)
            return True
        self.deferred += 1
        return False

    def next_allowed_s(self, now_s, toa_s):
        """Earliest time >= now_s at which a packet of toa_s would be allowed (inf if never).

        Slides the window forward: across a gap before the next old packet in one jump,
        through an old packet by at most the excess (which frees that much airtime).
        """
        if not self.fits(toa_s):
            return math.inf
        t = max(now_s, self.last_end_s)
        for _ in range(4 * (len(self._ends) - self._head) + 8):
            end = t + toa_s
            over = self.used_s(now_s, end) + toa_s - self.allowed_s
            if over <= 1e-12:
                return t
            start = end - self.window_s
            i = bisect.bisect_right(self._ends, start + 1e-9, self._head)
            if i >= len(self._ends):
                break
            a, b = self._starts[i], self._ends[i]
            t += (a - start) if a > start else max(min(over, b - start), 1e-9)
        # numerically stuck: once the window has passed every old packet it is surely free
        return max(t, self.last_end_s + self.window_s)

    def sustained_rate_hz(self, toa_s):
        """Packets per second this band allows on average for packets of toa_s."""
        if not self.fits(toa_s):
            return 0.0
        return self.band.duty_limit / toa_s

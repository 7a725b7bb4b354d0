"""Regional airtime budget: EU868 duty cycle over a sliding window, US915 dwell time.

The budget is checked before every transmission. Checking the window that ends when the new
packet ends is enough for every window: with one radio (no overlapping packets) the busiest
window always ends at the end of some packet.
"""

from collections import deque
from dataclasses import dataclass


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
    """

    def __init__(self, band, window_s=None):
        self.band = band
        self.window_s = float(window_s if window_s is not None else band.window_s)
        if self.window_s <= 0:
            raise ValueError('window_s must be > 0')
        self._tx = deque()          # (start_s, end_s) of past packets, oldest first
        self.deferred = 0           # packets refused (the caller retries later)
        self.total_airtime_s = 0.0

    @property
    def allowed_s(self):
        """Airtime allowed in one window [s]."""
        return self.band.duty_limit * self.window_s

    def _prune(self, now_s):
        while self._tx and self._tx[0][1] <= now_s - self.window_s:
            self._tx.popleft()

    def used_s(self, now_s, window_end_s=None):
        """Airtime inside the window ending at window_end_s (default now_s) [s]."""
        end = now_s if window_end_s is None else window_end_s
        start = end - self.window_s
        self._prune(now_s)
        return sum(max(0.0, min(e, end) - max(s, start)) for s, e in self._tx)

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
        if self._tx and now_s < self._tx[-1][1] - 1e-9:
            return False    # the radio is still sending the previous packet
        used = self.used_s(now_s, now_s + toa_s)
        return used + toa_s <= self.allowed_s + 1e-12

    def record(self, now_s, toa_s):
        """Account a packet sent at now_s lasting toa_s."""
        self._tx.append((now_s, now_s + toa_s))
        self.total_airtime_s += toa_s

    def try_send(self, now_s, toa_s):
        """Record and return True if allowed, else count a deferral and return False."""
        if self.can_send(now_s, toa_s):
            self.record(now_s, toa_s)
            return True
        self.deferred += 1
        return False

    def next_allowed_s(self, now_s, toa_s):
        """Earliest time >= now_s at which a packet of toa_s would be allowed (inf if never)."""
        if not self.fits(toa_s):
            return float('inf')
        t = max(now_s, self._tx[-1][1] if self._tx else now_s)
        for _ in range(4 * len(self._tx) + 16):
            over = self.used_s(now_s, t + toa_s) + toa_s - self.allowed_s
            if over <= 1e-12:
                return t
            t += over       # the window must slide forward by at least the excess
        return t

    def sustained_rate_hz(self, toa_s):
        """Packets per second this band allows on average for packets of toa_s."""
        if not self.fits(toa_s):
            return 0.0
        return self.band.duty_limit / toa_s

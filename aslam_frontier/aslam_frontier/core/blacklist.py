"""Radius blacklist of failed goals, with expiry (doubling for goals that fail again)."""

from dataclasses import dataclass

import numpy as np


@dataclass
class _Entry:
    xy: tuple
    failures: int
    expires_s: float


class Blacklist:
    """Points that failed as goals; candidates within radius_m of an active one are excluded.

    An entry expires expiry_s after it was added (expiry_s <= 0: never); a goal failing again
    near an entry doubles that entry's next lifetime, so a hopeless place is retried rarely but
    the blacklist still empties when the map changes enough.
    """

    def __init__(self, radius_m=1.0, expiry_s=600.0):
        self.radius_m = float(radius_m)
        self.expiry_s = float(expiry_s)
        self._entries = []

    def add(self, xy, now_s):
        """Blacklist the point xy (x, y) [m] at time now_s [s]."""
        xy = (float(xy[0]), float(xy[1]))
        for entry in self._entries:
            if np.hypot(entry.xy[0] - xy[0], entry.xy[1] - xy[1]) <= self.radius_m:
                entry.failures += 1
                entry.expires_s = self._expiry(now_s, entry.failures)
                return
        self._entries.append(_Entry(xy, 1, self._expiry(now_s, 1)))

    def _expiry(self, now_s, failures):
        if self.expiry_s <= 0.0:
            return float('inf')
        return now_s + self.expiry_s * 2 ** (failures - 1)

    def active(self, now_s):
        """Return the entries not yet expired at now_s (expired ones keep their failure count)."""
        return [e for e in self._entries if e.expires_s > now_s]

    def points(self, now_s):
        """Return the active blacklisted points (M, 2) [m]."""
        return np.array([e.xy for e in self.active(now_s)], float).reshape(-1, 2)

    def mask(self, xy, now_s):
        """Return True where points (N, 2) lie within radius_m of an active entry."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        points = self.points(now_s)
        if not len(points) or not len(xy):
            return np.zeros(len(xy), bool)
        d2 = ((xy[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
        return (d2 <= self.radius_m ** 2).any(axis=1)

    def clear(self):
        """Forget every entry."""
        self._entries = []

    def __len__(self):
        return len(self._entries)

    def active_count(self, now_s):
        """Return how many entries are active at now_s."""
        return len(self.active(now_s))

"""Scan ranges → 2D points: beam angles, range filtering, the laser mount transform.

Range convention (LaserScan's, REP 117): ``+inf`` means no return within range; ``-inf`` a
return too close to measure and ``nan`` an erroneous reading: neither is a hit nor clears free
space; a finite value below ``range_min_m`` is invalid too, and one above ``range_max_m``
counts as no return. Readers of recorded logs convert their sentinels (CARMEN 81.91 m, Hokuyo
0 mm) to inf.
"""

from dataclasses import dataclass

import numpy as np

from aslam_common import se2


def rep117_ranges(ranges_m, range_min_m, range_max_m):
    """Return float32 ranges with finite values below range_min as -inf, above range_max +inf.

    What REP 117 asks of a driver, applied by a consumer to a scan that may not follow it;
    special values already present are kept.
    """
    r = np.array(ranges_m, dtype=np.float32)
    with np.errstate(invalid='ignore'):
        r[r < np.float32(range_min_m)] = -np.inf
        r[np.isfinite(r) & (r > np.float32(range_max_m))] = np.inf
    return r


def beam_angles(angle_min_rad, angle_increment_rad, n_beams):
    """Return the angle of each beam in the laser frame (CCW from its x axis, REP 103)."""
    return angle_min_rad + angle_increment_rad * np.arange(n_beams, dtype=float)


@dataclass(frozen=True)
class ScanRays:
    """One scan as rays in the base frame: where each ray starts, ends and whether it hit."""

    origin_xy: tuple          # laser position in the base frame (m)
    end_xy: np.ndarray        # (N, 2) ray ends in the base frame (m)
    hit: np.ndarray           # (N,) bool: True = obstacle at the end, False = free-only ray

    @property
    def hit_points(self):
        """Return the (M, 2) obstacle points in the base frame."""
        return self.end_xy[self.hit]


def scan_to_rays(ranges_m, angles_rad, range_min_m, range_max_m, mount=(0.0, 0.0, 0.0),
                 no_return_clear_m=0.0):
    """Convert ranges to rays in the base frame (mount = base_link→laser pose).

    Returns a hit ray per valid reading, and a free-only ray of ``no_return_clear_m`` per
    no-return beam when that length is positive (free space seen up to that limit).
    """
    r = np.asarray(ranges_m, dtype=float)
    a = np.asarray(angles_rad, dtype=float)
    if r.shape != a.shape:
        raise ValueError(f'{r.size} ranges but {a.size} beam angles')
    with np.errstate(invalid='ignore'):
        hit = np.isfinite(r) & (r >= range_min_m) & (r <= range_max_m)
        no_return = (np.isposinf(r) | (np.isfinite(r) & (r > range_max_m)))
    if no_return_clear_m > 0.0:
        use = hit | no_return
        length = np.where(hit, r, min(no_return_clear_m, range_max_m))[use]
        hit_kept = hit[use]
        a_kept = a[use]
    else:
        length, hit_kept, a_kept = r[hit], np.ones(int(hit.sum()), bool), a[hit]
    local = np.column_stack((length * np.cos(a_kept), length * np.sin(a_kept)))
    end_xy = se2.transform_points(mount, local) if local.size else local.reshape(0, 2)
    return ScanRays(origin_xy=(float(mount[0]), float(mount[1])), end_xy=end_xy, hit=hit_kept)


def scan_to_points(ranges_m, angles_rad, range_min_m, range_max_m, mount=(0.0, 0.0, 0.0)):
    """Return the (M, 2) obstacle points of a scan in the base frame."""
    return scan_to_rays(ranges_m, angles_rad, range_min_m, range_max_m, mount).end_xy


def to_xyz(points_xy):
    """Lift (N, 2) planar points to (N, 3) with z = 0, the shape KISS-ICP consumes."""
    pts = np.asarray(points_xy, dtype=np.float64)
    return np.column_stack((pts, np.zeros(len(pts))))


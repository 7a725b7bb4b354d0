"""Turn a device profile into LaserScan fields: REP-103 angle grid, ranges, timing.

The device sweeps clockwise; a LaserScan runs counter-clockwise with a positive
angle_increment. Rays are placed on one uniform grid of the angle step, starting after the
largest unmeasured gap so several sectors form one scan; directions that were not measured
(gaps between sectors) are NaN, points without an echo are +inf, points closer than
range_min are -inf and the device's invalid readings NaN (REP 117). Ray i was measured at
stamp + i * time_increment, so time_increment is negative for a clockwise sweep (index 0 is
the last point measured). The angle grid depends only on the sector layout, which stays the
same from profile to profile, so it is computed once and cached.
"""

import dataclasses
import functools
import math

import numpy as np

from aslam_usp.angles import TICKS_PER_DEG, TICKS_PER_REV, device_to_laser_ticks
from aslam_usp.codec import UspError
from aslam_usp.limits import RANGE_UNIT_M

INVALID_RANGE_M = 250.0  # [MIRO] discards >= 250 m; 0 is taken as "no echo"
_INVALID_RAW = int(INVALID_RANGE_M * 256)


@dataclasses.dataclass
class ScanFields:
    """LaserScan content without a header; times relative to the profile's clock reference."""

    angle_min_rad: float
    angle_max_rad: float
    angle_increment_rad: float
    time_increment_s: float
    scan_time_s: float
    ranges: np.ndarray
    intensities: np.ndarray
    ref_clock_ms: int
    first_ray_rel_s: float
    last_point_rel_s: float
    n_returns: int


@dataclasses.dataclass(frozen=True)
class _Grid:
    """Where each point of a sector layout lands on the scan's ray grid."""

    ray_of_point: np.ndarray
    n_rays: int
    first_tick: int
    first_point: tuple  # (sector position among measured sectors, point index)


def _rel_ms(value, ref):
    """Return value - ref for 16-bit ms clocks, assuming |difference| < 32.768 s."""
    return (int(value) - int(ref) + 0x8000) % 0x10000 - 0x8000


def _ticks_to_rad(ticks):
    return math.radians(ticks / TICKS_PER_DEG)


def _grid_for_ticks(device_ticks, counts, step_ticks, inverted):
    laser = device_to_laser_ticks(np.mod(device_ticks, TICKS_PER_REV), inverted)
    ordered = np.sort(laser)
    first = _window_start(ordered)
    lo = int(ordered[first])
    wrapped = np.where(laser < lo, laser + TICKS_PER_REV, laser)
    ray = np.rint((wrapped - lo) / step_ticks).astype(np.int64)
    point = int(np.flatnonzero(ray == 0)[0])
    ends = np.cumsum(counts)
    sector = int(np.searchsorted(ends, point, side='right'))
    start = int(ends[sector - 1]) if sector else 0
    return _Grid(ray, int(ray.max()) + 1, lo, (sector, point - start))


@functools.lru_cache(maxsize=32)
def _grid(layout, step_ticks, inverted):
    """Return the _Grid of a layout ((start_ticks, step_ticks, n_points), ...) (cached)."""
    ticks = np.concatenate([start + step * np.arange(n, dtype=np.int64)
                            for start, step, n in layout])
    return _grid_for_ticks(ticks, [n for _, _, n in layout], step_ticks, inverted)


def classify_ranges(raw, range_min_m, range_max_m):
    """Return float32 metres of raw distances with REP 117's special values.

    0 (no echo) or beyond range_max_m → +inf (nothing within range); a raw value at or above
    the device's invalid marker (250 m) → NaN (an erroneous reading); a return closer than
    range_min_m → -inf (too close to measure). Everything kept satisfies
    range_min_m <= r <= range_max_m, so REP 117's validity check keeps exactly the returns.
    """
    raw = np.asarray(raw).astype(np.uint16)
    meters = raw.astype(np.float32)
    meters *= np.float32(RANGE_UNIT_M)
    no_echo = raw == 0
    invalid = raw >= _INVALID_RAW
    too_far = ~invalid & (meters > range_max_m)
    too_close = ~no_echo & ~invalid & (meters < range_min_m)
    meters[no_echo | too_far] = np.inf
    meters[invalid] = np.nan
    meters[too_close] = -np.inf
    return meters


def profile_to_scan(profile, step_ticks, motor_hz, range_max_m, echo=True, inverted=False,
                    range_min_m=0.0):
    """Convert a Profile into ScanFields (raises UspError if it holds no usable points).

    Ranges follow REP 117 (classify_ranges); directions not measured are NaN.
    """
    sectors = [s for s in profile.sectors if s.n_points and s.distance_raw is not None]
    if not sectors:
        raise UspError('profile carries no measured points')
    if any(s.direction_raw is not None for s in sectors):
        ticks = np.concatenate([_sector_ticks(s, step_ticks) for s in sectors])
        grid = _grid_for_ticks(ticks, [s.n_points for s in sectors], step_ticks, inverted)
    else:
        if any(s.start_dir_ticks is None for s in sectors):
            raise UspError('profile has neither STARTDIR nor DIRECTION: angles unknown')
        layout = tuple((s.start_dir_ticks, s.step_ticks or step_ticks, s.n_points)
                       for s in sectors)
        grid = _grid(layout, step_ticks, inverted)
    raw = sectors[0].distance_raw if len(sectors) == 1 else np.concatenate(
        [s.distance_raw for s in sectors])
    meters = classify_ranges(raw, range_min_m, range_max_m)
    ranges = np.full(grid.n_rays, np.nan, dtype=np.float32)
    ranges[grid.ray_of_point] = meters
    intensities = np.zeros(0, dtype=np.float32)
    if echo and all(s.echo_raw is not None for s in sectors):
        intensities = np.zeros(grid.n_rays, dtype=np.float32)
        intensities[grid.ray_of_point] = np.concatenate([s.echo_raw for s in sectors])
    nominal_dt_ms = 1000.0 / (motor_hz * TICKS_PER_REV / step_ticks)
    ref, first_rel_ms, last_rel_ms, dt_point_ms = _timing(sectors, grid, nominal_dt_ms)
    sign = 1.0 if inverted else -1.0
    return ScanFields(
        angle_min_rad=_ticks_to_rad(grid.first_tick),
        angle_max_rad=_ticks_to_rad(grid.first_tick + (grid.n_rays - 1) * step_ticks),
        angle_increment_rad=_ticks_to_rad(step_ticks),
        time_increment_s=sign * dt_point_ms / 1000.0,
        scan_time_s=dt_point_ms / 1000.0 * TICKS_PER_REV / step_ticks,
        ranges=ranges, intensities=intensities, ref_clock_ms=ref,
        first_ray_rel_s=first_rel_ms / 1000.0, last_point_rel_s=last_rel_ms / 1000.0,
        n_returns=int(np.count_nonzero(np.isfinite(meters))))


def _sector_ticks(sector, step_ticks):
    if sector.direction_raw is not None:
        return sector.direction_raw.astype(np.int64)
    if sector.start_dir_ticks is None:
        raise UspError('profile has neither STARTDIR nor DIRECTION: angles unknown')
    step = sector.step_ticks or step_ticks
    return sector.start_dir_ticks + step * np.arange(sector.n_points, dtype=np.int64)


def _timing(sectors, grid, nominal_dt_ms):
    """Return (ref clock ms, ray-0 time, latest point time, time per point) in ms."""
    if sectors[0].t_start_ms is None:
        return 0, 0.0, 0.0, nominal_dt_ms
    ref = sectors[0].t_start_ms
    spans = []
    dt_point_ms = None
    for sector in sectors:
        t0 = _rel_ms(sector.t_start_ms, ref) if sector.t_start_ms is not None else 0
        n = sector.n_points
        if sector.t_end_ms is not None:
            t1 = _rel_ms(sector.t_end_ms, ref)
            if n > 1 and dt_point_ms is None and t1 > t0:
                dt_point_ms = (t1 - t0) / (n - 1)
        else:
            t1 = t0 + nominal_dt_ms * (n - 1)
        spans.append((t0, t1, n))
    sector, point = grid.first_point
    t0, t1, n = spans[sector]
    first = t0 + (t1 - t0) * point / (n - 1) if n > 1 else t0
    last = max(t1 for _, t1, _ in spans)
    return int(ref), first, last, dt_point_ms or nominal_dt_ms


def _window_start(sorted_ticks):
    """Return the index where the scan starts: just after the largest angular gap.

    Ties keep the natural [-180, 180) window, so a full circle starts at -180 deg.
    """
    if len(sorted_ticks) < 2:
        return 0
    gaps = np.diff(sorted_ticks)
    wrap_gap = sorted_ticks[0] + TICKS_PER_REV - sorted_ticks[-1]
    widest = int(np.argmax(gaps))
    if gaps[widest] > wrap_gap:
        return widest + 1
    return 0

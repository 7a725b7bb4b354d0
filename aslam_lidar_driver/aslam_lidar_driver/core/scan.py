"""Turn a device profile into LaserScan fields: REP-103 angle grid, ranges, timing.

The device sweeps clockwise; a LaserScan runs counter-clockwise with a positive
angle_increment. Rays are placed on one uniform grid of the angle step, starting after the
largest unmeasured gap so several sectors form one scan; directions that were not measured
(gaps between sectors) are NaN, points without an echo are +inf. Ray i was measured at
stamp + i * time_increment, so time_increment is negative for a clockwise sweep (index 0 is
the last point measured).
"""

import dataclasses

import numpy as np

from .angles import TICKS_PER_REV, device_to_laser_ticks, ticks_to_rad
from .usp_codec import UspError

RANGE_UNIT_M = 1.0 / 256.0
INVALID_RANGE_M = 250.0  # [MIRO] discards >= 250 m; 0 is taken as "no echo"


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


def _rel_ms(value, ref):
    """Return value - ref for 16-bit ms clocks, assuming |difference| < 32.768 s."""
    return (int(value) - int(ref) + 0x8000) % 0x10000 - 0x8000


def profile_to_scan(profile, step_ticks, motor_hz, range_max_m, echo=True, inverted=False):
    """Convert a Profile into ScanFields (raises UspError if it holds no usable points)."""
    angles, times_ms, ranges, echoes, ref = [], [], [], [], None
    dt_point_ms = None
    nominal_dt_ms = 1000.0 / (motor_hz * TICKS_PER_REV / step_ticks)
    for sector in profile.sectors:
        n = sector.n_points
        if not n or sector.distance_raw is None:
            continue
        step = sector.step_ticks or step_ticks
        if sector.direction_raw is not None:
            ticks = sector.direction_raw.astype(np.int64)
        elif sector.start_dir_ticks is not None:
            ticks = sector.start_dir_ticks + step * np.arange(n, dtype=np.int64)
        else:
            raise UspError('profile has neither STARTDIR nor DIRECTION: angles unknown')
        angles.append(np.mod(ticks, TICKS_PER_REV))
        if sector.t_start_ms is not None:
            if ref is None:
                ref = sector.t_start_ms
            t0 = _rel_ms(sector.t_start_ms, ref)
            if sector.t_end_ms is not None:
                t1 = _rel_ms(sector.t_end_ms, ref)
                if n > 1 and dt_point_ms is None and t1 > t0:
                    dt_point_ms = (t1 - t0) / (n - 1)
                times_ms.append(np.linspace(t0, t1, n))
            else:
                times_ms.append(t0 + nominal_dt_ms * np.arange(n))
        ranges.append(sector.distance_raw)
        if echo and sector.echo_raw is not None:
            echoes.append(sector.echo_raw)
    if not angles:
        raise UspError('profile carries no measured points')
    device_ticks = np.concatenate(angles)
    raw = np.concatenate(ranges)
    laser = device_to_laser_ticks(device_ticks, inverted)
    order = np.argsort(laser, kind='stable')
    laser_sorted = laser[order]
    first = _window_start(laser_sorted)
    laser_w = np.where(laser < laser_sorted[first], laser + TICKS_PER_REV, laser)
    lo = int(laser_sorted[first])
    idx = np.rint((laser_w - lo) / step_ticks).astype(np.int64)
    n_rays = int(idx.max()) + 1
    out = np.full(n_rays, np.nan, dtype=np.float32)
    meters = raw.astype(np.float32) * np.float32(RANGE_UNIT_M)
    no_return = (raw == 0) | (meters >= INVALID_RANGE_M) | (meters > range_max_m)
    out[idx] = np.where(no_return, np.inf, meters)
    intensities = np.zeros(0, dtype=np.float32)
    if echoes:
        intensities = np.zeros(n_rays, dtype=np.float32)
        intensities[idx] = np.concatenate(echoes).astype(np.float32)
    if dt_point_ms is None:
        dt_point_ms = nominal_dt_ms
    sign = 1.0 if inverted else -1.0
    increment = float(ticks_to_rad(step_ticks))
    first_ray_rel_s = last_rel_s = 0.0
    if times_ms and sum(len(t) for t in times_ms) == len(idx):
        times = np.concatenate(times_ms)
        first_ray_rel_s = float(times[idx == 0][0]) / 1000.0
        last_rel_s = float(times.max()) / 1000.0
    return ScanFields(
        angle_min_rad=float(ticks_to_rad(lo)),
        angle_max_rad=float(ticks_to_rad(lo + (n_rays - 1) * step_ticks)),
        angle_increment_rad=increment,
        time_increment_s=sign * dt_point_ms / 1000.0,
        scan_time_s=dt_point_ms / 1000.0 * TICKS_PER_REV / step_ticks,
        ranges=out, intensities=intensities, ref_clock_ms=0 if ref is None else int(ref),
        first_ray_rel_s=first_ray_rel_s, last_point_rel_s=last_rel_s,
        n_returns=int(np.count_nonzero(np.isfinite(out))))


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

"""BreezySLAM / CoreSLAM .dat logs: one scan per line with raw wheel encoder ticks.

Tokens (../shared/data/SOURCES.md): [0] timestamp µs, [2] left and [3] right wheel ticks,
[24..24+n) ranges in mm (0 = no return). The exp1 robot (Steux & El Hamzaoui 2010): wheel
radius 77 mm, half axle 165 mm, 2000 ticks per wheel turn, Hokuyo URG-04LX (240°, 682
beams) 145 mm ahead of the axle, 70 rays at each edge ignored. (BreezySLAM writes wheel
degrees as ticks · 180 / 2000 but then sums both wheels without halving, which is the same
as 2000 ticks per turn in the textbook differential-drive formulas used here; the distance
travelled then agrees with scan matching.)
"""

from dataclasses import dataclass
import math
import pathlib

import numpy as np

from aslam_common import se2
from aslam_slam.datasets.log_quirks import (
    CUT_LAST_LINE,
    LogFormatError,
    SkippedLines,
    repair_stamps,
)
from aslam_slam.datasets.recording import OdometrySample, Recording, Scan

MAX_TICKS = 2 ** 53         # beyond this a float (and the odometry) loses whole ticks


@dataclass(frozen=True)
class BreezyRobot:
    """Geometry of the robot that recorded the log (defaults: exp1's Mines rover)."""

    wheel_radius_m: float = 0.077
    half_axle_m: float = 0.165
    ticks_per_turn: float = 2000.0
    laser_offset_m: float = 0.145
    n_beams: int = 682
    field_of_view_deg: float = 240.0
    edge_rays_ignored: int = 70
    range_max_m: float = 4.0                # nominal limit; longer values are kept
    first_range_token: int = 24
    clockwise_beams: bool = False           # True: beam 0 at +120° (reversed order)


def wheel_odometry(left_ticks, right_ticks, robot=BreezyRobot()):
    """Integrate differential-drive odometry from cumulative ticks; return (N, 3) poses."""
    to_rad = 2.0 * math.pi / robot.ticks_per_turn
    dl = np.diff(np.asarray(left_ticks, float)) * to_rad * robot.wheel_radius_m
    dr = np.diff(np.asarray(right_ticks, float)) * to_rad * robot.wheel_radius_m
    poses = [(0.0, 0.0, 0.0)]
    for a, b in zip(dl, dr):
        ds, dth = 0.5 * (a + b), (b - a) / (2.0 * robot.half_axle_m)
        poses.append(se2.compose(poses[-1], (ds * math.cos(dth / 2), ds * math.sin(dth / 2),
                                             dth)))
    return np.array(poses)


def _scan_line(tok, robot):
    """Return (stamp_s, left, right, ranges_m) of one line, or raise ValueError why not."""
    first, n = robot.first_range_token, robot.n_beams
    if len(tok) < first + n:
        raise ValueError(f'{len(tok)} tokens, need {first + n}')
    stamp_us, left, right = int(tok[0]), int(tok[2]), int(tok[3])
    if stamp_us < 0 or max(abs(left), abs(right)) > MAX_TICKS:
        raise ValueError('stamp or wheel ticks out of range')
    return stamp_us * 1e-6, left, right, np.asarray(tok[first:first + n], dtype=np.float32)


def read(path, robot=BreezyRobot(), name=None):
    """Read a BreezySLAM .dat log into a Recording; LogFormatError if it cannot be read.

    Lines that do not parse (wrong size, garbage) are skipped, stamps that step back are
    dropped and equal stamps re-spaced (log_quirks); ``notes`` counts all of it.
    """
    stamps, left, right, ranges, lines = [], [], [], [], []
    skipped = SkippedLines()
    try:
        with open(path, 'rt', errors='replace') as f:
            for number, line in enumerate(f, 1):
                tok = line.split()
                if not tok:
                    continue
                try:
                    t, a, b, r = _scan_line(tok, robot)
                except ValueError as exc:
                    reason = 'short line' if 'tokens' in str(exc) else 'unparsable'
                    skipped.add(number, reason if line.endswith('\n') else CUT_LAST_LINE)
                    continue
                stamps.append(t)
                left.append(a)
                right.append(b)
                ranges.append(r)
                lines.append(number)
    except OSError as exc:
        raise LogFormatError(f'{path}: cannot read: {exc.strerror or exc}') from None
    notes = {'format': 'breezy', **skipped.notes()}
    kept, new_stamps, repairs = repair_stamps(stamps, keep_backward=True)
    back = repairs.pop('backward_indices')
    notes.update(repairs)
    notes['backward_stamp_lines'] = [lines[k] for k in back[:10]]
    left = [left[k] for k in kept]
    right = [right[k] for k in kept]
    ranges = [ranges[k] for k in kept]
    n, edge = robot.n_beams, robot.edge_rays_ignored
    inc = math.radians(robot.field_of_view_deg) / (n - 1)
    half = math.radians(robot.field_of_view_deg) / 2.0
    scans = []
    for t, r in zip(new_stamps, ranges):
        r = r[::-1].copy() if robot.clockwise_beams else r.copy()
        with np.errstate(invalid='ignore'):
            invalid = ~(r >= 0.0)               # negative or nan: garbage
            r[r == 0.0] = np.inf                # Hokuyo 0 mm: no return
        r[invalid] = np.nan
        r /= np.float32(1000.0)
        r[:edge] = np.nan
        r[n - edge:] = np.nan
        longest = r[np.isfinite(r)]
        scans.append(Scan(float(t), r, -half, inc, 0.02,
                          max(robot.range_max_m, float(longest.max()) if longest.size else 0.0)))
    poses = wheel_odometry(left, right, robot) if scans else np.zeros((0, 3))
    odometry = [OdometrySample(float(t), tuple(p)) for t, p in zip(new_stamps, poses)]
    return Recording(name or pathlib.Path(path).name, scans, odometry, None,
                     (robot.laser_offset_m, 0.0, 0.0), notes)

"""CARMEN logs (.log, .clf, optionally gzipped): FLASER, ROBOTLASER1 and ODOM lines.

``FLASER n r1..rn x y theta odom_x odom_y odom_theta ipc_timestamp hostname logger_timestamp``
gives the laser pose (the log's own, possibly corrected, estimate) and the raw odometry pose.
``ROBOTLASER1`` carries its own beam geometry; ``ODOM x y theta tv rv accel ipc_t host t``
is odometry between scans. One source only: ODOM lines when the log has them (the laser
lines' odometry fields otherwise), since the two need not agree (Intel: up to 0.08 rad);
ODOM lines without a timestamp (Intel has 841 with 0) are skipped. FLASER beams span 180°
from −90°: 1° for 180 beams, 0.5° for 361 (an odd count includes both ends). Ranges at or
above ``no_return_m`` mean no return.
"""

import gzip
import math
import pathlib
import re
import zlib

import numpy as np

from aslam_common import se2
from aslam_slam.datasets.log_quirks import (
    CUT_LAST_LINE,
    LogFormatError,
    SkippedLines,
    repair_stamps,
)
from aslam_slam.datasets.recording import OdometrySample, Recording, Scan

_MESSAGE_NAME = re.compile(r'[A-Z][A-Z0-9_]*')
MIN_BEAMS = 2           # a one-beam FLASER has no angular increment
MAX_BEAMS = 100_000


class _BadLineError(ValueError):
    """One line that does not parse; the text is the reason counted in the notes."""


def _open(path):
    path = pathlib.Path(path)
    if path.suffix == '.gz':
        return gzip.open(path, 'rt', errors='replace')
    return open(path, 'rt', errors='replace')


def flaser_geometry(n_beams):
    """Return (angle_min, increment) of a FLASER scan with n >= 2 beams over 180°."""
    if n_beams < MIN_BEAMS:
        raise ValueError(f'a FLASER scan needs >= {MIN_BEAMS} beams, got {n_beams}')
    fov = math.pi
    increment = fov / (n_beams - 1) if n_beams % 2 else fov / n_beams
    return -math.pi / 2.0, increment


def _ranges(tokens, no_return_m):
    r = np.asarray(tokens, dtype=np.float32)
    with np.errstate(invalid='ignore'):
        r[r >= no_return_m] = np.inf
        r[~(r > 0.0)] = np.nan          # zero, negative and nan readings are invalid
    return r


def _finite(tokens, what):
    values = [float(v) for v in tokens]
    if not all(math.isfinite(v) for v in values):
        raise _BadLineError(f'non-finite {what}')
    return values


def _beam_count(token, available):
    n = int(token)
    if n < MIN_BEAMS:
        raise _BadLineError('fewer than 2 beams')
    if n > min(available, MAX_BEAMS):
        raise _BadLineError('fewer tokens than beams')
    return n


def _laser_line(tok, no_return_m, range_min_m):
    """Return (Scan, odometry pose, laser pose) of a FLASER or ROBOTLASER1 line."""
    if tok[0] == 'FLASER':
        n = _beam_count(tok[1], len(tok) - 9)
        ranges = _ranges(tok[2:2 + n], no_return_m)
        lx, ly, lth, ox, oy, oth = _finite(tok[2 + n:8 + n], 'pose')
        (stamp,) = _finite(tok[8 + n:9 + n], 'stamp')
        a0, inc = flaser_geometry(n)
        return Scan(stamp, ranges, a0, inc, range_min_m, no_return_m), (ox, oy, oth), \
            (lx, ly, lth)
    a0, _fov, inc, rmax = _finite(tok[2:6], 'beam geometry')
    if inc == 0.0 or rmax <= 0.0:
        raise _BadLineError('zero angle increment or range')
    n = _beam_count(tok[8], len(tok) - 9)
    rmax = min(no_return_m, rmax)
    ranges = _ranges(tok[9:9 + n], rmax)
    k = 9 + n
    remissions = int(tok[k])
    if remissions < 0:
        raise _BadLineError('negative remission count')
    k += 1 + remissions
    lx, ly, lth, rx, ry, rth = _finite(tok[k:k + 6], 'pose')
    if len(tok) < k + 12:
        raise _BadLineError('line cut short')
    (stamp,) = _finite(tok[k + 11:k + 12], 'stamp')
    return Scan(stamp, ranges, a0, inc, range_min_m, rmax), (rx, ry, rth), (lx, ly, lth)


def read(path, no_return_m=80.0, range_min_m=0.0, name=None):
    """Read a CARMEN log into a Recording; LogFormatError if the file cannot be read whole.

    Lines that do not parse are skipped, stamps that step back are dropped and equal stamps
    re-spaced (log_quirks); ``notes`` counts all of it.
    """
    scans, odometry, reference, laser_odometry, scan_lines = [], [], [], [], []
    skipped = SkippedLines()
    mount_x = 0.0
    number = 0
    try:
        with _open(path) as f:
            for number, line in enumerate(f, 1):
                tok = line.split()
                if not tok or tok[0].startswith('#'):
                    continue
                try:
                    kind = tok[0]
                    if kind == 'PARAM' and len(tok) >= 3 and tok[1] == 'robot_frontlaser_offset':
                        (mount_x,) = _finite(tok[2:3], 'laser offset')
                    elif kind in ('FLASER', 'ROBOTLASER1'):
                        scan, odom, laser = _laser_line(tok, no_return_m, range_min_m)
                        scans.append(scan)
                        laser_odometry.append(OdometrySample(scan.stamp_s, odom))
                        reference.append((scan.stamp_s, *laser))
                        scan_lines.append(number)
                    elif not _MESSAGE_NAME.fullmatch(kind):
                        raise _BadLineError('unparsable')     # other messages: not used here
                    elif kind == 'ODOM':
                        x, y, th, tv, rv = _finite(tok[1:6], 'odometry')
                        (stamp,) = _finite(tok[7:8], 'stamp')
                        if stamp <= 0.0:
                            raise _BadLineError('ODOM without timestamp')
                        odometry.append(OdometrySample(stamp, (x, y, th), (tv, 0.0, rv)))
                except (ValueError, IndexError) as exc:
                    reason = str(exc) if isinstance(exc, _BadLineError) else 'unparsable'
                    skipped.add(number, reason if line.endswith('\n') else CUT_LAST_LINE)
    except (EOFError, zlib.error, gzip.BadGzipFile) as exc:
        raise LogFormatError(f'{path}: truncated or corrupt after line {number}: '
                             f'{exc or type(exc).__name__}') from None
    except OSError as exc:
        raise LogFormatError(f'{path}: cannot read: {exc.strerror or exc}') from None
    notes = {'format': 'carmen', **skipped.notes()}
    kept, stamps, repairs = repair_stamps([s.stamp_s for s in scans], keep_backward=True)
    back = repairs.pop('backward_indices')
    notes.update(repairs)
    notes['backward_stamp_lines'] = [scan_lines[k] for k in back[:10]]
    scans = [scans[k] for k in kept]
    laser_odometry = [laser_odometry[k] for k in kept]
    reference = [reference[k] for k in kept]
    for k, t in enumerate(stamps):
        scans[k].stamp_s = laser_odometry[k].stamp_s = float(t)
        reference[k] = (float(t), *reference[k][1:])
    if odometry:
        kept, stamps, repairs = repair_stamps([o.stamp_s for o in odometry])
        repairs.pop('backward_indices')
        notes.update({f'odom_{k}': v for k, v in repairs.items()})
        odometry = [odometry[k] for k in kept]
        for sample, t in zip(odometry, stamps):
            sample.stamp_s = float(t)
    mount = (mount_x, 0.0, 0.0)
    ref = np.array(reference, dtype=float).reshape(-1, 4)
    if len(ref) and mount_x:
        # The log's poses are laser poses: bring them to the base (laser ⊕ mount⁻¹).
        inv = se2.inverse(mount)
        ref[:, 1:] = [se2.compose(tuple(p), inv) for p in ref[:, 1:]]
    return Recording(name or pathlib.Path(path).name, scans, odometry or laser_odometry,
                     ref if len(ref) else None, mount, notes)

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

import numpy as np

from aslam_common import se2
from aslam_slam.datasets.recording import OdometrySample, Recording, Scan


def _open(path):
    path = pathlib.Path(path)
    if path.suffix == '.gz':
        return gzip.open(path, 'rt', errors='replace')
    return open(path, 'rt', errors='replace')


def flaser_geometry(n_beams):
    """Return (angle_min, increment) of a FLASER scan with n beams over 180°."""
    fov = math.pi
    increment = fov / (n_beams - 1) if n_beams % 2 else fov / n_beams
    return -math.pi / 2.0, increment


def _ranges(tokens, no_return_m):
    r = np.asarray(tokens, dtype=np.float32)
    r[r >= no_return_m] = np.inf
    r[r <= 0.0] = np.nan
    return r


def read(path, no_return_m=80.0, range_min_m=0.0, name=None):
    """Read a CARMEN log into a Recording (bad lines are counted in notes, not raised)."""
    scans, odometry, reference, laser_odometry = [], [], [], []
    unstamped = 0
    mount_x = 0.0
    bad = 0
    with _open(path) as f:
        for line in f:
            tok = line.split()
            if not tok or tok[0].startswith('#'):
                continue
            try:
                kind = tok[0]
                if kind == 'PARAM' and len(tok) >= 3 and tok[1] == 'robot_frontlaser_offset':
                    mount_x = float(tok[2])
                elif kind == 'FLASER':
                    n = int(tok[1])
                    ranges = _ranges(tok[2:2 + n], no_return_m)
                    lx, ly, lth, ox, oy, oth = (float(v) for v in tok[2 + n:8 + n])
                    stamp = float(tok[8 + n])
                    a0, inc = flaser_geometry(n)
                    scans.append(Scan(stamp, ranges, a0, inc, range_min_m, no_return_m))
                    laser_odometry.append(OdometrySample(stamp, (ox, oy, oth)))
                    reference.append((stamp, lx, ly, lth))
                elif kind == 'ROBOTLASER1':
                    a0, fov, inc, rmax = (float(v) for v in tok[2:6])
                    n = int(tok[8])
                    ranges = _ranges(tok[9:9 + n], min(no_return_m, rmax))
                    k = 9 + n
                    k += 1 + int(tok[k])            # remissions
                    lx, ly, lth, rx, ry, rth = (float(v) for v in tok[k:k + 6])
                    stamp = float(tok[k + 11])
                    scans.append(Scan(stamp, ranges, a0, inc, range_min_m, min(no_return_m, rmax)))
                    laser_odometry.append(OdometrySample(stamp, (rx, ry, rth)))
                    reference.append((stamp, lx, ly, lth))
                elif kind == 'ODOM':
                    x, y, th, tv, rv = (float(v) for v in tok[1:6])
                    stamp = float(tok[7])
                    if stamp <= 0.0:
                        unstamped += 1
                    else:
                        odometry.append(OdometrySample(stamp, (x, y, th), (tv, 0.0, rv)))
            except (ValueError, IndexError):
                bad += 1
    mount = (mount_x, 0.0, 0.0)
    ref = np.array(reference, dtype=float).reshape(-1, 4)
    if len(ref) and mount_x:
        # The log's poses are laser poses: bring them to the base (laser ⊕ mount⁻¹).
        inv = se2.inverse(mount)
        ref[:, 1:] = [se2.compose(tuple(p), inv) for p in ref[:, 1:]]
    # Lines are in recording order; a few stamps in real logs step back by ~0.1 s (Intel:
    # 4). Sorting would swap scans, so stamps are nudged forward instead.
    repaired = 0
    for k in range(1, len(scans)):
        if scans[k].stamp_s <= scans[k - 1].stamp_s:
            scans[k].stamp_s = scans[k - 1].stamp_s + 1e-3
            if len(ref) == len(scans):
                ref[k, 0] = scans[k].stamp_s
            repaired += 1
    odometry = odometry or laser_odometry
    odometry.sort(key=lambda o: o.stamp_s)
    return Recording(name or pathlib.Path(path).name, scans, odometry,
                     ref if len(ref) else None, mount,
                     {'bad_lines': bad, 'format': 'carmen', 'repaired_stamps': repaired,
                      'unstamped_odom': unstamped})

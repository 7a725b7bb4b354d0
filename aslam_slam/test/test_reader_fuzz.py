"""Fuzzed CARMEN and BreezySLAM logs: a Recording or a LogFormatError, nothing else, quickly.

Cuts, byte flips, random lines and random token values; a parsed result must hold only
finite, strictly increasing scan stamps and finite odometry (what SLAM relies on).
"""

import gzip
import math
import time

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import numpy as np

from aslam_slam.datasets import breezy, carmen
from aslam_slam.datasets.log_quirks import LogFormatError
from aslam_slam.datasets.recording import Recording
from aslam_testing import SHARED

FUZZ = settings(max_examples=120, deadline=None,
                suppress_health_check=[HealthCheck.too_slow,
                                       HealthCheck.function_scoped_fixture])
TOKENS = st.sampled_from(['FLASER', 'ODOM', 'ROBOTLASER1', 'PARAM', 'robot_frontlaser_offset',
                          '0', '1', '2', '-1', '3', '180', '1e308', '-1e308', 'nan', 'inf',
                          '-inf', '0.5', '12.25', 'host', '#', '\x00', 'é', '99999999999'])
LINES = st.lists(st.lists(TOKENS, max_size=14).map(' '.join), max_size=4)
FLIPS = st.lists(st.tuples(st.integers(0, 100_000), st.integers(0, 255)), max_size=8)


def _carmen_text():
    lines = ['# a comment', 'PARAM robot_frontlaser_offset 0.1 host 0']
    for k in range(6):
        ranges = ' '.join(f'{2.0 + 0.01 * b:.2f}' for b in range(9))
        t = 1.0 + 0.5 * k
        lines.append(f'ODOM {0.1 * k} 0 0 0.2 0 0 {t - 0.2} host {t - 0.2}')
        lines.append(f'FLASER 9 {ranges} {0.1 * k} 0 0 {0.1 * k} 0 0 {t} host {t}')
    lines.append('ROBOTLASER1 0 -1.0 2.0 0.5 10.0 0.01 0 5 1 2 3 4 5 0 '
                 '1.2 0.0 0.0 1.0 0.0 0.0 0 0 0 0 0 9.5 host 9.5')
    return ('\n'.join(lines) + '\n').encode()


def _mutate(data, cut, flips, extra_lines, where):
    data = bytearray(data[:int(len(data) * cut)])
    for pos, value in flips:
        if data:
            data[pos % len(data)] = value
    text = bytes(data).split(b'\n')
    for line in extra_lines:
        text.insert(where % (len(text) + 1), line.encode('utf-8', 'replace'))
    return b'\n'.join(text)


def _check(rec):
    assert isinstance(rec, Recording)
    stamps = np.array([s.stamp_s for s in rec.scans], dtype=float)
    assert np.all(np.isfinite(stamps)) and np.all(np.diff(stamps) > 0), stamps
    for s in rec.scans:
        assert len(s.ranges_m) >= 2 and math.isfinite(s.angle_increment_rad)
        assert s.angle_increment_rad != 0.0 and math.isfinite(s.angle_min_rad)
    for o in rec.odometry:
        assert math.isfinite(o.stamp_s) and all(math.isfinite(v) for v in o.pose)
    odom = [o.stamp_s for o in rec.odometry]
    assert odom == sorted(odom)


@FUZZ
@given(cut=st.floats(0.0, 1.0), flips=FLIPS, extra=LINES, where=st.integers(0, 100),
       compress=st.booleans(), cut_compressed=st.floats(0.2, 1.0))
def test_fuzz_carmen_reader(tmp_path, cut, flips, extra, where, compress, cut_compressed):
    data = _mutate(_carmen_text(), cut, flips, extra, where)
    path = tmp_path / ('f.log.gz' if compress else 'f.log')
    if compress:
        packed = gzip.compress(data)
        data = packed[:max(1, int(len(packed) * cut_compressed))]
    path.write_bytes(data)
    t0 = time.monotonic()
    try:
        rec = carmen.read(path)
    except LogFormatError as exc:
        assert 'f.log' in str(exc), exc
    else:
        _check(rec)
    assert time.monotonic() - t0 < 2.0


def _breezy_text():
    with open(SHARED / 'data' / 'logs' / 'exp1.dat', 'rb') as f:
        return b''.join(f.readline() for _ in range(4))


BREEZY_SEED = _breezy_text()
NUMBERS = st.sampled_from(['0', '-1', '-5000', '1e9', 'nan', 'inf', '99999999999999999999999',
                           'x', '4000', '1.5'])


@FUZZ
@given(cut=st.floats(0.0, 1.0), flips=FLIPS, extra=LINES, where=st.integers(0, 10),
       values=st.lists(st.tuples(st.integers(0, 3000), NUMBERS), max_size=6))
def test_fuzz_breezy_reader(tmp_path, cut, flips, extra, where, values):
    tokens = BREEZY_SEED.split(b' ')
    for pos, value in values:
        tokens[pos % len(tokens)] = value.encode()
    data = _mutate(b' '.join(tokens), cut, flips, extra, where)
    path = tmp_path / 'f.dat'
    path.write_bytes(data)
    t0 = time.monotonic()
    try:
        rec = breezy.read(path)
    except LogFormatError as exc:
        assert 'f.dat' in str(exc), exc
    else:
        _check(rec)
    assert time.monotonic() - t0 < 2.0

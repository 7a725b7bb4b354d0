"""Real logs' quirks: bad lines, stamps that step back or repeat, cut files (issues 21, 22)."""

import gzip
import json
import subprocess
import sys

import numpy as np
import pytest

from aslam_slam.datasets import breezy, carmen
from aslam_slam.datasets.log_quirks import LogFormatError, backward_steps, respace_equal_stamps
from aslam_testing import SHARED, executable

LOGS = SHARED / 'data' / 'logs'


def _flaser(stamp, n=180, r='2.0', x=0.0):
    return (f'FLASER {n} {" ".join([r] * n)} {x} 0 0 {x} 0 0 {stamp} host {stamp}\n')


def _offline(*args):
    exe = executable('aslam_slam', 'offline_slam')
    return subprocess.run([sys.executable, str(exe), *args], capture_output=True, text=True,
                          timeout=110)


def _one_line(proc, after_progress=False):
    """Return the one error line (the last, after progress lines if it got that far)."""
    lines = proc.stderr.strip().splitlines()
    assert 'Traceback' not in proc.stderr and lines, proc.stderr
    if not after_progress:
        assert len(lines) == 1, proc.stderr
    return lines[-1]


def test_stamps_stepping_back_drop_the_fewest_samples():
    assert backward_steps([1, 2, 3, 2.5, 4]).tolist() == [0, 0, 0, 1, 0]   # the later one
    # one stamp far ahead drops itself, not the rest of the log
    assert backward_steps([1, 2, 3, 100, 4, 5, 6]).tolist() == [0, 0, 0, 1, 0, 0, 0]
    # one stamp far behind (Intel has an ODOM stamp of 6e-62 in the middle)
    assert backward_steps([1, 2, 1e-62, 3, 4]).tolist() == [0, 0, 1, 0, 0]
    assert backward_steps([5.0, 5.0, 5.0]).tolist() == [0, 0, 0]      # equal is not back


def test_equal_stamps_are_respaced_between_distinct_ones():
    t, changed = respace_equal_stamps([0.0, 1.0, 1.0, 1.0, 1.0, 2.0, 3.0, 3.0])
    assert changed == 4
    np.testing.assert_allclose(t, [0.0, 1.0, 1.25, 1.5, 1.75, 2.0, 3.0, 3.5])  # last: mean period
    assert np.all(np.diff(t) > 0)


def test_carmen_reader_skips_one_beam_garbage_and_non_finite_lines(tmp_path):
    log = tmp_path / 'bad.log'
    log.write_text(_flaser(1.0) + 'FLASER 1 2.0 0 0 0 0 0 0 1.5 host 1.5\n'
                   + 'FLASER 0 0 0 0 0 0 0 1.6 host 1.6\n' + _flaser('nan') + _flaser('inf')
                   + _flaser(2.0).replace('0.0 0 0 0.0 0 0', 'nan 0 0 0.0 0 0')
                   + 'FLASER 180 \x00\x01garbage\n' + 'ODOM 1 2 x 0 0 0 3.0 host 3.0\n'
                   + 'FLASER -5 1 2 3\n' + _flaser(3.0) + _flaser(4.0)[:100])
    rec = carmen.read(log)
    assert [s.stamp_s for s in rec.scans] == [1.0, 3.0]
    n = rec.notes
    assert n['skipped_lines'] == 9 and n['skipped_line_numbers'] == [2, 3, 4, 5, 6, 7, 8, 9, 11]
    assert n['skip_reasons'] == {'fewer than 2 beams': 3, 'non-finite stamp': 2,
                                 'non-finite pose': 1, 'fewer tokens than beams': 1,
                                 'unparsable': 1, 'last line cut (file truncated?)': 1}


def test_carmen_reader_repairs_duplicated_and_backward_stamps(tmp_path):
    log = tmp_path / 'stamps.log'
    stamps = [1.0, 2.0, 2.0, 2.0, 3.0, 2.5, 4.0, 4.0]   # quantized, then one steps back
    # the scan stepping back keeps its data: its stamp moves up to 3.0, then is re-spaced
    log.write_text(''.join(_flaser(t, x=0.1 * k) for k, t in enumerate(stamps)))
    rec = carmen.read(log)
    got = [s.stamp_s for s in rec.scans]
    assert got == pytest.approx([1.0, 2.0, 2 + 1 / 3, 2 + 2 / 3, 3.0, 3.5, 4.0, 4.5])
    assert rec.notes['backward_stamps'] == 1 and rec.notes['backward_stamp_lines'] == [6]
    assert rec.notes['respaced_stamps'] == 4
    # the laser lines' odometry and reference poses move with their scans
    assert [o.stamp_s for o in rec.odometry] == pytest.approx(got)
    assert rec.reference[:, 0].tolist() == pytest.approx(got)
    assert rec.reference[5, 1] == pytest.approx(0.5)        # the kept scan of line 6


def test_a_cut_gz_log_is_an_error_naming_the_file_and_line(tmp_path):
    text = ''.join(_flaser(float(k)) for k in range(400))
    cut = tmp_path / 'cut.log.gz'
    whole = gzip.compress(text.encode())
    cut.write_bytes(whole[:len(whole) // 2])
    with pytest.raises(LogFormatError, match=r'cut\.log\.gz: truncated or corrupt after line'):
        carmen.read(cut)
    not_gzip = tmp_path / 'plain.log.gz'
    not_gzip.write_text(text)
    with pytest.raises(LogFormatError, match='plain.log.gz'):
        carmen.read(not_gzip)
    with pytest.raises(LogFormatError, match='missing.log'):
        carmen.read(tmp_path / 'missing.log')


def test_breezy_reader_skips_short_lines_and_repairs_stamps(tmp_path):
    exp1 = (LOGS / 'exp1.dat').read_text().splitlines()
    lines = exp1[:6]
    lines.insert(2, lines[1])                  # a duplicated line (same stamp)
    lines.insert(4, '12 0 5 6 7')              # garbage: a one-beam line
    back = lines[5].split()
    back[0] = str(int(lines[3].split()[0]) - 1000)
    lines[5] = ' '.join(back)                  # a stamp stepping back
    lines.append(exp1[6][:len(exp1[6]) // 2])  # the file cut mid-line
    dat = tmp_path / 'quirks.dat'
    dat.write_text('\n'.join(lines))
    rec = breezy.read(dat)
    n = rec.notes
    assert n['skipped_lines'] == 2 and n['skipped_line_numbers'] == [5, 9]
    assert n['skip_reasons'] == {'short line': 1, 'last line cut (file truncated?)': 1}
    assert n['backward_stamps'] == 1 and n['backward_stamp_lines'] == [6]
    assert n['respaced_stamps'] == 2
    stamps = [s.stamp_s for s in rec.scans]
    assert len(stamps) == 7 and np.all(np.diff(stamps) > 0)
    assert [o.stamp_s for o in rec.odometry] == stamps


def test_quantized_stamps_of_a_real_log_are_respaced_within_their_quantum(tmp_path):
    """MIT CSAIL with its stamps floored to whole seconds: ~5 scans share each stamp."""
    true, lines = [], []
    with open(LOGS / 'mit-csail.clf') as f:
        for line in f:
            if line.startswith('FLASER') and len(lines) < 300:
                tok = line.split()
                true.append(float(tok[-3]))
                tok[-3] = tok[-1] = str(float(int(true[-1])))
                lines.append(' '.join(tok) + '\n')
    log = tmp_path / 'quantized.clf'
    log.write_text(''.join(lines))
    rec = carmen.read(log)
    got = np.array([s.stamp_s for s in rec.scans])
    assert len(got) == 300 and np.all(np.diff(got) > 0)
    assert rec.notes['respaced_stamps'] > 200 and rec.notes['backward_stamps'] == 0
    err = np.abs(got - np.array(true))
    assert err.max() < 1.0 and np.median(err) < 0.15, (err.max(), np.median(err))


def test_real_logs_quirks_as_the_readers_report_them():
    intel = carmen.read(LOGS / 'intel-corrected.log.gz').notes
    assert intel['skipped_lines'] == 841 and intel['backward_stamps'] == 4
    assert intel['respaced_stamps'] == 4      # the 4 that stepped back, kept
    assert intel['odom_backward_stamps'] == 854 and intel['odom_respaced_stamps'] == 2459
    csail = carmen.read(LOGS / 'mit-csail.clf').notes
    assert csail['skipped_lines'] == csail['backward_stamps'] == csail['respaced_stamps'] == 0
    exp1 = breezy.read(LOGS / 'exp1.dat').notes
    assert exp1['skipped_lines'] == exp1['backward_stamps'] == exp1['respaced_stamps'] == 0


def test_offline_slam_reports_quirks_in_one_warning_and_report_json(tmp_path):
    lines = []
    with open(LOGS / 'mit-csail.clf') as f:
        for line in f:
            if line.startswith('FLASER'):
                lines.append(line)
            if len(lines) == 30:
                break
    tok = lines[10].split()
    tok[-3] = tok[-1] = lines[9].split()[-3]      # a duplicated stamp
    lines[10] = ' '.join(tok) + '\n'
    tok = lines[20].split()
    tok[-3] = str(float(tok[-3]) - 5.0)           # a stamp stepping back
    lines[20] = ' '.join(tok) + '\n'
    lines[5:5] = ['FLASER 1 2.0 0 0 0 0 0 0 1.5 host 1.5\n', 'garbage line\n']
    log = tmp_path / 'quirky.clf'
    log.write_text(''.join(lines))
    out = tmp_path / 'out'
    run = _offline('--carmen', str(log), '--out', str(out), '--no-global-pass')
    assert run.returncode == 0, run.stderr
    warning = [w for w in run.stderr.splitlines() if 'warning' in w]
    assert len(warning) == 1 and 'quirky.clf' in warning[0], run.stderr
    assert '2 line(s) skipped' in warning[0] and 'first at line(s) 6, 7' in warning[0]
    assert '1 scan stamp(s) stepped back: moved up to the one before' in warning[0]
    report = json.loads((out / 'report.json').read_text())
    assert report['skipped_lines'] == 2 and report['skipped_line_numbers'] == [6, 7]
    assert report['skip_reasons'] == {'fewer than 2 beams': 1, 'unparsable': 1}
    assert report['backward_stamps'] == 1 and report['backward_stamp_lines'] == [23]
    assert report['respaced_stamps'] == 2 and report['scans'] == 30


@pytest.mark.parametrize('content, expected', [
    ('FLASER 1 2.0 0 0 0 0 0 0 1.0 host 1.0\n', 'no scans (1 line(s) skipped (1 fewer than'),
    (''.join(_flaser('nan') for _ in range(20)), 'no scans (20 line(s) skipped (20 non-finite'),
    (''.join(_flaser(float(k), r='0') for k in range(20)), 'none of its 20 scans has enough'),
    ('', 'the recording has no scans'),
])
def test_offline_slam_bad_logs_exit_2_with_one_line(tmp_path, content, expected):
    log = tmp_path / 'bad.log'
    log.write_text(content)
    run = _offline('--carmen', str(log), '--out', str(tmp_path / 'out'))
    assert run.returncode == 2, run.stderr
    line = _one_line(run, after_progress='none of its' in expected)
    assert 'bad.log' in line and expected in line, line


def test_offline_slam_cut_gz_and_bad_options_exit_2_with_one_line(tmp_path):
    raw = (LOGS / 'intel-corrected.log.gz').read_bytes()
    cut = tmp_path / 'intel-cut.log.gz'
    cut.write_bytes(raw[:len(raw) // 2])
    run = _offline('--carmen', str(cut), '--out', str(tmp_path / 'out'))
    assert run.returncode == 2
    line = _one_line(run)
    assert 'intel-cut.log.gz: truncated or corrupt after line' in line, line
    run = _offline('--breezy', str(tmp_path / 'none.dat'), '--out', str(tmp_path / 'out'))
    assert run.returncode == 2 and 'none.dat' in _one_line(run)
    run = _offline('--carmen', str(cut))
    assert run.returncode == 2 and '--out' in _one_line(run)
    run = _offline('--carmen', str(cut), '--out', str(tmp_path / 'out'), '--first', '-3')
    assert run.returncode == 2 and '--first: must be >= 0' in _one_line(run)

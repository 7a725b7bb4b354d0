"""What real logs get wrong, found and repaired the same way by every text-log reader.

- Lines that do not parse (garbage, a one-beam scan, a non-finite stamp or pose) are skipped
  and counted by reason, with the first few line numbers (:class:`SkippedLines`); a bad last
  line without its newline is counted as a cut one (a text file cut short).
- Stamps that step back (Intel: 4 scans up to 0.86 s behind the one before): a scan keeps
  its data and its stamp is moved up to the one before (then re-spaced with it, below):
  dropping scans of a sparse log widens the gap the registration has to bridge (Intel from
  scans alone went from 0.14 m to 11 m with those 4 scans dropped). Odometry samples that
  step back are dropped instead: the fewest that leave the rest in order, so one stamp far
  ahead drops itself, not the rest of the log.
- Runs of equal stamps (duplicated or quantized clocks: hundreds of scans on one stamp) are
  re-spaced evenly between that stamp and the next distinct one (the last run at the mean
  period before it), so time increases strictly and the odometry can be interpolated.

A file that cannot be read to its end (a cut ``.gz``) is a :class:`LogFormatError` naming
the file and the last line read: no partial result is returned. To use the lines before the
cut, decompress what is there (``zcat LOG.gz > LOG``; gzip reports the cut) and read that.
"""

import bisect

import numpy as np

FIRST_LINES_KEPT = 10
CUT_LAST_LINE = 'last line cut (file truncated?)'    # the reason for a bad unterminated line


class LogFormatError(ValueError):
    """A log file that cannot be read as its format (the message names the file)."""


class SkippedLines:
    """Count skipped lines by reason; keep the first few line numbers."""

    def __init__(self):
        self.count = 0
        self.reasons = {}
        self.first_lines = []

    def add(self, line_number, reason):
        self.count += 1
        self.reasons[reason] = self.reasons.get(reason, 0) + 1
        if len(self.first_lines) < FIRST_LINES_KEPT:
            self.first_lines.append(int(line_number))

    def notes(self):
        return {'skipped_lines': self.count, 'skipped_line_numbers': list(self.first_lines),
                'skip_reasons': dict(self.reasons)}


def backward_steps(stamps_s):
    """Return a bool mask of the fewest samples to drop so the kept stamps never step back.

    The kept samples are a longest non-decreasing subsequence (patience sorting, from the
    end, so that of two equally long choices the later, stepping-back sample is dropped);
    one stamp far ahead of the rest drops itself, not everything after it.
    """
    t = -np.asarray(stamps_s, dtype=float)[::-1]    # non-decreasing kept = non-increasing t
    tails, tail_index = [], []          # smallest last value of a kept run of each length
    parent = np.full(t.size, -1, dtype=np.int64)
    for k, value in enumerate(t):
        j = bisect.bisect_right(tails, value)
        if j:
            parent[k] = tail_index[j - 1]
        if j == len(tails):
            tails.append(value)
            tail_index.append(k)
        else:
            tails[j], tail_index[j] = value, k
    drop = np.ones(t.size, dtype=bool)
    k = tail_index[-1] if tail_index else -1
    while k >= 0:
        drop[k] = False
        k = parent[k]
    return drop[::-1].copy()


def respace_equal_stamps(stamps_s):
    """Return (new stamps, how many changed): runs of equal stamps spread to the next one.

    Stamps must not step back (drop those first). A run of n equal stamps t0 followed by t1
    becomes t0 + i (t1 - t0) / n; the last run is spaced at the mean period of the stamps
    before it (1 ms if there is none).
    """
    t = np.asarray(stamps_s, dtype=float).copy()
    if t.size < 2:
        return t, 0
    changed = 0
    k = 0
    while k < t.size:
        j = k + 1
        while j < t.size and t[j] == t[k]:
            j += 1
        run = j - k
        if run > 1:
            # the last run: the mean period of everything before it (1 ms if nothing is)
            step = (t[j] - t[k]) / run if j < t.size else (
                (t[k] - t[0]) / k if k and t[k] > t[0] else 1e-3)
            t[k + 1:j] = t[k] + step * np.arange(1, run)
            changed += run - 1
        k = j
    return t, changed


def repair_stamps(stamps_s, keep_backward=False):
    """Return (kept index array, their repaired stamps, notes dict) for one stream of stamps.

    keep_backward (scans): a stamp behind the one before is moved up to it instead of its
    sample being dropped; notes['backward_indices'] lists the samples concerned either way.
    """
    t = np.asarray(stamps_s, dtype=float)
    if keep_backward:
        back = np.zeros(t.size, dtype=bool)
        if t.size:
            back[1:] = t[1:] < np.maximum.accumulate(t)[:-1]
        kept = np.arange(t.size)
        new, respaced = respace_equal_stamps(np.maximum.accumulate(t) if t.size else t)
    else:
        back = backward_steps(t)
        kept = np.flatnonzero(~back)
        new, respaced = respace_equal_stamps(t[kept])
    return kept, new, {'backward_stamps': int(back.sum()), 'respaced_stamps': int(respaced),
                       'backward_indices': np.flatnonzero(back)}


def summary(notes):
    """Return one line saying what a reader skipped or repaired, or '' if nothing."""
    parts = []
    skipped = notes.get('skipped_lines', 0)
    if skipped:
        reasons = ', '.join(f'{n} {why}' for why, n in notes.get('skip_reasons', {}).items())
        first = ', '.join(str(n) for n in notes.get('skipped_line_numbers', []))
        parts.append(f'{skipped} line(s) skipped ({reasons}; first at line(s) {first})')
    for key, what in (('backward_stamps', 'scan stamp(s) stepped back: moved up to the one '
                                          'before'),
                      ('respaced_stamps', 'scan stamp(s) re-spaced: duplicated or quantized'),
                      ('odom_backward_stamps', 'odometry sample(s) dropped: stamp stepped back'),
                      ('odom_respaced_stamps', 'odometry stamp(s) re-spaced')):
        if notes.get(key):
            parts.append(f'{notes[key]} {what}')
    return '; '.join(parts)

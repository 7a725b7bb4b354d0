"""Run jobs in a pool of worker processes, one fresh process per job, at most N at a time.

A fresh forked process per job (not a reused pool worker) is what isolates runs: a run that
crashes the interpreter or hangs takes only its own process down. Each child leaves the
terminal's process group, so Ctrl-C reaches the parent alone, which then kills the running
children (the whole group: anything a run started too) and returns what finished. A job past
its timeout is killed and becomes a TIMEOUT row; a child that dies without an outcome is a
CRASHED row carrying the last line of its sweep.log.
"""

import collections
from dataclasses import dataclass
import multiprocessing
import multiprocessing.connection
import os
import pathlib
import signal
import time

from aslam_eval.sweeps import worker

POLL_S = 1.0      # longest wait between checks of running jobs' deadlines
REAP_S = 5.0      # how long a child that sent its outcome may take to exit


@dataclass
class _Running:
    job: object
    process: multiprocessing.Process
    conn: multiprocessing.connection.Connection
    started: float


def _child(job, conn, runner):
    os.setpgrp()                                   # out of the terminal's Ctrl-C
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)   # not the parent's clean-stop handler
    try:
        conn.send(worker.execute(job, runner))
    finally:
        conn.close()


def _kill_group(process):
    """SIGKILL the child's process group (it and whatever it started), or the child alone."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        process.kill()
    process.join(REAP_S)


def log_tail(run_dir):
    """Return the last non-empty line of run_dir/sweep.log ('' when there is none)."""
    try:
        text = (pathlib.Path(run_dir) / 'sweep.log').read_text(encoding='utf-8',
                                                               errors='replace')
    except OSError:
        return ''
    lines = [s.strip() for s in text.splitlines() if s.strip()]
    return lines[-1] if lines else ''


def death_message(exitcode, run_dir):
    """Say how a child died without an outcome, with its log's last line."""
    if exitcode is not None and exitcode < 0:
        try:
            how = f'killed by {signal.Signals(-exitcode).name}'
        except ValueError:
            how = f'killed by signal {-exitcode}'
    else:
        how = f'exited with code {exitcode}'
    tail = log_tail(run_dir)
    return f'worker process {how}' + (f': {tail}' if tail else '')


def _receive(r):
    """Return the outcome r's child sent, or None (nothing sent, or the pipe broke)."""
    if not r.conn.poll():
        return None
    try:
        return r.conn.recv()
    except (EOFError, OSError):
        return None


def _finish(r, now, timeout_s):
    """Return r's outcome if it has ended (or overran), else None."""
    outcome = _receive(r)
    if outcome is not None:
        r.process.join(REAP_S)
        if r.process.is_alive():
            _kill_group(r.process)
        return outcome
    if r.process.is_alive():
        if timeout_s and now - r.started > timeout_s:
            _kill_group(r.process)
            return {'status': worker.TIMEOUT, 'report': None, 'wall_s': now - r.started,
                    'message': f'killed after the {timeout_s:g} s job timeout'}
        return None
    r.process.join()
    outcome = _receive(r)         # sent just after the first look, then exited
    if outcome is not None:
        return outcome
    return {'status': worker.CRASHED, 'report': None, 'wall_s': now - r.started,
            'message': death_message(r.process.exitcode, r.job.run_dir)}


def run(jobs, on_result, processes, timeout_s=None, runner=None):
    """Run every Job; call on_result(job, outcome) in this process as each one ends.

    processes: how many jobs run at once; timeout_s: wall seconds per job (None: no limit);
    runner: the function a job dict is given to (default aslam_eval.batch.run_job, imported
    here once so every forked child has it loaded). Ctrl-C kills the running jobs and
    re-raises KeyboardInterrupt after the finished ones were passed to on_result.
    """
    runner = runner or worker.default_runner()
    ctx = multiprocessing.get_context('fork')
    pending = collections.deque(jobs)
    running = []
    try:
        while pending or running:
            while pending and len(running) < max(1, processes):
                job = pending.popleft()
                job.run_dir.mkdir(parents=True, exist_ok=True)
                parent_end, child_end = ctx.Pipe(duplex=False)
                p = ctx.Process(target=_child, args=(job.job, child_end, runner),
                                name=f'sweep {job.id}', daemon=False)
                p.start()
                child_end.close()
                running.append(_Running(job, p, parent_end, time.monotonic()))
            now = time.monotonic()
            wait_s = POLL_S
            if timeout_s:
                wait_s = min([wait_s] + [max(0.01, r.started + timeout_s - now)
                                         for r in running])
            multiprocessing.connection.wait(
                [r.conn for r in running] + [r.process.sentinel for r in running], wait_s)
            now = time.monotonic()
            still = []
            for r in running:
                outcome = _finish(r, now, timeout_s)
                if outcome is None:
                    still.append(r)
                    continue
                r.conn.close()
                on_result(r.job, outcome)
            running = still
    except KeyboardInterrupt:
        for r in running:
            _kill_group(r.process)
            r.conn.close()
        raise

"""What one worker process does with one job: run it, its output into the run's sweep.log.

Shared by the process pool and the Ray backend, so a job gives the same row either way.
run_job's own failures come back as an outcome, never as an exception: bad input
(ValueError) is status ERROR, any other exception CRASHED, both with the error's line
('ValueError: …', the last line of its traceback).
"""

import contextlib
import os
import pathlib
import sys
import time
import traceback

ERROR = 'ERROR'        # run_job refused the job (bad input: ValueError)
CRASHED = 'CRASHED'    # run_job raised, or its process died
TIMEOUT = 'TIMEOUT'    # the job ran past --job-timeout and was killed


def default_runner():
    """Return aslam_eval.batch.run_job (imported here so a sweep can start without it)."""
    from aslam_eval.batch import run_job
    return run_job


def error_line(exc):
    """Return the exception's line of a traceback, on one line: 'ValueError: no such map'.

    A message of several lines (a YAML parser's, with its caret) keeps its first, then ' …'.
    """
    lines = [s.strip() for s in str(exc).splitlines() if s.strip()]
    if not lines:
        return type(exc).__name__
    return f'{type(exc).__name__}: {lines[0]}' + (' …' if len(lines) > 1 else '')


@contextlib.contextmanager
def output_to(path):
    """Send this process's output to path, then back.

    Both levels: file descriptors 1 and 2 (C code, child processes) and sys.stdout/stderr
    (which a host such as pytest may have pointed elsewhere).
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    saved_fds = os.dup(1), os.dup(2)
    saved_streams = sys.stdout, sys.stderr
    with open(path, 'a', encoding='utf-8', buffering=1) as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        sys.stdout = sys.stderr = log
        try:
            yield
        finally:
            log.flush()
            sys.stdout, sys.stderr = saved_streams
            os.dup2(saved_fds[0], 1)
            os.dup2(saved_fds[1], 2)
            os.close(saved_fds[0])
            os.close(saved_fds[1])


def execute(job, runner=None):
    """Run one job dict; return {'status', 'report' (dict or None), 'message', 'wall_s'}."""
    t0 = time.monotonic()
    runner = runner or default_runner()
    report, status, message = None, None, ''
    with output_to(pathlib.Path(job['out']) / 'sweep.log'):
        try:
            report = runner(dict(job))
        except ValueError as exc:
            print(f'{type(exc).__name__}: {exc}')          # the whole message, in sweep.log
            status, message = ERROR, error_line(exc)
        except Exception as exc:  # noqa: BLE001 (any failure of one run is that run's row)
            traceback.print_exc()
            status, message = CRASHED, error_line(exc)
    if report is not None and not isinstance(report, dict):
        report, status, message = None, CRASHED, f'run_job returned {type(report).__name__}'
    if report is not None:
        status, message = report.get('status'), report.get('message', '')
    return {'status': status, 'report': report, 'message': message,
            'wall_s': time.monotonic() - t0}

"""The process pool: one process per job, timeouts, crashes, exceptions and Ctrl-C isolated.

The runners here stand for run_job misbehaving in each way a real run can (hang, die, raise);
the sweep must turn each into its own row and carry on with the others.
"""

import json
import os
import pathlib
import signal
import subprocess
import time

import pytest

from aslam_eval.sweeps import jobs, pool, worker


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie not yet reaped by its (killed) parent counts as gone
    try:
        return pathlib.Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z'
    except OSError:
        return False


def _ok(job):
    out = pathlib.Path(job['out'])
    report = {'world': job['world'], 'strategy': job['strategy'], 'seed': job['seed'],
              'status': 'DONE', 'coverage_pct': 90.0 + job['seed']}
    (out / 'report.json').write_text(json.dumps(report))
    print('a run writes to stdout')
    return report


def _misbehave(job):
    """Return for seed 0; seed 1 hangs with a child of its own, 2 dies, 3 raises, 4: bad input."""
    seed = job['seed']
    out = pathlib.Path(job['out'])
    if seed == 1:
        child = subprocess.Popen(['sleep', '120'])
        (out / 'grandchild.pid').write_text(str(child.pid))
        time.sleep(120)
    if seed == 2:
        print('about to die', flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
    if seed == 3:
        raise RuntimeError('the planner\nlost its map')
    if seed == 4:
        raise ValueError('garbage.yaml: not a map YAML')
    return _ok(job)


def _timed(job):
    out = pathlib.Path(job['out'])
    t0 = time.monotonic()
    time.sleep(0.5)
    (out / 'span').write_text(f'{t0} {time.monotonic()}')
    return _ok(job)


def _make(tmp_path, seeds, strategies=('nearest',)):
    spec = jobs.parse_world('small_rooms', {'small_rooms'})
    return jobs.expand([spec], list(strategies), list(seeds), tmp_path,
                       worlds={'small_rooms': 'small_rooms'}, max_iterations=3)


def test_each_failure_is_its_own_row(tmp_path):
    todo = _make(tmp_path, range(5))
    got = {}
    t0 = time.monotonic()
    pool.run(todo, lambda job, outcome: got.setdefault(job.job['seed'], outcome), processes=2,
             timeout_s=3.0, runner=_misbehave)
    assert time.monotonic() - t0 < 30
    assert sorted(got) == [0, 1, 2, 3, 4]
    assert got[0]['status'] == 'DONE' and got[0]['report']['coverage_pct'] == 90.0
    assert got[1]['status'] == worker.TIMEOUT and '3 s' in got[1]['message']
    assert 2.9 < got[1]['wall_s'] < 10
    grandchild = int((todo[1].run_dir / 'grandchild.pid').read_text())
    time.sleep(0.5)
    assert not _alive(grandchild), 'the hung run left a process behind'
    assert got[2]['status'] == worker.CRASHED
    assert got[2]['message'] == 'worker process killed by SIGKILL: about to die'
    assert got[3]['status'] == worker.CRASHED
    assert got[3]['message'] == 'RuntimeError: the planner …'
    assert got[4] | {'wall_s': 0} == {'status': worker.ERROR, 'report': None, 'wall_s': 0,
                                      'message': 'ValueError: garbage.yaml: not a map YAML'}
    log = (todo[3].run_dir / 'sweep.log').read_text()
    assert 'Traceback' in log and 'RuntimeError' in log      # the whole error stays on disk
    assert 'ValueError: garbage.yaml' in (todo[4].run_dir / 'sweep.log').read_text()
    assert 'a run writes to stdout' in (todo[0].run_dir / 'sweep.log').read_text()


def test_at_most_processes_jobs_at_once(tmp_path):
    todo = _make(tmp_path, range(6))
    done = []
    pool.run(todo, lambda job, outcome: done.append(outcome['status']), processes=2,
             runner=_timed)
    assert done == ['DONE'] * 6
    spans = [tuple(map(float, (j.run_dir / 'span').read_text().split())) for j in todo]
    for t, _ in spans:
        assert sum(a <= t + 1e-3 and t < b - 1e-3 for a, b in spans) <= 2


def test_ctrl_c_kills_running_jobs_and_keeps_finished(tmp_path):
    todo = _make(tmp_path, [0, 1, 1], strategies=('nearest',))[:2]
    todo += _make(tmp_path / 'b', [1])
    finished = []

    def on_result(job, outcome):
        finished.append(job.job['seed'])
        if job.job['seed'] == 0:
            raise KeyboardInterrupt              # what Ctrl-C does in the parent
    # one hanging job runs beside the good one when the interrupt comes
    with pytest.raises(KeyboardInterrupt):
        pool.run(todo, on_result, processes=2, timeout_s=60, runner=_misbehave)
    assert finished == [0]
    pid_file = todo[1].run_dir / 'grandchild.pid'
    deadline = time.monotonic() + 5
    while not pid_file.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    if pid_file.exists():
        time.sleep(0.5)
        assert not _alive(int(pid_file.read_text()))
    assert not (todo[2].run_dir / 'grandchild.pid').exists()   # never started

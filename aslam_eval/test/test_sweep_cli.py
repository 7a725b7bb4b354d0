"""The sweep command: bad options in one line, resume, and a clean stop on Ctrl-C.

The runners stand in for run_job (see test_sweep_pool); the real one runs in
test_sweep_isolation, test_sweep_ray and tests/test_sweep_smoke.py.
"""

import json
import os
import pathlib
import signal
import threading
import time

import pytest

from aslam_eval import suite, sweep
from aslam_eval.sweeps import ray_backend


def _ok(job):
    out = pathlib.Path(job['out'])
    with open(out.parent.parent.parent / 'calls.txt', 'a') as f:
        f.write(f'{job["strategy"]} {job["seed"]}\n')
    if job['seed'] == 9:
        time.sleep(120)                      # a long run the interrupt finds running
    report = {'world': job['world'], 'strategy': job['strategy'], 'seed': job['seed'],
              'status': 'DONE', 'coverage_pct': 50.0 + job['seed'],
              'reachable_coverage_pct': 50.0 + job['seed'], 'collisions': 0,
              'pose_source': 'ground_truth' if job['ground_truth_pose'] else 'slam'}
    (out / 'report.json').write_text(json.dumps(report))
    (out / 'report.png').write_bytes(b'png')
    return report


def _sweep(argv, runner=_ok):
    args = sweep.parse_args(argv)
    specs = sweep.settle(args)
    return sweep.run(args, specs, runner)


def _calls(out):
    path = pathlib.Path(out) / 'calls.txt'
    return sorted(path.read_text().splitlines()) if path.exists() else []


@pytest.mark.parametrize('argv, words', [
    (['--worlds', 'small_rooms', '--strategies', 'bogus'], "--strategies 'bogus'"),
    (['--worlds', 'nowhere', '--strategies', 'paper'], "--worlds: world 'nowhere'"),
    (['--worlds', 'gen:castle:1', '--strategies', 'paper'], 'kind must be one of'),
    (['--strategies', 'paper'], '--worlds is required'),
    (['--worlds', 'small_rooms', '--strategies', 'paper', '--jobs', '0'], '--jobs'),
    (['--worlds', 'small_rooms', '--strategies', 'paper', '--max-iterations', '0'],
     '--max-iterations'),
    (['--worlds', 'small_rooms', '--strategies', 'paper', '--people', '-1'], '--people'),
    (['--suite', 'standard', '--shared', '/no/such/shared'], 'no map YAML files')])
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, argv, words):
    assert sweep.main(argv + ['--out', str(tmp_path / 's')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('sweep: ') and words in err, err
    assert not (tmp_path / 's').exists()


def test_an_existing_sweep_needs_resume(tmp_path, capsys):
    (tmp_path / 'runs').mkdir()
    assert sweep.main(['--worlds', 'small_rooms', '--strategies', 'paper',
                       '--out', str(tmp_path)]) == 2
    assert '--resume' in capsys.readouterr().err


def test_ray_missing_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(ray_backend, 'available', lambda: False)
    assert sweep.main(['--worlds', 'small_rooms', '--strategies', 'paper', '--ray',
                       '--out', str(tmp_path / 's')]) == 2
    assert capsys.readouterr().err == \
        'sweep: --ray needs Ray: pip install ray (the aslam_eval[ray] extra)\n'


def test_suite_defaults_and_overrides(tmp_path):
    args = sweep.parse_args(['--suite', 'smoke', '--strategies', 'nearest', '--out',
                             str(tmp_path)])
    specs = sweep.settle(args)
    assert [s.text for s in specs] == list(suite.smoke().worlds)
    assert args.strategies == ['nearest'] and args.seeds == [0]
    assert args.max_iterations == suite.SMOKE_MAX_ITERATIONS


def test_resume_runs_only_what_is_missing(tmp_path, capsys):
    out = tmp_path / 'sw'
    base = ['--worlds', 'small_rooms', 'paper_corridor', '--strategies', 'nearest',
            '--out', str(out), '--jobs', '2', '--ground-truth-pose']
    assert _sweep(base + ['--seeds', '0', '1']) == 0
    assert _calls(out) == ['nearest 0', 'nearest 0', 'nearest 1', 'nearest 1']
    # a report that cannot be read is run again
    (out / 'runs' / 'paper_corridor' / 'nearest-s1' / 'report.json').write_text('{broken')
    assert _sweep(base + ['--seeds', '0', '1', '2', '--resume']) == 0
    assert _calls(out) == ['nearest 0', 'nearest 0', 'nearest 1', 'nearest 1', 'nearest 1',
                           'nearest 2', 'nearest 2']
    rows = json.loads((out / 'results.json').read_text())
    assert [r['id'] for r in rows] == [f'{w}/nearest-s{k}' for w in ('small_rooms',
                                                                      'paper_corridor')
                                       for k in (0, 1, 2)]
    assert {r['pose_source'] for r in rows} == {'ground_truth'}
    assert all(r['job']['ground_truth_pose'] for r in rows)
    text = capsys.readouterr().out
    assert '6 runs (2 worlds × 1 strategies × 3 seeds), 3 done before, 3 to run' in text
    assert '[6/6] paper_corridor nearest seed 2: DONE coverage 52.0 %' in text
    assert (out / 'summary.html').is_file() and (out / 'results.csv').is_file()


@pytest.mark.filterwarnings('ignore:This process .* is multi-threaded:DeprecationWarning')
def test_ctrl_c_writes_what_finished_then_resume_completes(tmp_path, capsys):
    out = tmp_path / 'sw'
    base = ['--worlds', 'small_rooms', '--strategies', 'nearest', '--seeds', '0', '9',
            '--out', str(out), '--jobs', '2']

    def interrupt_when_one_finished():
        deadline = time.monotonic() + 60
        while not (out / 'results.json').exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt_when_one_finished, daemon=True).start()
    t0 = time.monotonic()
    assert _sweep(base) == 130
    assert time.monotonic() - t0 < 60
    rows = json.loads((out / 'results.json').read_text())
    assert [r['seed'] for r in rows] == [0]
    assert '1 of 2 runs finished' in (out / 'summary.html').read_text()
    assert 'continue with --resume' in capsys.readouterr().out
    assert _sweep(base[:-4] + ['--seeds', '0', '1', '--out', str(out), '--resume']) == 0
    assert [r['seed'] for r in json.loads((out / 'results.json').read_text())] == [0, 1]
    assert _calls(out) == ['nearest 0', 'nearest 1', 'nearest 9']


def test_a_failing_backend_keeps_the_finished_rows(tmp_path, capsys, monkeypatch):
    from aslam_eval.sweeps import pool, worker
    real_run = pool.run

    def run_one_then_fail(todo, on_result, processes, timeout_s, runner):
        real_run(todo[:1], on_result, processes, timeout_s, runner)
        raise ConnectionError('cluster lost\ndetails')

    monkeypatch.setattr(pool, 'run', run_one_then_fail)
    out = tmp_path / 'sw'
    assert _sweep(['--worlds', 'small_rooms', '--strategies', 'nearest', '--seeds', '0', '1',
                   '--out', str(out)]) == 1
    assert [r['seed'] for r in json.loads((out / 'results.json').read_text())] == [0]
    assert '[sweep] stopped by ConnectionError: cluster lost …: 1 runs not finished' in \
        capsys.readouterr().out
    assert worker.error_line(ConnectionError('')) == 'ConnectionError'

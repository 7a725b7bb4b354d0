"""explore_batch: determinism for a seed, the ground-truth pose option, bad input."""

import json
import signal
import subprocess
import sys

import pytest

from aslam_eval.batch import run_job
from aslam_eval.explore_batch import main
from aslam_testing import executable

WALL_FIELDS = ('wall_duration_s', 'real_time_factor', 'total_wall_s', 'cpu_duration_s',
               'cpu_real_time_factor')


def short_job(out, **extra):
    return {'world': 'small_rooms', 'start': None, 'strategy': 'paper', 'seed': 3,
            'max_iterations': 50, 'out': str(out), 'max_sim_s': 10.0, **extra}


def without_wall(doc):
    return {k: v for k, v in doc.items() if k not in WALL_FIELDS}


def test_same_seed_gives_the_same_report(tmp_path):
    a = run_job(short_job(tmp_path / 'a'))
    b = run_job(short_job(tmp_path / 'b'))
    assert a['status'] == 'TIMEOUT' and a['iterations'] >= 1
    assert without_wall(a) == without_wall(b)
    for name in ('trajectory.tum', 'ground_truth.tum', 'map.pgm'):
        assert (tmp_path / 'a' / name).read_bytes() == (tmp_path / 'b' / name).read_bytes()
    run_a = json.loads((tmp_path / 'a' / 'run.json').read_text())
    run_b = json.loads((tmp_path / 'b' / 'run.json').read_text())
    assert without_wall(run_a) == without_wall(run_b)
    c = run_job(short_job(tmp_path / 'c', seed=4, max_sim_s=5.0))
    assert (tmp_path / 'c' / 'trajectory.tum').read_bytes() != \
        (tmp_path / 'a' / 'trajectory.tum').read_bytes()[:len(
            (tmp_path / 'c' / 'trajectory.tum').read_bytes())]
    assert c['seed'] == 4


def test_ground_truth_pose_says_so_in_the_report(tmp_path):
    report = run_job(short_job(tmp_path, ground_truth_pose=True, max_sim_s=8.0))
    assert report['pose_source'] == 'ground_truth'
    assert report['ate_rmse_m'] == pytest.approx(0.0, abs=1e-6)
    assert report['coverage_pct'] > 20.0


@pytest.mark.parametrize('job, word', [
    ({'world': 'no_such_world'}, 'no_such_world'),
    ({'strategy': 'best'}, 'strategy'),
    ({'seed': -1}, 'seed'),
    ({'max_iterations': 0}, 'max_iterations'),
    ({'start': (0.0, 0.0)}, 'start'),
    ({'start': (4.0, 3.0, 0.0)}, 'start'),          # inside the wall between the rooms
    ({'bogus': 1}, 'bogus'),
    ({'out': '/proc/no/such/dir'}, 'out'),
    ({'max_sim_s': -1.0}, 'max_sim_s'),
])
def test_bad_job_raises_value_error(tmp_path, job, word):
    with pytest.raises(ValueError, match=word):
        run_job({**short_job(tmp_path), **job})


def cli(*args):
    return subprocess.run([sys.executable, '-m', 'aslam_eval.explore_batch', *args],
                          capture_output=True, text=True, timeout=120)


def test_cli_exit_code_2_from_the_executable(tmp_path):
    r = cli('--world', 'no_such_world', '--out', str(tmp_path / 'out'))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'no_such_world' in lines[0] and 'Traceback' not in r.stderr


@pytest.mark.parametrize('args, word', [
    (['--world', 'no_such_world'], 'no_such_world'),
    (['--world', 'small_rooms', '--seed', 'x'], '--seed'),
    (['--world', 'small_rooms', '--strategy', 'best'], 'strategy'),
    (['--world', 'small_rooms', '--people', '-1'], 'people'),
    (['--world', 'small_rooms', '--start', '1', '2'], '--start'),
    (['--world', 'small_rooms', '--no-such-option'], 'no-such-option'),
])
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, args, word):
    try:
        code = main([*args, '--out', str(tmp_path / 'out'), '--quiet'])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and 'Traceback' not in err, err
    assert lines[0].startswith('explore_batch: ')


@pytest.mark.parametrize('sig, code', [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_mid_run_still_writes_the_report_map_and_trajectory(tmp_path, sig, code):
    out = tmp_path / 'run'
    proc = subprocess.Popen([sys.executable, str(executable('aslam_eval', 'explore_batch')),
                             '--world', 'paper_corridor', '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in proc.stdout:                          # wait until the loop is running
        if 'iteration 1/' in line:
            break
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr[-2000:]
    report = json.loads((out / 'report.json').read_text())
    assert report['status'] == 'INTERRUPTED' and signal.Signals(sig).name in report['message']
    for name in ('map.yaml', 'map.pgm', 'trajectory.tum', 'ground_truth.tum', 'report.png'):
        assert (out / name).is_file(), name
    assert report['sim_duration_s'] > 0 and 'Traceback' not in stderr

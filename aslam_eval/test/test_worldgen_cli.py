"""make_world as a program: outputs, the summary line, and one-line errors with exit code 2."""

import subprocess
import sys

import pytest

from aslam_eval import make_world
from aslam_sim.world import World


def run(*args):
    return subprocess.run([sys.executable, '-m', 'aslam_eval.make_world', *args],
                          capture_output=True, text=True, timeout=120)


def test_writes_yaml_pgm_png_and_prints_path_and_summary(tmp_path):
    out = run('--kind', 'hall', '--seed', '4', '--out', str(tmp_path), '--size', '20', '15',
              '--name', 'h4', '--png')
    assert out.returncode == 0, out.stderr
    path, line = out.stdout.strip().splitlines()
    assert path == str(tmp_path / 'h4.yaml')
    assert line.startswith('hall seed 4: 20 x 15 m, free ') and 'start (' in line
    assert (tmp_path / 'h4.pgm').is_file() and (tmp_path / 'h4.png').is_file()
    world = World.load(path)
    assert world.meta['kind'] == 'hall' and world.meta['size_m'] == [20.0, 15.0]


def test_default_name_and_no_png(tmp_path):
    assert make_world.main(['--kind', 'office', '--seed', '2', '--out', str(tmp_path),
                            '--size', '12', '10']) == 0
    assert (tmp_path / 'office_2.yaml').is_file() and not (tmp_path / 'office_2.png').exists()


@pytest.mark.parametrize('args, word', [
    (['--kind', 'castle', '--seed', '1'], '--kind'),
    (['--kind', 'office', '--seed', 'x'], '--seed'),
    (['--kind', 'office', '--seed', '-3'], '--seed'),
    (['--kind', 'office', '--seed', '1', '--size', '5', '5'], 'size'),
    (['--kind', 'office', '--seed', '1', '--size', '20'], '--size'),
    (['--kind', 'office', '--seed', '1', '--name', 'a/b'], '--name'),
    (['--seed', '1'], '--kind'),
])
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, args, word):
    try:
        code = make_world.main(args + ['--out', str(tmp_path)])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0], err


def test_bad_kind_as_a_program_is_one_line_without_traceback(tmp_path):
    out = run('--kind', 'castle', '--seed', '1', '--out', str(tmp_path))
    assert out.returncode == 2
    assert out.stderr.count('\n') == 1 and '--kind' in out.stderr, out.stderr


def test_unwritable_out_is_a_one_line_error(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    out = run('--kind', 'hall', '--seed', '1', '--size', '10', '10', '--out',
              str(blocker / 'sub'))
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1 and '--out' in out.stderr

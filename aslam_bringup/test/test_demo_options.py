"""The demo checks every option up front: exit code 2 and one line naming it (issue 22)."""

import subprocess
import sys

import pytest

from aslam_bringup import demo
from aslam_testing import executable


@pytest.mark.parametrize('argv, named', [
    (['--strategy', 'bogus'], "--strategy: invalid choice: 'bogus'"),
    (['--speed', '1e9'], '--speed: must be in (0, 20], got 1e9'),
    (['--speed', '0'], '--speed: must be in (0, 20]'),
    (['--speed', 'nan'], '--speed'),
    (['--max-iterations', '0'], '--max-iterations: must be in [1, 10000]'),
    (['--seed', '-1'], '--seed'),
    (['--timeout', 'inf'], '--timeout'),
    (['--startup-timeout', '-5'], '--startup-timeout'),
    (['--domain', '300'], '--domain: must be in [0, 232]'),
    (['--start', '1', '2', 'nan'], '--start'),
    (['--aoi', '0', '1', '0', 'inf'], '--aoi'),
    (['--set', 'nonode.x=1'], "--set 'nonode.x=1': no node 'nonode'"),
    (['--set', 'slam.x=[1'], "--set 'slam.x=[1': the value is not YAML"),
    (['--config-dir', '/nonexistent/dir'], '--config-dir /nonexistent/dir'),
])
def test_parse_args_refuses_bad_options_in_one_line(argv, named, capsys):
    with pytest.raises(SystemExit) as info:
        demo.parse_args(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and named in err[0], err


def test_good_options_pass():
    args = demo.parse_args(['--strategy', 'nearest', '--speed', '20', '--seed', '7',
                            '--max-iterations', '3', '--domain', '0'])
    assert (args.strategy, args.speed, args.seed, args.max_iterations, args.domain) == (
        'nearest', 20.0, 7, 3, 0)


@pytest.mark.parametrize('yaml_text, named', [
    ('image: m.pgm\nresolution: 0.05\norigin: [a, b, c]\n', "key 'origin'"),
    ('image: big.pgm\nresolution: 0.05\n', 'big.pgm: too large'),
])
def test_the_demo_names_a_bad_world_file_in_one_line(tmp_path, yaml_text, named):
    (tmp_path / 'big.pgm').write_bytes(b'P5\n99999 99999\n255\n' + bytes(64))
    (tmp_path / 'm.pgm').write_bytes(b'P5\n4 4\n255\n' + bytes(16))
    world = tmp_path / 'w.yaml'
    world.write_text(yaml_text)
    proc = subprocess.run([sys.executable, str(executable('aslam_bringup', 'demo')),
                           '--world', str(world)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0] and 'Traceback' not in proc.stderr, lines

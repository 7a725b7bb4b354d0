"""A world with no room for the robot (maze_small: 0.19 m corridors) ends the demo cleanly."""

import json

import pytest

from aslam_bringup import demo, scenario


def test_maze_small_names_clearance_found_and_needed(shared_dir):
    with pytest.raises(scenario.RobotDoesNotFitError) as info:
        scenario.resolve(str(shared_dir / 'data' / 'maps' / 'maze_small.yaml'))
    assert info.value.found_m < 0.1 < info.value.needed_m
    assert 'does not fit' in str(info.value) and f'{info.value.found_m:.3f} m' in str(info.value)


def test_demo_exits_2_with_a_report_saying_why(shared_dir, tmp_path, capsys):
    out = tmp_path / 'run'
    code = demo.main(['--world', str(shared_dir / 'data' / 'maps' / 'maze_small.yaml'),
                      '--out', str(out)])
    assert code == 2
    report = json.loads((out / 'report.json').read_text())
    assert report['status'] == 'ROBOT_DOES_NOT_FIT' and report['exit_code'] == 2
    assert report['max_clearance_m'] < report['needed_clearance_m']
    assert 'does not fit' in capsys.readouterr().err

"""oracle_tour CLI: outputs, and bad input as exit code 2 with one line."""

import json

import numpy as np
from PIL import Image
import pytest

from aslam_eval.oracle_tour import main
from aslam_sim.world import World


@pytest.fixture
def world_yaml(tmp_path, monkeypatch):
    monkeypatch.setenv('ASLAM_CACHE', str(tmp_path / 'cache'))
    occ = np.zeros((62, 82), bool)                   # a 4 m x 3 m room
    occ[30, 20:60] = True                            # a wall in the middle
    return World(occ, 0.05, (0.0, 0.0), start_pose=(0.5, 0.5, 0.0), name='room').save_yaml(
        tmp_path / 'room.yaml')


def test_writes_json_and_png_and_prints_the_tour(world_yaml, tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['--world', str(world_yaml), '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    record = json.loads((out / 'oracle.json').read_text())
    assert record['world'] == 'room' and record['seen_pct'] >= 99.0
    assert f"{record['length_m']:.2f} m over {len(record['viewpoints'])} viewpoints" in printed
    assert len(record['order']) == len(record['viewpoints']) >= 1
    assert Image.open(out / 'oracle.png').size[0] > 500
    # the second run comes from the cache, with the same figures
    assert main(['--world', str(world_yaml), '--out', str(out), '--start', '0.5', '0.5',
                 '0']) == 0
    assert '(cached)' in capsys.readouterr().out
    assert json.loads((out / 'oracle.json').read_text())['length_m'] == record['length_m']


@pytest.mark.parametrize('argv, names', [
    (['--world', 'no_such_world'], '--world no_such_world'),
    (['--world', 'missing.yaml'], '--world missing.yaml'),
    (['--start', '1', '2', '0'], '--world'),
    (['--world', 'W', '--start', '1', 'x', '0'], '--start'),
])
def test_bad_input_exits_2_with_one_line(argv, names, capsys):
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(argv))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and names in err


def test_a_start_on_a_wall_exits_2(world_yaml, capsys):
    assert main(['--world', str(world_yaml), '--start', '2.0', '1.52', '0']) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and '--start 2 1.52' in err

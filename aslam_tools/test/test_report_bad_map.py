"""`report RUN_DIR` with a bad map or world file: exit code 2, one line naming the file."""

import json
import subprocess
import sys

import pytest

from aslam_testing import executable


@pytest.mark.parametrize('what', ['map', 'world'])
def test_report_names_a_bad_map_file_in_one_line(tmp_path, what):
    run = tmp_path / 'run'
    run.mkdir()
    (tmp_path / 'big.pgm').write_bytes(b'P5\n99999 99999\n255\n' + bytes(64))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('image: big.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n')
    meta = {'world': 'small_rooms', 'status': 'DONE'}
    if what == 'map':
        (run / 'map.yaml').write_text('image: big.pgm\nresolution: 0.05\norigin: [a, b, c]\n')
    else:
        meta['world_path'] = str(bad)
    (run / 'run.json').write_text(json.dumps(meta))
    proc = subprocess.run([sys.executable, str(executable('aslam_tools', 'report')), str(run)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in proc.stderr, proc.stderr
    expected = "map.yaml: map yaml key 'origin'" if what == 'map' else 'big.pgm: too large'
    assert expected in lines[0], lines

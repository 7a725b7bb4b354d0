"""explore_batch with ``--strategy aslam`` explores small_rooms to the end (DONE, at home)."""

import json
import subprocess
import sys


def test_explore_batch_with_aslam_on_small_rooms_ends_done(tmp_path):
    out = tmp_path / 'aslam'
    done = subprocess.run(
        [sys.executable, '-m', 'aslam_eval.explore_batch', '--world', 'small_rooms',
         '--strategy', 'aslam', '--seed', '0', '--max-iterations', '40', '--out', str(out),
         '--quiet'], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    report = json.loads((out / 'report.json').read_text())
    assert report['status'] == 'DONE', report['message']
    assert json.loads((out / 'run.json').read_text())['strategy'] == 'aslam'
    assert report['coverage_pct'] >= 97.0
    assert report['collisions'] == 0 and report['finished_at_home'] is True

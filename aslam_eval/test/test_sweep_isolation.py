"""With the real run_job: a garbage world YAML is an ERROR row, an overrun a TIMEOUT row.

The sweep goes on with the other runs in both cases; these need aslam_eval.batch.
"""

import json
import subprocess
import sys

from aslam_testing import executable


def test_garbage_world_and_timeout_are_rows_and_the_sweep_continues(tmp_path):
    garbage = tmp_path / 'garbage.yaml'
    garbage.write_text('this: [is not, a map\n')
    out = tmp_path / 'sw'
    cmd = [sys.executable, str(executable('aslam_eval', 'sweep')), '--worlds', str(garbage),
           'small_rooms', '--strategies', 'nearest', '--seeds', '0', '--max-iterations', '2',
           '--jobs', '2', '--out', str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=170)
    assert run.returncode == 0, run.stdout + run.stderr
    rows = {r['world_label']: r for r in json.loads((out / 'results.json').read_text())}
    bad, good = rows['garbage'], rows['small_rooms']
    assert bad['status'] in ('ERROR', 'CRASHED') and bad['message'], bad
    assert bad['sweep_error'] == bad['status'] and 'garbage.yaml' in bad['message'], bad
    assert good['sweep_error'] is None, good
    assert good['coverage_pct'] is not None and good['report_png']
    assert good['pose_source'] and good['world'] == 'small_rooms'
    assert '[2/2]' in run.stdout
    assert 'report.png</a>' in (out / 'summary.html').read_text()


def test_a_run_past_the_job_timeout_is_killed(tmp_path):
    out = tmp_path / 'sw'
    cmd = [sys.executable, str(executable('aslam_eval', 'sweep')), '--worlds',
           'paper_corridor', '--strategies', 'nearest', '--max-iterations', '999',
           '--job-timeout', '3', '--out', str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    (row,) = json.loads((out / 'results.json').read_text())
    assert row['status'] == row['sweep_error'] == 'TIMEOUT' and row['job_wall_s'] < 30, row

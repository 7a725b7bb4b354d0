"""The smoke sweep: 10 small generated worlds, real explorations, 2 jobs (about 1-2 minutes).

Its speed is measured by bench/bench_explore.py --smoke, not here.
"""

import json
import pathlib
import subprocess
import sys

import pytest

from aslam_testing import executable


@pytest.mark.timeout(900)
def test_smoke_sweep_of_ten_generated_worlds(tmp_path):
    out = tmp_path / 'smoke'
    cmd = [sys.executable, str(executable('aslam_eval', 'sweep')), '--suite', 'smoke',
           '--strategies', 'nearest', '--jobs', '2', '--job-timeout', '90', '--out', str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=840)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    rows = json.loads((out / 'results.json').read_text())
    assert len(rows) == 10 and len({r['world_label'] for r in rows}) == 10
    worlds = [p for p in (out / 'worlds').glob('*.yaml') if not p.stem.endswith('_glass')]
    assert len(worlds) == 10                     # (+ a _glass map beside a world with glass)
    bad = [r for r in rows if r['sweep_error']]
    assert not bad, bad
    assert all(r['coverage_pct'] is not None and r['coverage_pct'] > 0 for r in rows), rows
    assert {r['pose_source'] for r in rows} != {'ground_truth'}      # full SLAM by default
    assert sorted(r['people'] for r in rows) == [0] * 9 + [1]
    html = (out / 'summary.html').read_text()
    links = [s.split('"')[0] for s in html.split('<a href="')[1:] if 'report.png' in s]
    assert len(links) == 10 and all((out / link).is_file() for link in links)
    assert all((out / name).is_file() for name in ('coverage.png', 'results.csv'))
    assert '[10/10]' in run.stdout and 'ETA' in run.stdout
    assert pathlib.Path(rows[0]['run_dir']).is_relative_to(out)

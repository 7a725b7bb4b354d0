"""explore_batch agrees with the ROS stack on a small world (issue 19's equivalence check).

Runs the installed demo (the whole stack over DDS, --no-bag --no-bridge) and explore_batch on
small_rooms, seed 0, strategy paper, and asserts the issue's criteria: same status, coverage
of the AOI within 1 point, iterations within 30 %. bench/bench_equivalence.py runs the same
comparison on 3 worlds × 2 seeds.
"""

import json

import pytest

from aslam_eval.batch import run_job
from aslam_eval.batch.compare import compare, demo_executable, run_demo
from aslam_testing import ROOT

DEMO_TIMEOUT_S = 600.0


@pytest.mark.slow
@pytest.mark.timeout(DEMO_TIMEOUT_S + 420)
def test_explore_batch_matches_demo_on_small_rooms(tmp_path):
    if not demo_executable(ROOT).exists():
        pytest.fail(f'{demo_executable(ROOT)} is not installed: run `make setup` first')
    demo = run_demo(ROOT, 'small_rooms', 'paper', 0, tmp_path / 'demo', timeout_s=DEMO_TIMEOUT_S)
    batch = run_job({'world': 'small_rooms', 'start': None, 'strategy': 'paper', 'seed': 0,
                     'max_iterations': 50, 'out': str(tmp_path / 'batch')})
    row = compare('small_rooms', 0, demo, batch)
    assert row['status ok'], json.dumps(row)
    assert row['cov ok'], json.dumps(row)
    assert row['iter ok'], json.dumps(row)

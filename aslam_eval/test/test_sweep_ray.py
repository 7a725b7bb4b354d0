"""The same sweep as Ray tasks on a local Ray instance (ray.init(num_cpus=2)), real run_job."""

import json

import ray

from aslam_eval import sweep
from aslam_eval.sweeps import worker


def test_two_jobs_as_ray_tasks(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv('RAY_raylet_start_wait_time_s', '120')    # slow on a loaded machine
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        args = sweep.parse_args(['--worlds', 'small_rooms', '--strategies', 'nearest', 'paper',
                                 '--max-iterations', '2', '--ray', '--out', str(tmp_path)])
        specs = sweep.settle(args)
        assert sweep.run(args, specs, worker.default_runner()) == 0
        assert ray.is_initialized()       # the sweep used this instance and left it running
    finally:
        ray.shutdown()
    rows = json.loads((tmp_path / 'results.json').read_text())
    assert [r['strategy'] for r in rows] == ['nearest', 'paper']
    assert all(r['sweep_error'] is None and r['coverage_pct'] is not None for r in rows), rows
    assert all((tmp_path / 'runs' / 'small_rooms' / f'{s}-s0' / 'report.json').is_file()
               for s in ('nearest', 'paper'))
    assert 'on Ray (auto)' in capsys.readouterr().out

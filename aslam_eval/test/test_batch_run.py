"""explore_batch's run on a small world: DONE, high coverage, the demo's files and fields."""

import json

import pytest

from aslam_eval.batch import run_job
from aslam_tools import run_report

JOB = {'world': 'small_rooms', 'start': None, 'strategy': 'paper', 'seed': 0,
       'max_iterations': 50}
BATCH_FIELDS = ('wall_duration_s', 'sim_duration_s', 'real_time_factor', 'cpu_duration_s',
                'cpu_real_time_factor', 'pose_source',
                'people', 'people_collisions', 'people_contacts', 'oracle_tour_m',
                'oracle_seen_pct', 'path_over_oracle')
# run.json fields the demo writes (aslam_bringup/demo.py Demo.run)
DEMO_RUN_FIELDS = ('world', 'world_path', 'strategy', 'seed', 'status', 'message', 'iterations',
                   'scans_integrated', 'sim_duration_s', 'wall_duration_s', 'collisions', 'aoi',
                   'start_pose', 'robot_radius_m', 'speed', 'explorer_coverage_pct',
                   'odometry_distance_m', 'exploration_path_m', 'goals', 'coverage_timeline',
                   'truth_coverage_timeline', 'total_wall_s')


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp('small_rooms')
    return out, run_job({**JOB, 'out': str(out)})


def test_small_world_finishes_done_with_high_coverage(run):
    _, report = run
    assert report['status'] == 'DONE', report['message']
    assert report['coverage_pct'] >= 97.0
    assert 1 <= report['iterations'] <= 50
    assert report['collisions'] == 0
    assert report['finished_at_home'] is True
    assert report['ate_rmse_m'] is not None and report['ate_rmse_m'] < 0.2
    assert report['pose_source'] == 'slam' and report['people'] == 0
    assert report['sim_duration_s'] > 10.0
    assert report['real_time_factor'] == pytest.approx(
        report['sim_duration_s'] / report['wall_duration_s'], rel=1e-2)
    assert 0 < report['cpu_duration_s'] <= report['wall_duration_s'] * 1.05 + 0.1
    assert report['cpu_real_time_factor'] == pytest.approx(
        report['sim_duration_s'] / report['cpu_duration_s'], rel=1e-2)


def test_run_dir_holds_what_the_demo_writes(run):
    out, report = run
    for name in ('run.json', 'map.yaml', 'map.pgm', 'trajectory.tum', 'ground_truth.tum',
                 'report.json', 'report.png'):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    meta = json.loads((out / 'run.json').read_text())
    assert tuple(meta) == DEMO_RUN_FIELDS
    assert meta['goals'] and all(set(g) == {'iteration', 'x', 'y', 'weight', 'reached'}
                                 for g in meta['goals'])
    assert meta['truth_coverage_timeline'][-1][1] > 90.0
    assert json.loads((out / 'report.json').read_text()) == json.loads(json.dumps(report))


def test_report_fields_are_the_demos_plus_the_batch_ones(run):
    out, report = run
    demo_like = run_report.build_report(run_report.load_run_dir(out))
    assert list(report)[:len(run_report.REPORT_KEYS)] == list(run_report.REPORT_KEYS)
    assert set(report) == set(demo_like) | set(BATCH_FIELDS)
    for key in demo_like:
        if key not in BATCH_FIELDS:
            assert report[key] == demo_like[key], key


def test_the_report_compares_the_exploration_path_with_the_oracle_tour(run):
    from aslam_eval import oracle

    out, report = run
    tour = oracle.oracle_tour(report['world'], report['start_pose'])
    assert report['oracle_tour_m'] == round(tour.length_m, 3) > 0
    assert report['path_over_oracle'] == round(report['exploration_path_m'] / tour.length_m, 4)

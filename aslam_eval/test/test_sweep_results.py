"""Results rows, percentiles per strategy, and the CSV / JSON / HTML the sweep writes."""

import csv
import json
import pathlib

import numpy as np
import pytest

from aslam_eval.sweeps import jobs, results, summary, worker


def _jobs(tmp_path, strategies=('paper', 'nearest'), seeds=(0, 1, 2)):
    spec = jobs.parse_world('small_rooms', {'small_rooms'})
    return jobs.expand([spec], list(strategies), list(seeds), tmp_path,
                       worlds={'small_rooms': 'small_rooms'}, max_iterations=5)


def _report(job, coverage, status='DONE', collisions=0, over=1.5):
    run = job.run_dir
    run.mkdir(parents=True, exist_ok=True)
    (run / 'report.png').write_bytes(b'png')
    return dict.fromkeys(results.REPORT_FIELDS) | {
        'world': 'small_rooms', 'strategy': job.job['strategy'], 'seed': job.job['seed'],
        'status': status, 'coverage_pct': coverage, 'collisions': collisions,
        'path_over_oracle': over, 'iterations': 10, 'pose_source': 'slam', 'people': 0,
        'message': '' if status == 'DONE' else 'no frontier left'}


@pytest.mark.parametrize('values', [[3.0], [1, 2], [5, 1, 4, 2, 3], list(range(17)),
                                    [0.5, 99.0, 97.2, 95.8, 88.0, 100.0]])
def test_percentile_matches_numpy_linear(values):
    for q in (0, 5, 50, 90, 100):
        assert results.percentile(values, q) == pytest.approx(np.percentile(values, q))


def test_percentile_skips_missing():
    assert results.percentile([None, float('nan'), 2.0, None, 4.0], 50) == 3.0
    assert results.percentile([None], 50) is None
    assert results.percentile([{'a': 1}, '7', 1.0, True], 50) == 1.0
    assert results.distribution([]) == {'p5': None, 'median': None, 'p90': None, 'n': 0}


def test_rows_of_a_report_and_of_a_timeout(tmp_path):
    ok, lost = _jobs(tmp_path, ('paper',), (0, 1))
    row = results.make_row(ok, {'status': 'DONE', 'report': _report(ok, 97.0), 'wall_s': 3.0})
    assert row['coverage_pct'] == 97.0 and row['status'] == 'DONE' and row['sweep_error'] is None
    assert row['run_dir'] == str(ok.run_dir) and row['report_png'].endswith('report.png')
    assert row['job'] == ok.job and row['job_wall_s'] == 3.0 and row['world_spec'] == 'small_rooms'
    row = results.make_row(lost, {'status': worker.TIMEOUT, 'report': None, 'wall_s': 60.0,
                                  'message': 'killed after the 60 s job timeout'})
    assert (row['status'], row['strategy'], row['seed'], row['coverage_pct']) == \
        ('TIMEOUT', 'paper', 1, None)
    assert row['pose_source'] == 'slam' and row['report_png'] is None
    assert row['sweep_error'] == 'TIMEOUT'
    assert '60 s' in row['message']
    # run_job's own TIMEOUT (sim time ran out) comes with a report: not the sweep's
    row = results.make_row(ok, {'status': 'TIMEOUT', 'wall_s': 9.0,
                                'report': _report(ok, 60.0, status='TIMEOUT')})
    assert row['status'] == 'TIMEOUT' and row['sweep_error'] is None


def test_strategy_stats_per_strategy(tmp_path):
    rows = []
    coverages = {'paper': [99.0, 95.0, 90.0], 'nearest': [80.0, 85.0, None]}
    for job in _jobs(tmp_path):
        cov = coverages[job.job['strategy']][job.job['seed']]
        if cov is None:
            outcome = {'status': worker.CRASHED, 'report': None, 'message': 'x', 'wall_s': 1}
        else:
            outcome = {'status': 'DONE', 'report': _report(job, cov, collisions=1), 'wall_s': 2}
        rows.append(results.make_row(job, outcome))
    stats = {s['strategy']: s for s in results.strategy_stats(rows)}
    assert list(stats) == ['paper', 'nearest']
    paper, nearest = stats['paper'], stats['nearest']
    assert (paper['runs'], paper['done'], paper['failures'], paper['collisions_total']) == \
        (3, 3, 0, 3)
    assert paper['coverage_pct']['median'] == 95.0
    assert paper['coverage_pct']['p5'] == pytest.approx(np.percentile([99, 95, 90], 5))
    assert paper['coverage_pct']['p90'] == pytest.approx(np.percentile([99, 95, 90], 90))
    assert (nearest['failures'], nearest['sweep_errors'], nearest['coverage_pct']['n']) == \
        (1, 1, 2)
    assert nearest['statuses'] == {'DONE': 2, 'CRASHED': 1}


def test_csv_and_json_hold_every_row(tmp_path):
    rows = [results.make_row(j, {'status': 'DONE', 'report': _report(j, 90.0 + j.job['seed']),
                                 'wall_s': 1.0}) for j in _jobs(tmp_path)]
    rows[0]['job']['start'] = rows[0]['start'] = (1.0, 2.5, 0.25)
    rows[1]['coverage_pct'] = float('nan')
    rows[1]['iterations'] = np.int64(12)             # run_job may hand back numpy scalars
    rows[1]['collisions'] = np.float64(2.0)
    rows[2]['map_accuracy'] = {'true_walls_found_pct': 99.1, 'tolerance_cells': 1}
    results.write(rows, tmp_path)
    loaded = json.loads((tmp_path / 'results.json').read_text())
    assert len(loaded) == 6 and loaded[2]['coverage_pct'] == 92.0
    assert loaded[1]['coverage_pct'] is None        # NaN is not JSON
    assert loaded[1]['iterations'] == 12 and loaded[1]['collisions'] == 2.0
    with open(tmp_path / 'results.csv', newline='') as f:
        table = list(csv.DictReader(f))
    assert list(table[0]) == list(results.FIELDS)
    assert table[0]['start'] == '1 2.5 0.25' and table[1]['start'] == ''
    assert json.loads(table[0]['job'])['strategy'] == 'paper'
    assert json.loads(table[2]['map_accuracy']) == {'tolerance_cells': 1,
                                                    'true_walls_found_pct': 99.1}
    assert [float(r['coverage_pct']) for r in table[2:]] == [92.0, 90.0, 91.0, 92.0]
    assert not list(tmp_path.glob('*.tmp'))


def test_summary_html_links_every_run_and_has_plots(tmp_path):
    rows = []
    for job in _jobs(tmp_path):
        status = 'FAILED' if job.job['seed'] == 2 else 'DONE'
        rows.append(results.make_row(job, {'status': status, 'wall_s': 1.0,
                                           'report': _report(job, 90.0, status)}))
    rows.append(results.make_row(_jobs(tmp_path, ('info_gain',), (0,))[0],
                                 {'status': worker.CRASHED, 'report': None, 'wall_s': 0.5,
                                  'message': 'worker process killed by SIGKILL <x>'}))
    path = summary.write(rows, tmp_path, title='t')
    text = path.read_text()
    for name in ('coverage.png', 'path_over_oracle.png', 'collisions.png', 'failures.png'):
        assert (tmp_path / name).stat().st_size > 1000
        assert f'src="{name}"' in text
    links = [line.split('href="')[1].split('"')[0] for line in text.splitlines()
             if 'report.png</a>' in line]
    assert len(links) == 6
    assert all((tmp_path / link).is_file() and not pathlib.Path(link).is_absolute()
               for link in links)
    assert '&lt;x&gt;' in text and '<script' not in text       # escaped, no JS
    assert text.count('class="bad"') == 3                     # two FAILED, one CRASHED
    assert '<td>info_gain</td><td>coverage_pct</td><td>0</td>' in text
    assert '<h2>Per world</h2>' in text and '<td>small_rooms</td><td>7</td><td>3</td>' in text


def test_world_stats_real_time_factor(tmp_path):
    rows = []
    for job, (sim, wall) in zip(_jobs(tmp_path, ('paper',)), [(100, 2), (90, 3), (80, None)]):
        report = _report(job, 90.0) | {'sim_duration_s': sim, 'wall_duration_s': wall}
        rows.append(results.make_row(job, {'status': 'DONE', 'report': report, 'wall_s': 1}))
    (w,) = results.world_stats(rows)
    assert (w['world'], w['runs'], w['failures']) == ('small_rooms', 3, 0)
    assert w['realtime_factor_median'] == pytest.approx(40.0)     # of 50 and 30


def test_summary_of_no_rows(tmp_path):
    text = summary.write([], tmp_path).read_text()
    assert '0 runs' in text and not list(tmp_path.glob('*.png'))

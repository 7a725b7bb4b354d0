"""One row per run (its report's fields, its run directory and job spec), and their statistics.

results.json holds the rows as they are (the job spec as a dict); results.csv the same rows
with one column per field (start as "x y yaw", empty for None). A run that gave no report
(the sweep's TIMEOUT, CRASHED, ERROR) has its status also in ``sweep_error``, which tells it
apart from run_job's own statuses (DONE, FAILED, ABORTED, and TIMEOUT for sim time run out).
Both files are rewritten at every job end, through a temporary file, so an interrupted sweep
leaves whole files.
"""

import csv
import json
import math
import os
import pathlib

REPORT_FIELDS = (
    'world', 'strategy', 'seed', 'status', 'coverage_pct', 'reachable_coverage_pct',
    'iterations', 'path_length_m', 'exploration_path_m', 'collisions', 'ate_rmse_m',
    'finished_at_home', 'sim_duration_s', 'wall_duration_s', 'cpu_duration_s', 'oracle_tour_m',
    'path_over_oracle', 'map_accuracy', 'path_length_to_95pct_m', 'path_length_to_99pct_m',
    'pose_source', 'people', 'message')
RUN_FIELDS = ('sweep_error', 'id', 'world_spec', 'world_label', 'run_dir', 'report_png',
              'job_wall_s', 'max_iterations', 'ground_truth_pose', 'max_sim_s', 'start', 'job')
FIELDS = REPORT_FIELDS + RUN_FIELDS
SUCCESS = 'DONE'


def make_row(job, outcome):
    """Return the results row of one finished (or failed) job."""
    report = outcome.get('report') or {}
    row = {k: report.get(k) for k in REPORT_FIELDS}
    spec = job.job
    if not report:
        row.update(world=spec['world'], strategy=spec['strategy'], seed=spec['seed'],
                   people=spec['people'],
                   pose_source='ground_truth' if spec['ground_truth_pose'] else 'slam')
    row['status'] = outcome.get('status') or row['status']
    # run_job has statuses of its own (its TIMEOUT: sim time ran out); this says the sweep
    # made the row because the run gave no report (killed, died, raised)
    row['sweep_error'] = row['status'] if not report else None
    row['message'] = outcome.get('message') or row['message'] or ''
    png = job.run_dir / 'report.png'
    row.update(id=job.id, world_spec=job.world_spec, world_label=job.world_label,
               run_dir=str(job.run_dir), report_png=str(png) if png.is_file() else None,
               job_wall_s=outcome.get('wall_s'), max_iterations=spec['max_iterations'],
               ground_truth_pose=spec['ground_truth_pose'], max_sim_s=spec.get('max_sim_s'),
               start=spec.get('start'), job=dict(spec))
    return row


def row_from_run_dir(job):
    """Return the row of a job whose report.json already exists (a resumed sweep)."""
    report = json.loads((job.run_dir / 'report.json').read_text(encoding='utf-8'))
    return make_row(job, {'status': report.get('status'), 'report': report,
                          'message': report.get('message'),
                          'wall_s': report.get('wall_duration_s')})


def _atomic_write(path, text):
    path = pathlib.Path(path)
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(text, encoding='utf-8')
    os.replace(tmp, path)


def _jsonable(value):
    """Return value with numpy scalars as Python numbers and NaN / inf as None."""
    if hasattr(value, 'item') and callable(value.item) and not isinstance(value, (list, dict)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


def write_json(rows, path):
    _atomic_write(path, json.dumps(_jsonable(list(rows)), indent=1, default=str) + '\n')


def csv_cell(key, value):
    """Return value as one CSV cell: None empty, start 'x y yaw', dicts and lists as JSON.

    (The job spec is one; map_accuracy, in run_job's report, is another.)
    """
    if value is None:
        return ''
    if key == 'start':
        return ' '.join(f'{v:g}' for v in value)
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(_jsonable(value), sort_keys=True)
    return value


def write_csv(rows, path):
    path = pathlib.Path(path)
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', newline='', encoding='utf-8') as f:
        out = csv.DictWriter(f, fieldnames=FIELDS, extrasaction='ignore')
        out.writeheader()
        for row in rows:
            out.writerow({k: csv_cell(k, row.get(k)) for k in FIELDS})
    os.replace(tmp, path)


def write(rows, out_dir):
    """Write out_dir/results.json and results.csv (rows in job order)."""
    write_json(rows, pathlib.Path(out_dir) / 'results.json')
    write_csv(rows, pathlib.Path(out_dir) / 'results.csv')


def _number(value):
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return not isinstance(value, (str, bytes))


def percentile(values, q):
    """Return the q-th percentile (0–100, linear between order statistics) or None if empty."""
    data = sorted(float(v) for v in values if _number(v) and math.isfinite(float(v)))
    if not data:
        return None
    pos = (len(data) - 1) * q / 100.0
    lo = math.floor(pos)
    hi = min(lo + 1, len(data) - 1)
    return data[lo] + (data[hi] - data[lo]) * (pos - lo)


def failed(row):
    """Return True unless the run ended DONE (sweep errors, timeouts and FAILED/ABORTED)."""
    return row.get('status') != SUCCESS


def distribution(values):
    """Return {'p5', 'median', 'p90', 'n'} of the non-missing values."""
    values = [v for v in values if v is not None]
    return {'p5': percentile(values, 5), 'median': percentile(values, 50),
            'p90': percentile(values, 90), 'n': len(values)}


STAT_FIELDS = ('coverage_pct', 'reachable_coverage_pct', 'path_over_oracle', 'collisions',
               'iterations', 'path_length_m', 'wall_duration_s', 'job_wall_s')


def by_strategy(rows):
    """Return {strategy: rows} in first-seen order."""
    groups = {}
    for row in rows:
        groups.setdefault(row.get('strategy'), []).append(row)
    return groups


def strategy_stats(rows):
    """Return one dict per strategy: runs, failures by status, and p5/median/p90 per metric.

    Metrics come from the runs that produced a report (a TIMEOUT or CRASHED run has none);
    collisions also give their total.
    """
    out = []
    for strategy, group in by_strategy(rows).items():
        statuses = {}
        for row in group:
            statuses[row.get('status')] = statuses.get(row.get('status'), 0) + 1
        stats = {'strategy': strategy, 'runs': len(group),
                 'done': statuses.get(SUCCESS, 0),
                 'failures': sum(failed(r) for r in group),
                 'sweep_errors': sum(bool(r.get('sweep_error')) for r in group),
                 'statuses': statuses,
                 'collisions_total': sum(r.get('collisions') or 0 for r in group),
                 'pose_sources': sorted({str(r.get('pose_source')) for r in group})}
        for key in STAT_FIELDS:
            stats[key] = distribution(r.get(key) for r in group)
        out.append(stats)
    return out


def realtime_factor(row, over='wall_duration_s'):
    """Return sim_duration_s / wall_duration_s (or over cpu_duration_s) of a run, or None."""
    sim, wall = row.get('sim_duration_s'), row.get(over)
    return sim / wall if sim and wall else None


def world_stats(rows):
    """Return one dict per world: runs, failures, median coverage and real-time factor."""
    groups = {}
    for row in rows:
        groups.setdefault(row.get('world_label'), []).append(row)
    return [{'world': world, 'runs': len(g), 'failures': sum(failed(r) for r in g),
             'coverage_median': percentile([r.get('reachable_coverage_pct') for r in g], 50),
             'realtime_factor_median': percentile([realtime_factor(r) for r in g], 50),
             'cpu_realtime_factor_median': percentile(
                 [realtime_factor(r, 'cpu_duration_s') for r in g], 50),
             'oracle_tour_m': percentile([r.get('oracle_tour_m') for r in g], 50),
             'wall_median_s': percentile([r.get('job_wall_s') for r in g], 50)}
            for world, g in groups.items()]

"""Exploration benchmark: the standard suite through the sweep, one row per strategy.

Runs ``sweep --suite standard`` (every map in ../shared/data/maps + 100 generated worlds, 10
with walking people, × paper, nearest, explore_lite, info_gain, seed 0, full SLAM; headless
lockstep explorations with run_job, --jobs processes) and prints one table per strategy: runs,
failures (status other than DONE) and of them sweep errors (no report: killed, died, raised),
coverage p5 / median, collisions (total and runs with any), exploration path / oracle tour
median / p90, iterations median, the median real-time factor (sim / wall seconds per run) and
the per-run wall median / p90. The baseline is ``nearest`` in the same run: each strategy's
median coverage minus nearest's (points) and its median path / oracle over nearest's. Then the
total wall time (target: the standard suite in ≤ 60 minutes on 2 cores), the per-run wall
distribution and the slowest runs, so what limits it is visible. summary.html of the sweep is
in the sweep folder.

    python bench/bench_explore.py                 # the standard suite (make bench-explore)
    python bench/bench_explore.py --smoke         # 10 small worlds × paper, nearest (~2 min)
    python bench/bench_explore.py --resume --out runs/bench-explore-XXXX   # finish one
    python bench/bench_explore.py --table runs/bench-explore-XXXX           # reprint
"""

import argparse
import datetime
import json
import os
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
BASELINE = 'nearest'
TARGET_S = 3600.0


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--smoke', action='store_true',
                   help='the smoke suite (10 small generated worlds); bench/results untouched')
    p.add_argument('--out', help='sweep folder (default runs/bench-explore-<timestamp>)')
    p.add_argument('--jobs', type=int, help='processes (default: the CPU count)')
    p.add_argument('--ray', nargs='?', const='auto', help='run on Ray (auto or an address)')
    p.add_argument('--resume', action='store_true', help='continue the sweep in --out')
    p.add_argument('--ground-truth-pose', action='store_true',
                   help='true pose instead of SLAM (not the standard suite)')
    p.add_argument('--max-iterations', type=int, help="default: the suite's")
    p.add_argument('--job-timeout', type=float, default=900.0,
                   help='wall seconds per run (default 900)')
    p.add_argument('--shared', help='shared folder (default $ASLAM_SHARED or ../shared)')
    p.add_argument('--table', metavar='DIR', help='print the table of an earlier sweep and exit')
    p.add_argument('--write', action='store_true',
                   help='with --table: also write bench/results/bench_explore.json from that '
                        'sweep, its worlds named in the notes (for a sweep that is not the '
                        'standard suite, e.g. a sample of it)')
    return p.parse_args(argv)


def percentile(values, q):
    from aslam_eval.sweeps.results import percentile as pct
    return pct(values, q)


def _ratio(a, b):
    return a / b if a is not None and b else None


def _diff(a, b):
    return a - b if a is not None and b is not None else None


def rows_per_strategy(runs):
    """Return one bench row per strategy (baseline comparisons against nearest)."""
    groups = {}
    for r in runs:
        groups.setdefault(r['strategy'], []).append(r)
    rows = []
    for strategy, g in groups.items():
        speed = [r['sim_duration_s'] / r['wall_duration_s'] for r in g
                 if r.get('sim_duration_s') and r.get('wall_duration_s')]
        rows.append({
            'strategy': strategy, 'runs': len(g),
            'failures': sum(r.get('status') != 'DONE' for r in g),
            'sweep_errors': sum(bool(r.get('sweep_error')) for r in g),
            'coverage_p5': percentile([r.get('reachable_coverage_pct') for r in g], 5),
            'coverage_median': percentile([r.get('reachable_coverage_pct') for r in g], 50),
            'collisions': sum(r.get('collisions') or 0 for r in g),
            'runs_with_collisions': sum(bool(r.get('collisions')) for r in g),
            'path_over_oracle_median': percentile([r.get('path_over_oracle') for r in g], 50),
            'path_over_oracle_p90': percentile([r.get('path_over_oracle') for r in g], 90),
            'iterations_median': percentile([r.get('iterations') for r in g], 50),
            'realtime_factor_median': percentile(speed, 50),
            'wall_median_s': percentile([r.get('job_wall_s') for r in g], 50),
            'wall_p90_s': percentile([r.get('job_wall_s') for r in g], 90)})
    base = next((r for r in rows if r['strategy'] == BASELINE), None)
    for row in rows:
        row['coverage_vs_nearest_pt'] = _diff(row['coverage_median'],
                                              base and base['coverage_median'])
        row['path_over_oracle_vs_nearest'] = _ratio(row['path_over_oracle_median'],
                                                    base and base['path_over_oracle_median'])
    return rows


COLUMNS = (('strategy', 'strategy', '<13', 's'), ('runs', 'runs', '>4', 'd'),
           ('failures', 'fail', '>4', 'd'), ('sweep_errors', 'err', '>3', 'd'),
           ('coverage_p5', 'cov p5', '>6', '.1f'), ('coverage_median', 'cov med', '>7', '.1f'),
           ('coverage_vs_nearest_pt', 'Δnear', '>6', '+.1f'),
           ('collisions', 'coll', '>4', 'd'), ('runs_with_collisions', 'c-runs', '>6', 'd'),
           ('path_over_oracle_median', 'p/o med', '>7', '.2f'),
           ('path_over_oracle_p90', 'p/o p90', '>7', '.2f'),
           ('path_over_oracle_vs_nearest', '/near', '>5', '.2f'),
           ('iterations_median', 'iter', '>5', '.0f'),
           ('realtime_factor_median', 'x rt', '>5', '.0f'),
           ('wall_median_s', 'wall med', '>8', '.0f'), ('wall_p90_s', 'wall p90', '>8', '.0f'))


def table(rows):
    head = ' '.join(format(title, align) for _, title, align, _ in COLUMNS)
    lines = [head, '-' * len(head)]
    for row in rows:
        cells = []
        for key, _, align, spec in COLUMNS:
            value = row.get(key)
            cells.append(format('-' if value is None else format(value, spec), align))
        lines.append(' '.join(cells))
    return '\n'.join(lines)


def wall_lines(runs, total_s):
    """Return the total and per-run wall time lines and the five slowest runs."""
    walls = [r.get('job_wall_s') for r in runs if r.get('job_wall_s') is not None]
    p = {q: percentile(walls, q) for q in (5, 50, 90, 100)}

    def f(v):
        return '-' if v is None else f'{v:.0f}'
    lines = [f'total wall {total_s / 60:.1f} min for {len(runs)} runs (target for the standard '
             f'suite: {TARGET_S / 60:.0f} min on 2 cores; {os.cpu_count()} cores here)',
             f'per-run wall s: p5 {f(p[5])}, median {f(p[50])}, p90 {f(p[90])}, '
             f'max {f(p[100])}; sum {sum(walls) / 60:.1f} min of run time']
    slow = sorted((r for r in runs if r.get('job_wall_s') is not None),
                  key=lambda r: -r['job_wall_s'])[:5]
    lines += [f"  slow: {r['world_label']} {r['strategy']}: {r['job_wall_s']:.0f} s, "
              f"{r.get('status')}, {r.get('iterations')} iterations" for r in slow]
    return lines


def write_from_sweep(folder, runs):
    """Write bench_explore.json from a finished (or interrupted) sweep folder's results."""
    from results import write as write_results  # the script's folder is on sys.path
    worlds = sorted({r['world_label'] for r in runs})
    walls = [r.get('job_wall_s') for r in runs]
    pose = sorted({str(r.get('pose_source')) for r in runs})
    write_results('bench_explore', rows_per_strategy(runs),
                  baseline={BASELINE: 'the nearest-frontier strategy in the same sweep'},
                  notes=f'from the sweep folder {folder.name}/ (NOT the standard suite unless '
                        f'its worlds are): {len(worlds)} worlds ({", ".join(worlds)}), '
                        f'{len(runs)} runs, pose source {"/".join(pose)}; per-run wall median '
                        f'{percentile(walls, 50) or 0:.0f} s, p90 {percentile(walls, 90) or 0:.0f}'
                        f' s, sum {sum(w or 0 for w in walls) / 60:.1f} min.')


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.table:
        runs = json.loads((pathlib.Path(args.table) / 'results.json').read_text())
        print(table(rows_per_strategy(runs)))
        if args.write:
            write_from_sweep(pathlib.Path(args.table), runs)
        return 0
    from aslam_eval import sweep
    name = 'smoke' if args.smoke else 'standard'
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = pathlib.Path(args.out or ROOT / 'runs' / f'bench-explore-{name}-{stamp}')
    argv = ['--suite', name, '--out', str(out), '--job-timeout', str(args.job_timeout)]
    for flag, value in (('--jobs', args.jobs), ('--max-iterations', args.max_iterations),
                        ('--shared', args.shared)):
        if value is not None:
            argv += [flag, str(value)]
    if args.ray:
        argv += ['--ray', args.ray]
    if args.resume:
        argv.append('--resume')
    if args.ground_truth_pose:
        argv.append('--ground-truth-pose')
    t0 = time.monotonic()
    code = sweep.main(argv)
    total_s = time.monotonic() - t0
    if code not in (0, 130):
        return code
    runs = json.loads((out / 'results.json').read_text()) if (out / 'results.json').exists() \
        else []
    rows = rows_per_strategy(runs)
    pose = 'ground-truth pose' if args.ground_truth_pose else 'full SLAM'
    print()
    print(f'exploration benchmark, {name} suite, {pose}; baseline: {BASELINE} in the same run')
    print(table(rows))
    print('\n'.join(wall_lines(runs, total_s)))
    print(f'summary: {out / "summary.html"}')
    if code == 130:
        print('interrupted: bench/results not written; finish with --resume --out', out)
        return code
    if args.smoke:
        print('(smoke suite: bench/results/bench_explore.json not written)')
        return 0
    from results import write as write_results  # the script's folder is on sys.path
    walls = [r.get('job_wall_s') for r in runs]
    write_results('bench_explore', rows,
                  baseline={BASELINE: 'the nearest-frontier strategy in the same run '
                            '(Δnear: median coverage minus its, points; /near: median path / '
                            'oracle over its)'},
                  notes=f'standard suite ({len({r["world_label"] for r in runs})} worlds, '
                        f'{len(runs)} runs), {pose}, --jobs {args.jobs or os.cpu_count()}; '
                        f'total wall {total_s / 60:.1f} min (target 60 min on 2 cores); '
                        f'per-run wall median {percentile(walls, 50) or 0:.0f} s, p90 '
                        f'{percentile(walls, 90) or 0:.0f} s; sweep folder {out.name}/.')
    return 0


if __name__ == '__main__':
    sys.exit(main())

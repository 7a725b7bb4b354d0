"""Exploration benchmark: the demo per world × strategy × seed, sequentially, one table.

Runs ``aslam_bringup demo`` (the whole stack, one process per node, --no-bag --no-bridge) for
each world × strategy × seed and prints one table: status (DONE runs, finished at home),
coverage of the AOI against ground truth (mean and worst), reachable coverage, iterations,
true path length of the exploration (until the drive home starts) and in total, path length
until 95 % coverage, sim and wall time, collisions. The baseline is the ``nearest`` strategy
in the same run: ``/nearest`` is each strategy's path to 95 % over nearest's, and a line per
world compares paper with nearest. The paper's result on paper_corridor: 99.55 % in 13
iterations, ~30.3 m.

The default covers what fits in ~15 minutes on this 2-core machine: paper_corridor × paper,
nearest × seeds 0 1 2 (6 runs of ~2 min). ``--full`` is the issue's matrix: paper_corridor
and every map in ../shared/data/maps × all four strategies × 3 seeds (84 runs, hours).

    python bench/bench_explore.py                       # default (6 runs)
    python bench/bench_explore.py --full                # the whole matrix
    python bench/bench_explore.py --worlds warehouse --strategies paper --seeds 0 --speed 3
    python bench/bench_explore.py --table runs/bench-XXXX/bench.json    # reprint a table
"""

import argparse
import datetime
import json
import pathlib
import statistics
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
MAPS = ROOT.parent / 'shared' / 'data' / 'maps'
DEMO = ROOT / 'install' / 'aslam_bringup' / 'lib' / 'aslam_bringup' / 'demo'
STRATEGIES = ('paper', 'nearest', 'explore_lite', 'info_gain')
BASELINE = 'nearest'


DEFAULT_WORLDS = ['paper_corridor']
DEFAULT_STRATEGIES = ['paper', BASELINE]


def all_worlds():
    return ['paper_corridor'] + sorted(str(p) for p in MAPS.glob('*.yaml'))


def resolve_world(name):
    """Return a built-in name or a map path; a bare shared map name becomes its YAML path."""
    if name.endswith(('.yaml', '.yml')) or name in ('paper_corridor', 'small_rooms'):
        return name
    path = MAPS / f'{name}.yaml'
    return str(path) if path.exists() else name


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--full', action='store_true',
                   help='paper_corridor + every shared map × all strategies × 3 seeds')
    p.add_argument('--worlds', nargs='+',
                   help='built-in names, shared map names or map YAML paths '
                        '(default: paper_corridor)')
    p.add_argument('--strategies', nargs='+', help='default: paper nearest')
    p.add_argument('--seeds', nargs='+', type=int, default=[0, 1, 2])
    p.add_argument('--table', help='print the table of an earlier bench.json and exit')
    p.add_argument('--speed', type=float, default=2.0, help='sim speed factor (default 2)')
    p.add_argument('--max-iterations', type=int, default=50)
    p.add_argument('--timeout', type=float, default=1500.0, help='wall seconds per run')
    p.add_argument('--out', help='folder for the runs (default runs/bench-<timestamp>)')
    p.add_argument('--set', action='append', default=[], help='passed on to the demo')
    args = p.parse_args(argv)
    if args.worlds is None:
        args.worlds = all_worlds() if args.full else DEFAULT_WORLDS
    args.worlds = [resolve_world(w) for w in args.worlds]
    if args.strategies is None:
        args.strategies = list(STRATEGIES) if args.full else DEFAULT_STRATEGIES
    return args


def world_label(world):
    return pathlib.Path(world).stem if world.endswith(('.yaml', '.yml')) else world


def run_one(args, world, strategy, seed, out):
    cmd = [sys.executable, str(DEMO), '--world', world, '--strategy', strategy, '--seed',
           str(seed), '--speed', str(args.speed), '--max-iterations', str(args.max_iterations),
           '--out', str(out), '--no-bag', '--no-bridge', '--timeout', str(args.timeout)]
    for item in args.set:
        cmd += ['--set', item]
    t0 = time.monotonic()
    with open(out.parent / f'{out.name}.log', 'w') as log:
        try:
            subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT,
                           timeout=args.timeout + 300)
        except subprocess.TimeoutExpired:
            pass
    wall = time.monotonic() - t0
    try:
        report = json.loads((out / 'report.json').read_text())
    except (OSError, ValueError):
        report = {'status': 'NO REPORT'}
    report['bench_wall_s'] = wall
    return report


def _mean(values):
    values = [v for v in values if v is not None]
    return statistics.fmean(values) if values else None


def _fmt(value, spec='.1f'):
    return '-' if value is None else format(value, spec)


def summary(rows):
    """Return one dict per world × strategy: counts and means over seeds (None = no data)."""
    groups = {}
    for r in rows:
        groups.setdefault((r['world_label'], r['strategy']), []).append(r)
    p95 = {key: _mean([r.get('path_length_to_95pct_m') for r in g]) for key, g in groups.items()}
    out = []
    for (w, s), g in groups.items():
        cov = [r.get('coverage_pct') for r in g]
        base = p95.get((w, BASELINE))
        out.append({
            'world': w, 'strategy': s, 'runs': len(g),
            'done': sum(r.get('status') == 'DONE' for r in g),
            'home': sum(bool(r.get('finished_at_home')) for r in g),
            'cov %': _mean(cov), 'min %': min((c for c in cov if c is not None), default=None),
            'reach %': _mean([r.get('reachable_coverage_pct') for r in g]),
            'iter': _mean([r.get('iterations') for r in g]),
            'expl m': _mean([r.get('exploration_path_m') for r in g]),
            'path m': _mean([r.get('path_length_m') for r in g]), 'path95': p95[(w, s)],
            '/nearest': p95[(w, s)] / base if p95[(w, s)] and base else None,
            'sim s': _mean([r.get('sim_duration_s') for r in g]),
            'wall s': _mean([r.get('bench_wall_s') for r in g]),
            'coll': sum(r.get('collisions') or 0 for r in g)})
    return out


def table(rows):
    """Return the results table: one line per world × strategy (means over seeds)."""
    lines_in = summary(rows)
    p95 = {(x['world'], x['strategy']): x['path95'] for x in lines_in}
    head = (f"{'world':<18} {'strategy':<12} {'runs':>4} {'done':>4} {'home':>4} "
            f"{'cov %':>7} {'min %':>7} {'reach %':>7} {'iter':>5} {'expl m':>7} "
            f"{'path m':>7} {'path95':>7} {'/nearest':>8} {'sim s':>7} {'wall s':>7} "
            f"{'coll':>4}")
    lines = [head, '-' * len(head)]
    for x in lines_in:
        lines.append(
            f"{x['world']:<18} {x['strategy']:<12} {x['runs']:>4} {x['done']:>4} "
            f"{x['home']:>4} {_fmt(x['cov %'], '.2f'):>7} {_fmt(x['min %'], '.2f'):>7} "
            f"{_fmt(x['reach %'], '.2f'):>7} {_fmt(x['iter']):>5} {_fmt(x['expl m']):>7} "
            f"{_fmt(x['path m']):>7} {_fmt(x['path95']):>7} {_fmt(x['/nearest'], '.2f'):>8} "
            f"{_fmt(x['sim s'], '.0f'):>7} {_fmt(x['wall s'], '.0f'):>7} {x['coll']:>4}")
    if any(w == 'paper_corridor' for w, _ in p95):
        lines.append(f"{'(Mihalik 2022)':<18} {'paper':<12} {1:>4} {'':>4} {'':>4} "
                     f"{99.55:>7.2f} {'':>7} {'':>7} {13:>5.1f} {30.3:>7.1f}")
    lines.append('')
    for w in dict.fromkeys(w for w, _ in p95):
        paper, nearest = p95.get((w, 'paper')), p95.get((w, BASELINE))
        if paper is not None and nearest is not None:
            verdict = 'no worse' if paper <= nearest else 'WORSE'
            lines.append(f'{w}: path to 95 % coverage, paper {paper:.1f} m vs nearest '
                         f'{nearest:.1f} m ({paper / nearest:.2f}x): paper {verdict}')
    return '\n'.join(lines)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.table:
        print(table(json.loads(pathlib.Path(args.table).read_text())))
        return 0
    if not DEMO.exists():
        sys.exit(f'{DEMO} is not installed: run `make setup` first')
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out_root = pathlib.Path(args.out or ROOT / 'runs' / f'bench-{stamp}')
    out_root.mkdir(parents=True, exist_ok=True)
    combos = [(w, s, k) for w in args.worlds for s in args.strategies for k in args.seeds]
    rows = []
    for i, (world, strategy, seed) in enumerate(combos, 1):
        label = world_label(world)
        out = out_root / f'{label}-{strategy}-{seed}'
        report = run_one(args, world, strategy, seed, out)
        report.update(world_label=label, strategy=strategy, seed=seed)
        rows.append(report)
        print(f"[{i}/{len(combos)}] {label} {strategy} seed {seed}: {report.get('status')} "
              f"coverage {_fmt(report.get('coverage_pct'), '.2f')} % in "
              f"{report.get('iterations', '-')} iterations, "
              f"{_fmt(report.get('path_length_m'))} m, collisions {report.get('collisions')}, "
              f"{report['bench_wall_s']:.0f} s wall  ({out})", flush=True)
    (out_root / 'bench.json').write_text(json.dumps(rows, indent=2, default=str) + '\n')
    print()
    print(f'exploration benchmark, speed {args.speed:g}, max_iterations {args.max_iterations} '
          f'(paper on paper_corridor: 99.55 % in 13 iterations, 30.3 m); baseline: {BASELINE}')
    print(table(rows))
    from results import write as write_results
    write_results('bench_explore', summary(rows),
                  baseline={BASELINE: 'the nearest-frontier strategy in the same run '
                            '(/nearest = path to 95 % over its)',
                            'Mihalik et al. 2022, paper_corridor': '99.55 % in 13 iterations, '
                            '30.3 m'},
                  notes=f'speed {args.speed:g}, max_iterations {args.max_iterations}, seeds '
                        f'{" ".join(map(str, args.seeds))}; means over seeds; runs in '
                        f'{out_root.name}/.')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Equivalence bench: the ROS demo and explore_batch on the same worlds and seeds.

For 3 worlds × 2 seeds (strategy paper) it runs ``demo`` (the whole ROS stack, --no-bag
--no-bridge, sequentially) and ``aslam_eval.batch.run_job`` on the same job, and prints one
row per pair: both statuses, coverage of the AOI against ground truth, iterations, sim/wall,
and whether they agree by issue 19's criteria (same status, coverage within 1 point,
iterations within 30 %). The baseline is the demo itself. About 15 minutes of CPU.

    python bench/bench_equivalence.py
    python bench/bench_equivalence.py --worlds small_rooms --seeds 0
"""

import argparse
import datetime
import json
import pathlib
import sys

import results

ROOT = pathlib.Path(__file__).resolve().parent.parent
MAPS = ROOT.parent / 'shared' / 'data' / 'maps'
DEFAULT_WORLDS = ['small_rooms', 'paper_corridor', str(MAPS / 'three_rooms.yaml')]


def label(world):
    return pathlib.Path(world).stem if world.endswith(('.yaml', '.yml')) else world


def main(argv=None):
    from aslam_eval.batch import run_job
    from aslam_eval.batch.compare import compare, compare_repeated, run_demo
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--worlds', nargs='+', default=DEFAULT_WORLDS)
    p.add_argument('--seeds', nargs='+', type=int, default=[0, 1])
    p.add_argument('--strategy', default='paper')
    p.add_argument('--repeats', type=int, default=1,
                   help='demo runs per job (the demo is not deterministic; default 1)')
    p.add_argument('--out', help='folder for the runs (default runs/equivalence-<timestamp>)')
    args = p.parse_args(argv)
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = pathlib.Path(args.out or ROOT / 'runs' / f'equivalence-{stamp}')
    rows = []
    for world in args.worlds:
        for seed in args.seeds:
            name = f'{label(world)}-{seed}'
            demos = []
            for rep in range(args.repeats):
                print(f'[equivalence] {name}: demo run {rep + 1}/{args.repeats} ...', flush=True)
                demos.append(run_demo(ROOT, world, args.strategy, seed,
                                      out / f'{name}-demo' / str(rep)))
            print(f'[equivalence] {name}: explore_batch ...', flush=True)
            batch = run_job({'world': world, 'start': None, 'strategy': args.strategy,
                             'seed': seed, 'max_iterations': 50,
                             'out': str(out / f'{name}-batch')})
            rows.append(compare(label(world), seed, demos[0], batch) if args.repeats == 1
                        else compare_repeated(label(world), seed, demos, batch))
            print('[equivalence] ' + json.dumps(rows[-1]), flush=True)
    keys = list(rows[0]) if rows else []
    widths = {k: max(len(k), *(len(str(r[k])) for r in rows)) for k in keys}
    print('  '.join(k.ljust(widths[k]) for k in keys))
    for r in rows:
        print('  '.join(str(r[k]).ljust(widths[k]) for k in keys))
    agree = sum(r['agree'] for r in rows)
    print(f'{agree} of {len(rows)} pairs agree (status, coverage ±1 point, iterations ±30 %)')
    if args.repeats > 1:
        inside = sum(r['iter in demo range'] for r in rows)
        print(f"{inside} of {len(rows)} batch iteration counts lie in the demo runs' range")
    results.write('bench_equivalence', rows, baseline={'reference': 'the ROS demo, same job'},
                  notes=f"{agree} of {len(rows)} pairs agree by issue 19's criteria (same "
                        'status, coverage within 1 point, iterations within 30 %'
                        + (f', against the median of {args.repeats} demo runs' if args.repeats > 1
                           else '') + f'); strategy {args.strategy}; demo at its default '
                        '--speed.')
    return 0


if __name__ == '__main__':
    sys.exit(main())

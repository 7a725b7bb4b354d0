"""explore_batch speed: sim time over wall (and CPU) time per built-in world, one core.

For every built-in world (aslam_sim.worlds.BUILTIN), strategy paper, seed 0, it runs
``aslam_eval.batch.run_job`` in this process and prints status, coverage of the AOI against
ground truth, iterations, sim duration, wall and CPU time of the loop, and the real-time
factors sim/wall and sim/CPU (CPU time is robust on a shared machine). The baseline is the
ROS demo's sim/wall on paper_corridor in the same run (``--skip-demo`` leaves it out); the
issue's target is >= 30x on paper_corridor.

    python bench/bench_explore_batch.py
    python bench/bench_explore_batch.py --skip-demo --worlds paper_corridor --seeds 0 1
"""

import argparse
import datetime
import pathlib
import sys
import time

import results

ROOT = pathlib.Path(__file__).resolve().parent.parent
TARGET = 30.0


def main(argv=None):
    from aslam_eval.batch import run_job
    from aslam_eval.batch.compare import run_demo
    from aslam_sim.worlds import BUILTIN
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--worlds', nargs='+', default=sorted(BUILTIN))
    p.add_argument('--seeds', nargs='+', type=int, default=[0])
    p.add_argument('--strategy', default='paper')
    p.add_argument('--skip-demo', action='store_true',
                   help='no baseline demo run on paper_corridor')
    p.add_argument('--out', help='folder for the runs (default runs/bench-batch-<timestamp>)')
    args = p.parse_args(argv)
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = pathlib.Path(args.out or ROOT / 'runs' / f'bench-batch-{stamp}')
    rows = []
    for world in args.worlds:
        for seed in args.seeds:
            cpu0 = time.process_time()
            r = run_job({'world': world, 'start': None, 'strategy': args.strategy,
                         'seed': seed, 'max_iterations': 50,
                         'out': str(out / f'{world}-{seed}')})
            cpu = time.process_time() - cpu0
            rows.append({'world': world, 'seed': seed, 'status': r['status'],
                         'cov %': r['coverage_pct'], 'iter': r['iterations'],
                         'sim s': round(r['sim_duration_s'], 1),
                         'wall s': round(r['wall_duration_s'], 1), 'cpu s': round(cpu, 1),
                         'sim/wall': r['real_time_factor'],
                         'sim/cpu': round(r['sim_duration_s'] / cpu, 2)})
            print(rows[-1], flush=True)
    baseline = {'target sim/wall (paper_corridor)': TARGET}
    if not args.skip_demo:
        demo = run_demo(ROOT, 'paper_corridor', args.strategy, 0, out / 'demo-paper_corridor')
        s, w = demo.get('sim_duration_s'), demo.get('wall_duration_s')
        baseline['demo sim/wall (paper_corridor)'] = round(s / w, 2) if s and w else None
        baseline['demo status'] = demo.get('status')
        baseline['demo cov %'] = demo.get('coverage_pct')
        baseline['demo iter'] = demo.get('iterations')
    keys = list(rows[0])
    widths = {k: max(len(k), *(len(str(r[k])) for r in rows)) for k in keys}
    print('  '.join(k.ljust(widths[k]) for k in keys))
    for r in rows:
        print('  '.join(str(r[k]).ljust(widths[k]) for k in keys))
    print('baseline: ' + ', '.join(f'{k} {v}' for k, v in baseline.items()))
    results.write('bench_explore_batch', rows, baseline=baseline,
                  notes='explore_batch in one process (one core), strategy '
                        f'{args.strategy}; sim/wall over the exploration loop, sim/cpu over '
                        'the whole run_job; the baseline is the ROS demo (7 node processes, '
                        '--speed 2) in the same run.')
    return 0


if __name__ == '__main__':
    sys.exit(main())

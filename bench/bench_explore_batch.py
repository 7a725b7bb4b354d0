"""explore_batch speed: sim time over wall and CPU time per world, one core, with a baseline.

For every built-in world (aslam_sim.worlds.BUILTIN) and a few small generated buildings
(aslam_eval.worldgen.generate), strategy paper, it runs ``aslam_eval.batch.run_job`` once per
seed in a fresh process (one core each, one after the other) and prints status, coverage of
the AOI against ground truth, iterations, sim duration, the loop's wall time, the run's CPU
time (run_job: build, loop, outputs; imports done before) and the real-time factors sim/wall
and sim/CPU (CPU time is what holds on a shared machine; the issue's target is >= 30x sim/wall
on paper_corridor on an otherwise idle core).

Baseline in the same run: ``--baseline-ref REF`` runs the same jobs with the code of git
commit REF (``git archive`` into a temporary folder, its packages first on PYTHONPATH), so
the table shows before / after and whether the runs' decisions moved (status, iterations,
coverage). ``--demo`` also runs the ROS demo on paper_corridor (7 node processes, --speed 2).

    python bench/bench_explore_batch.py --baseline-ref main
    python bench/bench_explore_batch.py --worlds paper_corridor --generated --seeds 0 1
"""

import argparse
import datetime
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import results

ROOT = pathlib.Path(__file__).resolve().parent.parent
TARGET = 30.0
GENERATED = ('office:0:14x12', 'hall:1:12x10')     # kind:seed:WxH (m), small and quick
GENERATED_MAX_SIM_S = 600.0


def worker(spec):
    """Run one job in this process; print its figures as one JSON line (--worker)."""
    import matplotlib.pyplot  # noqa: F401 - imported before the timing (report.png)

    from aslam_eval.batch import run_job
    job = json.loads(spec)
    world = job['world']
    if world.startswith('gen:'):
        from aslam_eval import worldgen
        _, kind, seed, size = world.split(':')
        w, h = (float(v) for v in size.split('x'))
        job['world'] = str(worldgen.write(worldgen.generate(kind, int(seed), (w, h)),
                                          job['out'], f'{kind}_{seed}'))
    cpu0 = time.process_time()
    r = run_job(job)
    cpu = time.process_time() - cpu0
    print(json.dumps({'status': r['status'], 'cov %': r['coverage_pct'],
                      'iter': r['iterations'], 'sim s': r['sim_duration_s'],
                      'wall s': r['wall_duration_s'], 'cpu s': cpu,
                      'path m': r['path_length_m']}))


def run_one(job, pythonpath=None):
    env = dict(os.environ)
    if pythonpath:
        env['PYTHONPATH'] = os.pathsep.join([*pythonpath, env.get('PYTHONPATH', '')])
    proc = subprocess.run([sys.executable, __file__, '--worker', json.dumps(job)],
                          capture_output=True, text=True, env=env, timeout=3600,
                          cwd=tempfile.gettempdir())
    if proc.returncode != 0:
        raise RuntimeError(f'job {job["world"]} failed: {proc.stderr.strip()[-2000:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def archive(ref, into):
    """Unpack git commit ref's tree into folder into; return its package folders."""
    tar = subprocess.run(['git', '-C', str(ROOT), 'archive', ref], capture_output=True,
                         check=True).stdout
    subprocess.run(['tar', '-x', '-C', str(into)], input=tar, check=True)
    return sorted(str(p) for p in pathlib.Path(into).glob('aslam_*') if p.is_dir())


def figures(r):
    return {'sim/wall': round(r['sim s'] / r['wall s'], 2) if r['wall s'] else None,
            'sim/cpu': round(r['sim s'] / r['cpu s'], 2) if r['cpu s'] else None}


def main(argv=None):
    from aslam_sim.worlds import BUILTIN
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--worlds', nargs='*', default=sorted(BUILTIN))
    p.add_argument('--generated', nargs='*', default=list(GENERATED),
                   help='generated worlds kind:seed:WxH (default: %(default)s)')
    p.add_argument('--seeds', nargs='+', type=int, default=[0])
    p.add_argument('--strategy', default='paper')
    p.add_argument('--baseline-ref', help='git commit whose code runs the same jobs')
    p.add_argument('--demo', action='store_true', help='also run the ROS demo (paper_corridor)')
    p.add_argument('--out', help='folder for the runs (default runs/bench-batch-<timestamp>)')
    p.add_argument('--worker', help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        worker(args.worker)
        return 0
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = pathlib.Path(args.out or ROOT / 'runs' / f'bench-batch-{stamp}').resolve()
    worlds = [(w, w, None) for w in args.worlds] + \
        [(f'gen:{g}', g.split(':')[0] + '_' + g.split(':')[1], GENERATED_MAX_SIM_S)
         for g in args.generated]
    base_path = None
    tmp = tempfile.TemporaryDirectory(prefix='bench-batch-base-')
    if args.baseline_ref:
        base_path = archive(args.baseline_ref, tmp.name)
    # compiled kernels (numba) are built and cached on a tree's first run: not timed
    warm = {'world': 'small_rooms', 'start': None, 'strategy': args.strategy, 'seed': 0,
            'max_iterations': 1, 'max_sim_s': 5.0}
    run_one({**warm, 'out': str(out / 'warm-up')})
    if base_path:
        run_one({**warm, 'out': str(out / 'warm-up-baseline')}, base_path)
    rows = []
    for world, name, max_sim in worlds:
        for seed in args.seeds:
            job = {'world': world, 'start': None, 'strategy': args.strategy, 'seed': seed,
                   'max_iterations': 50}
            if max_sim:
                job['max_sim_s'] = max_sim
            new = run_one({**job, 'out': str(out / f'{name}-{seed}')})
            row = {'world': name, 'seed': seed, 'status': new['status'],
                   'cov %': new['cov %'], 'iter': new['iter'], 'sim s': round(new['sim s'], 1),
                   'wall s': round(new['wall s'], 1), 'cpu s': round(new['cpu s'], 1),
                   **figures(new)}
            if base_path:
                old = run_one({**job, 'out': str(out / f'{name}-{seed}-baseline')}, base_path)
                f = figures(old)
                row.update({'base sim/wall': f['sim/wall'], 'base sim/cpu': f['sim/cpu'],
                            'cpu speed-up': round(old['cpu s'] / new['cpu s'], 2),
                            'same run': all(old[k] == new[k] for k in
                                            ('status', 'iter', 'cov %', 'sim s', 'path m'))})
            rows.append(row)
            print(row, flush=True)
    tmp.cleanup()
    baseline = {'target sim/wall (paper_corridor)': TARGET}
    if args.baseline_ref:
        rev = subprocess.run(['git', '-C', str(ROOT), 'rev-parse', '--short', args.baseline_ref],
                             capture_output=True, text=True).stdout.strip()
        baseline['baseline code'] = f'{args.baseline_ref} ({rev}), same jobs, same run'
    if args.demo:
        from aslam_eval.batch.compare import run_demo
        demo = run_demo(ROOT, 'paper_corridor', args.strategy, 0, out / 'demo-paper_corridor')
        s, w = demo.get('sim_duration_s'), demo.get('wall_duration_s')
        baseline['demo sim/wall (paper_corridor)'] = round(s / w, 2) if s and w else None
    keys = list(rows[0])
    widths = {k: max(len(k), *(len(str(r.get(k))) for r in rows)) for k in keys}
    print('  '.join(k.ljust(widths[k]) for k in keys))
    for r in rows:
        print('  '.join(str(r.get(k)).ljust(widths[k]) for k in keys))
    print('baseline: ' + ', '.join(f'{k} {v}' for k, v in baseline.items()))
    results.write('bench_explore_batch', rows, baseline=baseline,
                  notes='explore_batch, one process per run (one core), strategy '
                        f'{args.strategy}; sim/wall over the exploration loop, sim/cpu over '
                        'the whole run_job (imports before it); generated worlds are capped '
                        f'at {GENERATED_MAX_SIM_S:g} s of sim. "same run": status, '
                        'iterations, coverage, sim duration and path length equal to the '
                        "baseline code's run. Wall time is only meaningful on an idle core.")
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Equivalence with the ROS stack: run the demo and explore_batch on one job, compare.

The criteria of issue 19: same status, coverage within 1 percentage point, iterations within
30 %. ``run_demo`` runs the installed ``demo`` (--no-bag --no-bridge) as a subprocess;
``compare`` returns one table row. Used by tests/test_explore_batch_equivalence.py and
bench/bench_equivalence.py.
"""

import json
import pathlib
import statistics
import subprocess
import sys

COVERAGE_POINTS = 1.0
ITERATIONS_SHARE = 0.30


def demo_executable(root):
    """Return the installed demo under the repository root (it may not exist)."""
    return pathlib.Path(root) / 'install' / 'aslam_bringup' / 'lib' / 'aslam_bringup' / 'demo'


def run_demo(root, world, strategy, seed, out, max_iterations=50, timeout_s=900.0):
    """Run the ROS demo; return its report dict ({'status': 'NO REPORT'} if none)."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, str(demo_executable(root)), '--world', world, '--strategy', strategy,
           '--seed', str(seed), '--max-iterations', str(max_iterations), '--out', str(out),
           '--no-bag', '--no-bridge', '--timeout', str(timeout_s)]
    with open(out / 'demo.log', 'w') as log:
        try:
            subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, timeout=timeout_s + 300)
        except subprocess.TimeoutExpired:
            pass
    try:
        return json.loads((out / 'report.json').read_text())
    except (OSError, ValueError):
        return {'status': 'NO REPORT'}


def compare(label, seed, demo, batch):
    """Return one row: both runs' status, coverage, iterations, speed, and the verdicts."""
    dc, bc = demo.get('coverage_pct'), batch.get('coverage_pct')
    di, bi = demo.get('iterations'), batch.get('iterations')
    same_status = demo.get('status') == batch.get('status')
    cov_ok = dc is not None and bc is not None and abs(dc - bc) <= COVERAGE_POINTS
    it_ok = di is not None and bi is not None and abs(di - bi) <= ITERATIONS_SHARE * max(di, 1)

    def speed(r):
        s, w = r.get('sim_duration_s'), r.get('wall_duration_s')
        return round(s / w, 2) if s and w else None
    return {'world': label, 'seed': seed,
            'demo status': demo.get('status'), 'batch status': batch.get('status'),
            'demo cov %': dc, 'batch cov %': bc, 'demo iter': di, 'batch iter': bi,
            'demo sim/wall': speed(demo), 'batch sim/wall': speed(batch),
            'status ok': same_status, 'cov ok': cov_ok, 'iter ok': it_ok,
            'agree': same_status and cov_ok and it_ok}


def compare_repeated(label, seed, demos, batch):
    """Return one row for several demo runs of one job: their spread, then the verdicts.

    The ROS demo is not deterministic (message timing decides which frontier a selection
    sees), so one demo run is one sample. The batch run is compared with the demo runs'
    median by the same criteria as :func:`compare` ('agree'), and its iterations also with
    the demo runs' own range ('iter in demo range').
    """
    iters = sorted(d['iterations'] for d in demos if d.get('iterations') is not None)
    covs = sorted(d['coverage_pct'] for d in demos if d.get('coverage_pct') is not None)
    statuses = [d.get('status') for d in demos]
    status = max(set(statuses), key=statuses.count) if statuses else None

    def median(xs):
        return statistics.median(xs) if xs else None
    middle = {'status': status, 'coverage_pct': median(covs), 'iterations': median(iters),
              'sim_duration_s': None}
    row = compare(label, seed, middle, batch)
    del row['demo sim/wall']
    bi = batch.get('iterations')
    row.update({'demo runs': len(demos), 'demo statuses': '/'.join(map(str, statuses)),
                'demo iter range': f'{iters[0]}–{iters[-1]}' if iters else None,
                'demo cov range': f'{covs[0]:.2f}–{covs[-1]:.2f}' if covs else None,
                'iter in demo range': bool(iters) and bi is not None
                and iters[0] <= bi <= iters[-1]})
    return row

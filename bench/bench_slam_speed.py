"""Per-scan speed of the SLAM core against aslam_slam as of another commit, in the same run.

MIT CSAIL (the dense log: 361 beams, 4.7 scans/s) and BreezySLAM exp1, scans alone and with raw
odometry, and Intel with drifted odometry (seed 1), run as bench_slam runs them (every scan,
then the global pass where it runs), with this checkout's aslam_slam and with aslam_slam as of
git REF (git archive into the temp directory, kept per commit with its numba cache). Each pair
runs at the same time in two single-worker pools after a warm-up, so both see the same machine
load. Prints accuracy (ATE or revisit median, as bench_slam), loop closures and the per-scan
time (all per-scan work: median, p90 of the scan's CPU time; wall median beside) side by side;
writes bench/results/bench_slam_speed.json.

    python bench/bench_slam_speed.py [--baseline-ref main]
"""

import argparse
import concurrent.futures as cf
import multiprocessing
import os
import pathlib
import sys
import time

from bench_slam import INPUTS, LOG_NAMES, ROOT, _config, _read, job_log

# per-scan work on the dense log (MIT CSAIL) and the others, each input
SPEED_JOBS = (('csail', 'odom'), ('csail', 'scans'), ('exp1', 'odom'), ('exp1', 'scans'),
              ('intel', 'drift', 1))


def _ref_package(ref):
    """Return a directory holding aslam_slam as of git ref (extracted once per commit).

    Kept under the system's temp directory by commit, so its numba cache survives between
    runs. Exit code 2 and one line if ref is not a commit of this repository.
    """
    import subprocess
    import tempfile
    done = subprocess.run(['git', '-C', str(ROOT), 'rev-parse', '--verify', f'{ref}^{{commit}}'],
                          capture_output=True, text=True)
    if done.returncode:
        print(f'bench_slam_speed: --baseline-ref: {ref!r} is not a commit here', file=sys.stderr)
        raise SystemExit(2)
    sha = done.stdout.strip()
    top = pathlib.Path(tempfile.gettempdir()) / f'aslam-bench-ref-{sha[:12]}'
    if not (top / 'aslam_slam' / 'aslam_slam' / '__init__.py').exists():
        top.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(['git', '-C', str(ROOT), 'archive', sha, 'aslam_slam/aslam_slam'],
                                 capture_output=True, check=True).stdout
        subprocess.run(['tar', '-x', '-C', str(top)], input=archive, check=True)
    return sha, top / 'aslam_slam'


def _use_package(path):
    """Pool initializer: import aslam_slam from the folder path holds (None: this checkout's).

    The package is loaded from that copy by file location and registered as aslam_slam, so
    its submodules (``from aslam_slam import pipeline``) come from the same copy.
    """
    if path is None:
        return
    import importlib.util
    folder = pathlib.Path(path) / 'aslam_slam'
    spec = importlib.util.spec_from_file_location(
        'aslam_slam', folder / '__init__.py', submodule_search_locations=[str(folder)])
    module = importlib.util.module_from_spec(spec)
    sys.modules['aslam_slam'] = module
    spec.loader.exec_module(module)


def job_warm(_):
    """Compile (or load) the numba kernels of whichever aslam_slam this process imports."""
    from aslam_slam import pipeline
    for log in ('csail', 'exp1'):
        rec = _read(log).subset(0, 120)
        for mode in ('odom', 'scans'):
            pipeline.run(rec, _config(log, mode), use_odometry=mode == 'odom', finalize=True)
    import aslam_slam
    return 'warm', {'package': str(pathlib.Path(aslam_slam.__file__).parent)}


def speed_comparison(ref, t0):
    """Run SPEED_JOBS with this code and with ref's aslam_slam, side by side; print, write.

    Two single-worker pools, one per code, take the jobs in the same order at the same
    time, so both see the same machine load. Per-scan CPU time (the scan's thread time) is
    the figure to compare on a shared machine; wall time is beside it.
    """
    sha, package = _ref_package(ref)
    ctx = multiprocessing.get_context('spawn')
    load0 = os.getloadavg()
    out = {}
    pools = {side: cf.ProcessPoolExecutor(1, mp_context=ctx, max_tasks_per_child=1,
                                          initializer=_use_package, initargs=(path,))
             for side, path in (('new', None), ('ref', str(package)))}
    try:
        for pool in pools.values():
            pool.submit(job_warm, None).result()
        for spec in SPEED_JOBS:
            futures = {side: pool.submit(job_log, *spec) for side, pool in pools.items()}
            for side, f in futures.items():
                key, value = f.result()
                out.setdefault(key, {})[side] = value
            print(f'{key} done, {time.perf_counter() - t0:.0f} s', file=sys.stderr, flush=True)
    finally:
        for pool in pools.values():
            pool.shutdown()
    head = ('case', 'input', 'metric', 'this code', f'{ref} ({sha[:8]})',
            'CPU ms/scan median', 'CPU ms/scan p90', 'wall ms/scan median', 'loop closures')
    rows = []
    for v in out.values():
        new, old = v['new'], v['ref']
        metric = 'ATE RMSE m' if new['log'] == 'intel' else 'revisit median m'
        if new.get('pass_ran'):
            metric += ', after the global pass'

        def pair(k, new=new, old=old):
            return f'{new[k]:.2f} vs {old[k]:.2f}'
        what = INPUTS[new['mode']] + (f', seed {new["seed"]}' if new['seed'] is not None else '')
        rows.append((LOG_NAMES[new['log']], what, metric, f'{new["value"]:.4f}',
                     f'{old["value"]:.4f}', pair('cpu_median'), pair('cpu_p90'),
                     pair('ms_median'), f'{new["loops"]} vs {old["loops"]}'))
    table = [head] + rows
    widths = [max(len(str(row[k])) for row in table) for k in range(len(head))]
    for n, row in enumerate(table):
        print(' | '.join(str(c).ljust(w) for c, w in zip(row, widths)))
        if n == 0:
            print('-+-'.join('-' * w for w in widths))
    from results import write as write_results
    write_results('bench_slam_speed', [dict(zip(head, row)) for row in rows],
                  baseline={'what': f'aslam_slam as of {ref} ({sha}), same jobs, same run'},
                  notes='Per-scan work (all of it: the stages Slam.process_scan times) per log '
                        'and input, this code vs the baseline ref, each pair run at the same '
                        'time in two single-worker pools; cells "this vs ref". CPU: the '
                        "scan's thread time (robust on a shared machine); the global pass "
                        '(scans alone) is not in the per-scan figures.')
    print(f'\nbench wall time {time.perf_counter() - t0:.0f} s; load average {load0[0]:.1f} at '
          f'start, {os.getloadavg()[0]:.1f} at the end')
    return 0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--baseline-ref', metavar='REF', default='main',
                   help='git commit or branch whose aslam_slam is the baseline (default main)')
    args = p.parse_args(argv)
    return speed_comparison(args.baseline_ref, time.perf_counter())


if __name__ == '__main__':
    sys.exit(main())

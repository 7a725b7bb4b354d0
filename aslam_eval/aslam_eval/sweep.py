"""sweep: many explorations (explore_batch's run_job) in parallel, then one summary.

    sweep --worlds paper_corridor map.yaml gen:office:7 --strategies paper nearest
          --seeds 0 1 2 --out runs/sweep1 [--jobs N] [--ray auto|ADDRESS] [--max-iterations K]
          [--people N] [--ground-truth-pose] [--job-timeout S] [--resume]
    sweep --suite standard --out runs/suite         # or --suite smoke

Each job runs in its own process (a process pool of --jobs, default the CPU count, or Ray
tasks with --ray), so a run that crashes or hangs costs only its own row (CRASHED, TIMEOUT).
One line per finished job, with an ETA. results.csv and results.json are rewritten at every job
end; Ctrl-C stops the running jobs and writes the summary of what finished; --resume skips the
runs whose report.json exists. Writes OUT/results.csv, OUT/results.json, OUT/summary.html and
its PNGs; generated worlds go to OUT/worlds/, runs to OUT/runs/<world>/<strategy>-s<seed>/.
"""

import argparse
import json
import os
import pathlib
import signal
import sys
import time

from aslam_eval import suite as suites
from aslam_eval.sweeps import jobs as jobs_mod
from aslam_eval.sweeps import results, summary

DEFAULT_MAX_ITERATIONS = 50
DEFAULT_JOB_TIMEOUT_S = 3600.0


class UsageError(Exception):
    """A bad option or input: one line, exit code 2."""


def parse_args(argv):
    p = argparse.ArgumentParser(prog='sweep', description=__doc__.splitlines()[0])
    p.add_argument('--worlds', nargs='+', metavar='WORLD',
                   help='built-in names, nav2 map YAML paths or gen:KIND:SEED[:WxH]; '
                        'each may end with @people=N')
    p.add_argument('--strategies', nargs='+', metavar='S')
    p.add_argument('--seeds', nargs='+', type=int, metavar='N')
    p.add_argument('--out', required=True, help='the sweep folder')
    p.add_argument('--jobs', type=int, help='jobs at once (default: the CPU count)')
    p.add_argument('--ray', nargs='?', const='auto', metavar='auto|ADDRESS',
                   help='run the jobs as Ray tasks: auto = a local ray.init(), or a cluster '
                        'address (ray start --head prints it)')
    p.add_argument('--max-iterations', type=int,
                   help=f"per run (default: the suite's, else {DEFAULT_MAX_ITERATIONS})")
    p.add_argument('--max-sim-s', type=float, help='simulated seconds per run (run_job default)')
    p.add_argument('--people', type=int, default=0,
                   help="walking people per world (a world's @people=N wins; default 0)")
    p.add_argument('--ground-truth-pose', action='store_true',
                   help='use the true pose instead of SLAM (rows say pose_source)')
    p.add_argument('--suite', choices=sorted(suites.SUITES),
                   help='default worlds, strategies, seeds and iterations; options override')
    p.add_argument('--shared', help='shared folder for --suite standard (default '
                                    '$ASLAM_SHARED, else ../shared beside the repo)')
    p.add_argument('--job-timeout', type=float, default=DEFAULT_JOB_TIMEOUT_S, metavar='S',
                   help=f'wall seconds per job, then TIMEOUT (default {DEFAULT_JOB_TIMEOUT_S:g}'
                        f'; 0 = none)')
    p.add_argument('--budget', choices=jobs_mod.BUDGETS,
                   help='fixed: --max-iterations / --max-sim-s for every world; area: both '
                        "grow with each world's reachable area (1 iteration per "
                        f'{jobs_mod.M2_PER_ITERATION:g} m², {jobs_mod.SIM_S_PER_M2:g} sim s '
                        'per m², never below the fixed ones; default: area with --suite '
                        'standard, else fixed)')
    p.add_argument('--resume', action='store_true',
                   help='continue a sweep in --out: skip runs whose report.json exists')
    return p.parse_args(argv)


def settle(args):
    """Fill suite defaults and check the options; raise UsageError naming the bad one."""
    if args.suite:
        try:
            s = suites.get(args.suite, args.shared)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        args.worlds = args.worlds or list(s.worlds)
        args.strategies = args.strategies or list(s.strategies)
        args.seeds = args.seeds if args.seeds is not None else list(s.seeds)
        if args.max_iterations is None:
            args.max_iterations = s.max_iterations
        if args.budget is None and args.suite == 'standard':
            args.budget = 'area'
    if args.budget is None:
        args.budget = 'fixed'
    for name in ('worlds', 'strategies'):
        if not getattr(args, name):
            raise UsageError(f'--{name} is required (or give --suite)')
    if args.seeds is None:
        args.seeds = [0]
    if args.max_iterations is None:
        args.max_iterations = DEFAULT_MAX_ITERATIONS
    if args.max_iterations < 1:
        raise UsageError('--max-iterations must be >= 1')
    if args.jobs is not None and args.jobs < 1:
        raise UsageError('--jobs must be >= 1')
    if args.people < 0:
        raise UsageError('--people must be >= 0')
    if args.job_timeout < 0:
        raise UsageError('--job-timeout must be >= 0 (0 = no limit)')
    if args.max_sim_s is not None and args.max_sim_s <= 0:
        raise UsageError('--max-sim-s must be > 0')
    from aslam_frontier.core.strategies import STRATEGIES
    bad = [s for s in args.strategies if s not in STRATEGIES]
    if bad:
        raise UsageError(f'--strategies {bad[0]!r}: one of {", ".join(STRATEGIES)}')
    from aslam_sim.worlds import BUILTIN
    specs = []
    for text in dict.fromkeys(args.worlds):
        try:
            specs.append(jobs_mod.parse_world(text, set(BUILTIN)))
        except ValueError as exc:
            raise UsageError(f'--worlds: {exc}') from None
    out = pathlib.Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f'--out {out}: not a folder')
    if not args.resume and ((out / 'results.json').exists() or (out / 'runs').exists()):
        raise UsageError(f'--out {out}: already holds a sweep (give --resume, or another --out)')
    return specs


def load_backend(args):
    """Import what the jobs need before any starts; UsageError when it is missing."""
    from aslam_eval.sweeps import worker
    if args.ray:
        from aslam_eval.sweeps import ray_backend
        if not ray_backend.available():
            raise UsageError('--ray needs Ray: pip install ray (the aslam_eval[ray] extra)')
    try:
        return worker.default_runner()
    except ImportError as exc:
        raise UsageError(f'aslam_eval.batch cannot be imported ({exc})') from None


def generate_worlds(specs, out):
    """Write the gen: worlds once into out/worlds; return {spec: run_job world}."""
    gen = [s for s in specs if s.kind == 'gen']
    count = [0]

    def progress(text):
        count[0] += 1
        print(f'[sweep] world {count[0]}: {text}', flush=True)

    if gen:
        from aslam_eval import worldgen
        print(f'[sweep] {len(gen)} generated worlds into {out / "worlds"}', flush=True)
        generate, write = worldgen.generate, worldgen.write
    else:
        generate = write = None
    try:
        return jobs_mod.prepare_worlds(specs, out, generate, write, progress)
    except ValueError as exc:
        raise UsageError(f'--worlds: {exc}') from None


def _clock(seconds):
    seconds = int(round(max(0.0, seconds)))
    h, rest = divmod(seconds, 3600)
    return f'{h}:{rest // 60:02d}:{rest % 60:02d}' if h else f'{rest // 60}:{rest % 60:02d}'


def _fmt(value, spec):
    return '-' if value is None else format(value, spec)


class Progress:
    """Print one line per finished job (k/N, world, strategy, seed, status, coverage, wall)."""

    def __init__(self, total, skipped):
        self.total, self.done, self.t0 = total, skipped, time.monotonic()
        self.ran = 0

    def line(self, row):
        self.done += 1
        self.ran += 1
        elapsed = time.monotonic() - self.t0
        left = self.total - self.done
        eta = elapsed / self.ran * left
        width = len(str(self.total))
        return (f'[{self.done:>{width}}/{self.total}] {row["world_label"]} {row["strategy"]} '
                f'seed {row["seed"]}: {row["status"]} coverage '
                f'{_fmt(row.get("reachable_coverage_pct"), ".1f")} % wall '
                f'{_fmt(row.get("job_wall_s"), ".0f")} s | elapsed {_clock(elapsed)} '
                f'ETA {_clock(eta)}' +
                (f' | {row["message"]}' if results.failed(row) and row.get('message') else ''))


def strategy_lines(rows):
    """Return a short plain-text table per strategy (for the end of the run)."""
    lines = [f'{"strategy":<13} {"runs":>4} {"fail":>4} {"cov p5":>7} {"cov med":>7} '
             f'{"path/oracle med":>15} {"coll":>5} {"wall med s":>10}']
    for s in results.strategy_stats(rows):
        lines.append(f'{str(s["strategy"]):<13} {s["runs"]:>4} {s["failures"]:>4} '
                     f'{_fmt(s["reachable_coverage_pct"]["p5"], ".1f"):>7} '
                     f'{_fmt(s["reachable_coverage_pct"]["median"], ".1f"):>7} '
                     f'{_fmt(s["path_over_oracle"]["median"], ".2f"):>15} '
                     f'{s["collisions_total"]:>5} '
                     f'{_fmt(s["job_wall_s"]["median"], ".0f"):>10}')
    return lines


def _stop_on_sigterm(signum, frame):
    raise KeyboardInterrupt


def run(args, specs, runner):
    """Run the sweep of settled args; return the exit code."""
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    worlds = generate_worlds(specs, out)
    all_jobs = jobs_mod.expand(specs, args.strategies, args.seeds, out, worlds=worlds,
                               max_iterations=args.max_iterations, people=args.people,
                               ground_truth_pose=args.ground_truth_pose,
                               max_sim_s=args.max_sim_s, budget=args.budget)
    rows = {}
    if args.resume:
        for job in all_jobs:
            if job.done():
                try:
                    rows[job.id] = results.row_from_run_dir(job)
                except (OSError, ValueError):
                    pass                      # an unreadable report: run it again
    todo = [j for j in all_jobs if j.id not in rows]
    pose = 'ground-truth pose' if args.ground_truth_pose else 'full SLAM'
    backend = f'Ray ({args.ray})' if args.ray else f'{args.jobs or os.cpu_count()} processes'
    (out / 'sweep.json').write_text(json.dumps(
        {'argv': sys.argv, 'worlds': [s.text for s in specs], 'strategies': args.strategies,
         'seeds': args.seeds, 'max_iterations': args.max_iterations, 'people': args.people,
         'ground_truth_pose': args.ground_truth_pose, 'max_sim_s': args.max_sim_s,
         'budget': args.budget,
         'job_timeout_s': args.job_timeout, 'jobs': len(all_jobs)}, indent=1) + '\n')
    print(f'[sweep] {len(all_jobs)} runs ({len(specs)} worlds × {len(args.strategies)} '
          f'strategies × {len(args.seeds)} seeds), {len(rows)} done before, {len(todo)} to '
          f'run on {backend}, {pose}, max_iterations {args.max_iterations}'
          + (' (at least; grows with the area)' if args.budget == 'area' else ''), flush=True)
    ray_started = False
    if args.ray and todo:
        from aslam_eval.sweeps import ray_backend
        try:
            ray_started = ray_backend.connect(args.ray, args.jobs)
        except Exception as exc:  # noqa: BLE001 (ConnectionError, ValueError, RuntimeError)
            raise UsageError(f'--ray {args.ray}: {exc}'.splitlines()[0]) from None
    order = {j.id: i for i, j in enumerate(all_jobs)}
    progress = Progress(len(all_jobs), len(rows))

    def ordered():
        return sorted(rows.values(), key=lambda r: order[r['id']])

    def on_result(job, outcome):
        row = results.make_row(job, outcome)
        rows[job.id] = row
        results.write(ordered(), out)
        print(progress.line(row), flush=True)

    timeout_s = args.job_timeout or None
    stopped = None
    previous = signal.signal(signal.SIGTERM, _stop_on_sigterm)
    # Ctrl-C stops the sweep even when a shell started it with SIGINT ignored (a background
    # job): Python leaves an ignored SIGINT ignored
    previous_sigint = signal.signal(signal.SIGINT, signal.default_int_handler)
    t0 = time.monotonic()
    try:
        if args.ray and todo:
            from aslam_eval.sweeps import ray_backend
            ray_backend.run(todo, on_result, timeout_s=timeout_s, runner=runner,
                            address=args.ray, num_cpus=args.jobs, shutdown=ray_started)
        elif todo:
            from aslam_eval.sweeps import pool
            pool.run(todo, on_result, args.jobs or os.cpu_count() or 1, timeout_s, runner)
    except KeyboardInterrupt:
        stopped = 'interrupted'
    except Exception as exc:  # noqa: BLE001 (a lost Ray cluster, a full disk: keep the rows)
        from aslam_eval.sweeps import worker
        stopped = f'stopped by {worker.error_line(exc)}'
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_sigint)
    wall = time.monotonic() - t0
    # a second Ctrl-C while the summary is written would leave it half done
    previous_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return _finish(args, all_jobs, ordered(), out, pose, backend, wall, stopped)
    finally:
        signal.signal(signal.SIGINT, previous_int)


def _finish(args, all_jobs, final, out, pose, backend, wall, stopped):
    """Write the results and summary, print the per-strategy table; return the exit code."""
    results.write(final, out)
    limits = (f'max_iterations {args.max_iterations}' if args.budget == 'fixed' else
              f'limits grow with the reachable area (max_iterations >= {args.max_iterations})')
    note = (f'{pose}; {limits}; {backend}; '
            f'{len(final)} of {len(all_jobs)} runs finished; wall {_clock(wall)}')
    html_path = summary.write(final, out, title=f'sweep {out.name}', notes=note)
    print('\n'.join(strategy_lines(final)))
    print(f'[sweep] {note}')
    print(f'[sweep] wrote {out / "results.csv"}, {out / "results.json"}, {html_path}')
    if stopped:
        print(f'[sweep] {stopped}: {len(all_jobs) - len(final)} runs not finished; '
              f'continue with --resume', flush=True)
        return 130 if stopped == 'interrupted' else 1
    return 0


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    for var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
        os.environ.setdefault(var, '1')       # one core per run: the parallelism is the pool
    try:
        specs = settle(args)
        runner = load_backend(args)
        return run(args, specs, runner)
    except UsageError as exc:
        print(f'sweep: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())

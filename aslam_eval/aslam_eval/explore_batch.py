"""`explore_batch`: one exploration in one process, in lockstep sim time, no DDS.

Runs the same core code the ROS nodes run (world, LiDAR model, base firmware and tracker,
LoRa link, base driver host side, SLAM, goal selection, planner, explorer) with the demo's
parameters, and writes what the demo writes to OUT: run.json, map.yaml/map.pgm,
trajectory.tum, ground_truth.tum, report.json, report.png. Exit code 0 when the exploration
finished DONE, 1 otherwise, 2 on bad options or a bad world; Ctrl-C or SIGTERM ends the run
with status INTERRUPTED after writing the files (exit code 130 or 143).
"""

import argparse
import sys


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        print(f'explore_batch: {message}', file=sys.stderr)
        raise SystemExit(2)


def parse_args(argv):
    p = _Parser(prog='explore_batch', description=__doc__.splitlines()[0])
    p.add_argument('--world', required=True,
                   help='built-in world name or a nav2 map YAML')
    p.add_argument('--start', nargs=3, type=float, metavar=('X', 'Y', 'YAW'),
                   help="start pose (default: the world's own, as the demo picks it)")
    p.add_argument('--strategy', default='paper',
                   help='goal selection: paper | nearest | explore_lite | info_gain | aslam')
    p.add_argument('--seed', type=int, default=0, help='seed of the simulator and k-means')
    p.add_argument('--max-iterations', type=int, default=50, help="the paper's k (default 50)")
    p.add_argument('--out', required=True, help='output directory')
    p.add_argument('--people', type=int, default=0, help='walking people (default 0)')
    p.add_argument('--ground-truth-pose', action='store_true',
                   help="use the simulator's pose instead of SLAM's (never the default)")
    p.add_argument('--max-sim-s', type=float,
                   help="sim seconds allowed (default: the demo's --timeout x --speed)")
    p.add_argument('--quiet', action='store_true', help='no progress lines')
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from aslam_eval.batch import run_job
    from aslam_eval.batch.run import raise_on_sigterm
    from aslam_sim.world import WorldError
    job = {'world': args.world, 'start': args.start, 'strategy': args.strategy,
           'seed': args.seed, 'max_iterations': args.max_iterations, 'out': args.out,
           'people': args.people, 'ground_truth_pose': args.ground_truth_pose}
    if args.max_sim_s is not None:
        job['max_sim_s'] = args.max_sim_s
    if not args.quiet:
        job['progress'] = lambda line: print(f'[explore_batch] {line}', flush=True)
    raise_on_sigterm()
    try:
        report = run_job(job)
    except (ValueError, WorldError) as exc:
        print(f'explore_batch: {exc}', file=sys.stderr)
        return 2
    print(f"[explore_batch] {report['status']}: coverage {report['coverage_pct']:.2f} % of the "
          f"AOI, {report['iterations']} iterations, {report['path_length_m']:.1f} m, collisions "
          f"{report['collisions']}, ATE {report['ate_rmse_m']} m, sim "
          f"{report['sim_duration_s']:.0f} s in {report['wall_duration_s']:.1f} s wall "
          f"({report['real_time_factor']}x); report {args.out}/report.json", flush=True)
    if report['status'] == 'INTERRUPTED':       # files written; the shell's codes for signals
        return 143 if 'SIGTERM' in report.get('message', '') else 130
    return 0 if report['status'] == 'DONE' else 1


if __name__ == '__main__':
    sys.exit(main())

"""Fault injection: freeze or kill each node of the stack mid-exploration; what happens.

Run: `python bench/bench_faults.py` (about 1.5 min per case, 15 runs: ~25 min). For each node
(sim, ld_oem_driver, base_driver, slam, frontier, planner, explorer) x {SIGSTOP for HOLD s
then SIGCONT, SIGKILL}, the demo runs on small_rooms with ``--fault NODE:SIGNAL:AT:HOLD``
(the signal goes out once the robot moves AT simulated s into the exploration). The table
says: the final status and message; the true robot's time to stop after the fault (sim s,
from ground_truth.tum) and the distance it drove meanwhile (bound: 15 s, the longest input
silence watched plus the stop; 40 s for a frozen frontier, planner or explorer, whose freeze
leaves the base to stop at the end of the path piece it follows on board); whether the cause
was named (the dead node in the status; the silent input in the explorer's pause message);
whether the run resumed after SIGCONT (a pause that ended after it); what was saved; the
demo's wall time and exit code (nothing may hang: a wall limit kills it). The baseline is
the same run with no fault.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

from results import write  # the script's folder is on sys.path

from aslam_bringup import faults

ROOT = pathlib.Path(__file__).resolve().parent.parent
NODES = ('sim', 'ld_oem_driver', 'base_driver', 'slam', 'frontier', 'planner', 'explorer')
SIGNALS = ('SIGSTOP', 'SIGKILL')
STOP_BOUND_S = 15.0         # sim s: the longest silence watched (odom 10 s) + the base's stop
# A frozen frontier, planner or explorer does not make the robot's motion unsafe: the base
# follows its path on board and stops at its end (one segment: <= 6 m at 0.25 m/s = 24 s).
DRIVES_ON = {'frontier', 'planner', 'explorer'}
DRIVE_ON_BOUND_S = 40.0
EXTRA_WALL_S = 120.0        # startup + wind-down allowed beyond --timeout before it is a hang


def demo_command(out, args, fault=None):
    cmd = [sys.executable, '-m', 'aslam_bringup.demo', '--world', args.world, '--seed',
           str(args.seed), '--speed', str(args.speed), '--max-iterations',
           str(args.max_iterations), '--timeout', str(args.timeout), '--startup-timeout', '90',
           '--no-bag', '--no-bridge', '--out', str(out), '--key-file', str(out.parent / 'key')]
    if fault:
        cmd += ['--fault', fault]
    return cmd


def run_case(out, args, node=None, sig=None):
    """Run one demo; return the table row."""
    fault = f'{node}:{sig}:{args.at:g}:{args.hold:g}' if node else None
    limit = args.timeout + args.hold + EXTRA_WALL_S
    wall = time.monotonic()
    with open(out.parent / f'{out.name}.log', 'w') as log:
        proc = subprocess.Popen(demo_command(out, args, fault), stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        try:
            code = proc.wait(limit)
            hung = False
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            code, hung = proc.wait(), True
    return tabulate(out, node, sig, code, hung, time.monotonic() - wall)


def tabulate(out, node, sig, code, hung, wall):
    """Return the table row of one finished demo run (its folder, exit code, wall s)."""
    o = faults.outcome(out)
    stop = o.get('time_to_stop_s')
    world_stopped = node == 'sim'           # SIGKILL/SIGSTOP sim: simulated time stops
    if node is None:
        stopped = None
    elif world_stopped:
        stopped = True
    else:
        bound = DRIVE_ON_BOUND_S if sig == 'SIGSTOP' and node in DRIVES_ON else STOP_BOUND_S
        stopped = stop is not None and stop <= bound
    return {
        'node': node or '(none: baseline)', 'signal': sig or '', 'status': o['status'],
        'exit_code': code, 'hung': hung, 'wall_s': round(wall, 1),
        'injected': o['injected'],
        'time_to_stop_s': None if stop is None else round(stop, 2),
        'moved_after_fault_m': (None if o.get('moved_after_fault_m') is None
                                else round(o['moved_after_fault_m'], 2)),
        'stopped': stopped, 'cause_named': o.get('cause_named'), 'resumed': o.get('resumed'),
        'coverage_pct': o['coverage_pct'], 'timeline_max_pct': o['timeline_max_pct'],
        'iterations': o['iterations'], 'map_from': o['map_saved_by'],
        'saved': ' '.join(n.split('.')[0] for n in o['saved']),
        'pause': (o['pauses'][0][2][:90] if o['pauses'] else ''),
        'message': (o['message'] or '')[:100],
    }


def show(row):
    def fmt(v, spec=''):
        return '-' if v is None else format(v, spec)
    print(f"{row['node']:<16} {row['signal']:<7} {fmt(row['status']):<12} "
          f"{row['exit_code']:>4} {row['wall_s']:>6.0f} {fmt(row['time_to_stop_s'], '.1f'):>6} "
          f"{fmt(row['moved_after_fault_m'], '.2f'):>6} {fmt(row['stopped']):<5} "
          f"{fmt(row['cause_named']):<5} {fmt(row['resumed']):<5} "
          f"{fmt(row['coverage_pct'], '.1f'):>6} {fmt(row['timeline_max_pct'], '.1f'):>6} "
          f"{fmt(row['map_from']):<9} {row['saved']}", flush=True)
    detail = row['pause'] or row['message']
    if detail:
        print(f'{"":<24}{detail}', flush=True)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--world', default='small_rooms')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--speed', type=float, default=2.0,
                   help='simulated s per wall s (default 2: 3 is too fast for SLAM on a '
                        'loaded 2-core machine)')
    p.add_argument('--max-iterations', type=int, default=3)
    p.add_argument('--timeout', type=float, default=90.0, help='wall s of exploration per run')
    p.add_argument('--at', type=float, default=12.0, help='sim s into the exploration')
    p.add_argument('--hold', type=float, default=25.0, help='wall s between SIGSTOP and SIGCONT')
    p.add_argument('--nodes', default=','.join(NODES))
    p.add_argument('--signals', default=','.join(SIGNALS))
    p.add_argument('--out', default=str(ROOT / 'runs' / 'bench_faults'))
    p.add_argument('--no-baseline', action='store_true')
    p.add_argument('--retabulate', action='store_true',
                   help='rebuild the table from the runs in --out (OUT/rows.json keeps the '
                        'exit codes and wall times) instead of running them again')
    args = p.parse_args(argv)
    base = pathlib.Path(args.out)
    base.mkdir(parents=True, exist_ok=True)
    cases = [(n, s) for n in args.nodes.split(',') for s in args.signals.split(',')]
    if not args.no_baseline:
        cases.insert(0, (None, None))
    print(f'{"node":<16} {"signal":<7} {"status":<12} {"exit":>4} {"wall":>6} {"stop s":>6} '
          f'{"moved":>6} {"stop?":<5} {"named":<5} {"resum":<5} {"cov %":>6} {"tl %":>6} '
          f'{"map from":<9} saved', flush=True)
    rows = []
    done = ({(r['node'], r['signal']): r for r in json.loads((base / 'rows.json').read_text())}
            if args.retabulate else {})
    for node, sig in cases:
        out = base / (f'{node}-{sig}' if node else 'baseline')
        if args.retabulate:
            old = done[(node or '(none: baseline)', sig or '')]
            rows.append(tabulate(out, node, sig, old['exit_code'], old['hung'], old['wall_s']))
        else:
            rows.append(run_case(out, args, node, sig))
        show(rows[-1])
    baseline = next((r for r in rows if not r['injected'] and r['signal'] == ''), None)
    faulted = [r for r in rows if r['signal']]
    stops = [r['time_to_stop_s'] for r in faulted if r['time_to_stop_s'] is not None]
    print(f'{sum(1 for r in faulted if r["stopped"])}/{len(faulted)} stopped within '
          f'{STOP_BOUND_S:g} s ({DRIVE_ON_BOUND_S:g} s: frozen frontier, planner, explorer; the '
          f'world stops with the sim); slowest stop {max(stops, default=float("nan")):.1f} s; '
          f'{sum(r["hung"] for r in rows)} hung; '
          f'{sum("report" in r["saved"] and "map" in r["saved"] for r in rows)}/{len(rows)} '
          'wrote report and map')
    write('bench_faults', rows, argv=[a for a in sys.argv if a != '--retabulate'],
          baseline={k: baseline[k] for k in ('status', 'coverage_pct', 'iterations', 'wall_s')}
          if baseline else {},
          notes=f'{args.world}, speed {args.speed:g}, max {args.max_iterations} iterations, '
                f'fault {args.at:g} sim s into the exploration, SIGSTOP held {args.hold:g} wall '
                f's; time to stop in sim s from the true trajectory (stopped: < 0.02 m/s for '
                f'1 s); bound {STOP_BOUND_S:g} s ({DRIVE_ON_BOUND_S:g} s for a frozen '
                'frontier, planner or explorer: the base finishes its path piece). sim faults '
                'stop simulated time itself. named: the dead node in the status (SIGKILL), the '
                'silent input in the pause message (SIGSTOP of a sensor chain node).')
    (base / 'rows.json').write_text(json.dumps(rows, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

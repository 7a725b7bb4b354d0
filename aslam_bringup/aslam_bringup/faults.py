"""What a fault-injected demo run shows: did the robot stop, what was saved, what was named.

Reads a demo output folder written with ``--fault`` (run.json ``fault``, ``pauses``,
ground_truth.tum, report.json) and returns plain values; bench/bench_faults.py tabulates them
and tests/test_fault_injection.py asserts on them. No ROS here.
"""

import json
import math
import pathlib

# What the explorer should name while a node is frozen (SIGSTOP); None: no pause expected
# (the sim frozen stops time itself; a frozen frontier/planner is only seen at the next call;
# a frozen explorer cannot say anything).
PAUSE_NAMES = {'sim': None, 'ld_oem_driver': ('LiDAR (/scan)',),
               'base_driver': ('odometry (/odom)', 'base status'),
               'slam': ('SLAM correction', 'SLAM pose', 'map (/map)'),
               'frontier': None, 'planner': None, 'explorer': None}
SAVED = ('report.json', 'map.yaml', 'trajectory.tum', 'ground_truth.tum', 'run.json')


def read_tum(path):
    """Return [(t, x, y)] of a TUM trajectory file ([] if missing)."""
    rows = []
    path = pathlib.Path(path)
    if not path.is_file():
        return rows
    for line in path.read_text().splitlines():
        parts = line.split()
        if len(parts) >= 3 and not line.startswith('#'):
            rows.append((float(parts[0]), float(parts[1]), float(parts[2])))
    return rows


def time_to_stop(truth, t0, window_s=1.0, stopped_mps=0.02):
    """Return (seconds after t0 until the robot stood still for window_s, metres moved then).

    Stood still: moved less than stopped_mps * window_s over [t, t + window_s]. Returns
    (None, moved) when it never did within the recorded trajectory.
    """
    after = [r for r in truth if r[0] >= t0]
    for i, (t, x, y) in enumerate(after):
        j = i
        while j + 1 < len(after) and after[j][0] - t < window_s:
            j += 1
        if after[j][0] - t < window_s:
            break                               # the trajectory ends before a full window
        if math.hypot(after[j][1] - x, after[j][2] - y) < stopped_mps * window_s:
            return t - t0, _path(after[:i + 1])
    return None, _path(after)


def _path(rows):
    return sum(math.hypot(b[1] - a[1], b[2] - a[2]) for a, b in zip(rows, rows[1:]))


def outcome(out_dir):
    """Return a dict: what happened to the run in out_dir (a --fault demo output)."""
    out = pathlib.Path(out_dir)
    run = json.loads((out / 'run.json').read_text()) if (out / 'run.json').is_file() else {}
    report = (json.loads((out / 'report.json').read_text())
              if (out / 'report.json').is_file() else {})
    fault = run.get('fault') or {}
    truth = read_tum(out / 'ground_truth.tum')
    result = {'status': report.get('status'), 'message': report.get('message', ''),
              'coverage_pct': report.get('coverage_pct'),
              'timeline_max_pct': max((r[1] for r in run.get('coverage_timeline', [])),
                                      default=None),
              'iterations': report.get('iterations'), 'map_saved_by': run.get('map_saved_by'),
              'saved': [name for name in SAVED if (out / name).is_file()],
              'fault': fault, 'pauses': run.get('pauses', [])}
    if not fault:
        return dict(result, injected=False)
    t0 = fault['at_sim_s']
    stop_s, moved_m = time_to_stop(truth, t0)
    node = fault['node']
    truth_ends = truth[-1][0] if truth else None
    named = None
    if fault['signal'] == 'SIGKILL':
        named = result['status'] == 'NODE_DIED' and f'{node} exited' in result['message']
    elif PAUSE_NAMES.get(node):
        named = any(any(n in text for n in PAUSE_NAMES[node] for text in p[2:])
                    for p in result['pauses'] if p[1] is None or p[1] >= t0)
    resumed = None
    if fault['signal'] == 'SIGSTOP' and fault.get('resumed_sim_s') is not None:
        # a pause that ended after SIGCONT; with no pause since the fault (the node's freeze
        # did not stop the robot): the run went on to its end
        after = [p for p in result['pauses'] if p[1] is None or p[1] >= t0]
        resumed = (any(p[1] is not None and p[1] >= fault['resumed_sim_s'] for p in after)
                   if after else result['status'] == 'DONE')
    return dict(result, injected=True, time_to_stop_s=stop_s, moved_after_fault_m=moved_m,
                truth_ends_s=None if truth_ends is None else truth_ends - t0,
                cause_named=named, resumed=resumed)

"""Fault injection (issue 22, "Done when"): SLAM killed or frozen mid-exploration, for real.

The demo runs the whole stack on the small world and signals slam once the robot moves
(``--fault``); the checks read what it wrote: the true robot stops (ground_truth.tum), the
report, map and trajectory are written, the status names the cause, nothing hangs.
bench/bench_faults.py does the same for every node x {SIGSTOP, SIGKILL}.
"""

import subprocess
import sys
import time

import pytest

from aslam_bringup import faults
from aslam_testing import executable

WORLD = 'small_rooms'
SPEED = 2.0                 # 3 is too fast for SLAM on a loaded 2-core machine
WALL_LIMIT_S = 85           # per run: start-up ~15-30 s, the fault, the wind-down
STOP_BOUND_S = 8.0          # sim s: map→odom silence (4 s) + cancel + the base's stop


def run_demo(tmp_path, ros_domain, fault, timeout_s):
    out = tmp_path / 'run'
    cmd = [sys.executable, str(executable('aslam_bringup', 'demo')), '--world', WORLD,
           '--seed', '1', '--speed', str(SPEED), '--out', str(out), '--no-bridge', '--no-bag',
           '--domain', str(ros_domain), '--key-file', str(tmp_path / 'lora.key'),
           '--max-iterations', '2', '--timeout', str(timeout_s), '--startup-timeout', '40',
           '--fault', fault]
    start = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=WALL_LIMIT_S)
    return out, proc, time.monotonic() - start


def check_written(out, log):
    o = faults.outcome(out)
    assert o['injected'], log
    for name in faults.SAVED:
        assert (out / name).stat().st_size > 0, (name, log)
    assert o['coverage_pct'] is not None and o['coverage_pct'] > 20.0, (o, log)
    return o


@pytest.mark.slow
@pytest.mark.timeout(WALL_LIMIT_S + 30)
def test_slam_killed_the_robot_stops_and_the_report_names_it(tmp_path, ros_domain):
    out, proc, wall_s = run_demo(tmp_path, ros_domain, 'slam:SIGKILL:8', 40)
    log = proc.stdout[-5000:] + proc.stderr[-2000:]
    assert proc.returncode == 1, log
    o = check_written(out, log)
    assert o['status'] == 'NODE_DIED' and o['cause_named'], (o['message'], log)
    assert o['message'].startswith('slam exited with code -9 at sim t='), o['message']
    assert o['map_saved_by'] == 'last /map', o          # SLAM is gone: the monitor's map
    assert o['iterations'] >= 1, o                      # from the last status, not 0
    assert o['time_to_stop_s'] is not None and o['time_to_stop_s'] <= STOP_BOUND_S, o


@pytest.mark.slow
@pytest.mark.timeout(WALL_LIMIT_S + 30)
def test_slam_frozen_the_robot_stops_names_it_and_resumes(tmp_path, ros_domain):
    out, proc, wall_s = run_demo(tmp_path, ros_domain, 'slam:SIGSTOP:8:8', 45)
    log = proc.stdout[-5000:] + proc.stderr[-2000:]
    o = check_written(out, log)
    assert o['time_to_stop_s'] is not None and o['time_to_stop_s'] <= STOP_BOUND_S, (o, log)
    assert o['cause_named'], (o['pauses'], log)           # 'SLAM correction ... silent'
    assert o['resumed'], (o['pauses'], log)               # moving again after SIGCONT
    assert o['status'] in ('DONE', 'TIMEOUT'), (o['status'], o['message'], log)

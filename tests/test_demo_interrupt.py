"""Ctrl-C or SIGTERM to the demo (issue 22, fault 3): robot stopped, everything written, 130/143.

Before, the output folder held only logs/: no report, map or trajectory.
"""

import json
import signal
import subprocess
import sys
import time

import pytest

from aslam_testing import executable


@pytest.mark.slow
@pytest.mark.timeout(150)
def test_sigterm_mid_exploration_writes_the_report_map_and_trajectory(tmp_path, ros_domain):
    out = tmp_path / 'run'
    cmd = [sys.executable, str(executable('aslam_bringup', 'demo')), '--world', 'small_rooms',
           '--seed', '1', '--speed', '2', '--out', str(out), '--no-bridge', '--no-bag',
           '--domain', str(ros_domain), '--key-file', str(tmp_path / 'lora.key'),
           '--startup-timeout', '40']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    lines = []
    deadline = time.monotonic() + 90
    for line in proc.stdout:                      # until the robot drives to its first goal
        lines.append(line)
        if 'MOVING' in line or time.monotonic() > deadline:
            break
    assert any('MOVING' in line for line in lines), ''.join(lines)
    time.sleep(3.0)
    proc.send_signal(signal.SIGTERM)
    signalled = time.monotonic()
    rest, _ = proc.communicate(timeout=60)
    log = ''.join(lines) + rest
    assert proc.returncode == 143, log
    assert time.monotonic() - signalled < 60
    report = json.loads((out / 'report.json').read_text())
    assert report['status'] == 'INTERRUPTED', report
    assert report['message'].startswith('interrupted by SIGTERM at sim t='), report['message']
    assert report['iterations'] >= 1 and report['coverage_pct'] > 20.0, report
    for name in ('map.yaml', 'map.pgm', 'trajectory.tum', 'ground_truth.tum', 'run.json'):
        assert (out / name).stat().st_size > 0, (name, log)
    run = json.loads((out / 'run.json').read_text())
    assert run['coverage_timeline'], run
    assert all(code is not None for code in run['exit_codes'].values()), run['exit_codes']

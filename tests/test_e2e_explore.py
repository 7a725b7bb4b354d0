"""End to end: the real demo explores the small built-in world and comes home.

Every node runs as its own process over DDS (sim with the LD-OEM and base firmware
emulators, ld_oem_driver, base_driver over a pty with the authenticated LoRa protocol, slam,
frontier, planner, explorer, the bag recorder); the assertions read the demo's report.json,
whose coverage is computed against the simulator's ground truth.
"""

import json
import subprocess
import sys

import pytest

from aslam_testing import executable

WORLD = 'small_rooms'
SPEED = 2.0                     # 3 is too fast for SLAM on a loaded 2-core machine
WALL_LIMIT_S = 240


def _tail(path, lines=25):
    """Return the last lines of a node log for the failure message (CI shows no files)."""
    if not path.is_file():
        return f'\n({path.name}: none)'
    return f'\n--- {path.name} ---\n' + '\n'.join(path.read_text().splitlines()[-lines:])


@pytest.mark.slow
@pytest.mark.timeout(WALL_LIMIT_S + 60)
def test_demo_explores_small_rooms_and_finishes_at_home(tmp_path, ros_domain):
    out = tmp_path / 'run'
    cmd = [sys.executable, str(executable('aslam_bringup', 'demo')), '--world', WORLD,
           '--seed', '1', '--speed', str(SPEED), '--out', str(out), '--no-bridge',
           '--domain', str(ros_domain), '--key-file', str(tmp_path / 'lora.key'),
           '--timeout', str(WALL_LIMIT_S - 60), '--startup-timeout', '60']
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=WALL_LIMIT_S)
    log = proc.stdout[-6000:] + proc.stderr[-3000:] + _tail(out / 'logs' / 'explorer.log')
    assert (out / 'report.json').is_file(), log
    report = json.loads((out / 'report.json').read_text())
    summary = {k: report.get(k) for k in ('status', 'message', 'coverage_pct',
                                          'reachable_coverage_pct', 'iterations',
                                          'path_length_m', 'collisions', 'finished_at_home',
                                          'ate_rmse_m')}
    print(summary, log, sep='\n')      # pytest shows a failed test's stdout whole
    assert proc.returncode == 0, (summary, log)
    assert report['status'] == 'DONE', (summary, log)
    assert report['coverage_pct'] >= 95.0, (summary, log)
    assert report['collisions'] == 0, summary
    assert report['finished_at_home'] is True, summary
    assert 1 <= report['iterations'] <= 50 and report['scans_integrated'] > 0, summary
    assert report['goals'] and all(g['weight'] is not None for g in report['goals']), report
    assert report['ate_rmse_m'] is not None and report['ate_rmse_m'] < 0.5, summary
    for name in ('map.yaml', 'map.pgm', 'trajectory.tum', 'ground_truth.tum', 'report.png'):
        assert (out / name).stat().st_size > 0, name
    assert (out / 'bag' / 'metadata.yaml').is_file(), 'the run was not recorded'

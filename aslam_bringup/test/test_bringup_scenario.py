"""Demo options: world, start pose and AOI defaults; CLI errors exit 2 before starting anything."""

import pathlib
import subprocess
import sys

import pytest

from aslam_bringup import demo, scenario
from aslam_sim.world import World
from aslam_testing import executable


def test_a_builtin_world_brings_its_start_and_aoi():
    s, world = scenario.resolve('small_rooms')
    assert s.name == 'small_rooms' and s.world_arg == 'small_rooms'
    assert s.start_pose == world.start_pose and s.aoi == world.aoi


def test_a_map_yaml_starts_at_the_free_cell_nearest_its_centre(shared_dir):
    path = shared_dir / 'data' / 'maps' / 'three_rooms.yaml'
    s, world = scenario.resolve(str(path))
    x0, x1, y0, y1 = world.bounds()
    assert s.aoi == (x0, x1, y0, y1) and s.world_arg == str(path.resolve())
    assert world.is_free_disc(s.start_pose[0], s.start_pose[1], 0.3)
    reach = world.reachable_mask(s.start_pose[:2], 0.25)
    assert reach.sum() > 0.2 * (~world.occupied).sum()    # the largest region, not a closet


def test_explicit_start_and_aoi_are_checked():
    s, _ = scenario.resolve('small_rooms', start=(6.0, 1.5, 0.5), aoi=(4.0, 8.0, 0.0, 3.0))
    assert s.start_pose == (6.0, 1.5, 0.5) and s.aoi == (4.0, 8.0, 0.0, 3.0)
    with pytest.raises(ValueError, match='--start'):
        scenario.resolve('small_rooms', start=(4.0, 2.5, 0.0))      # inside a wall
    with pytest.raises(ValueError, match='--aoi'):
        scenario.resolve('small_rooms', aoi=(3.0, 1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match='--world'):
        scenario.resolve('no_such_world')


def test_central_start_needs_room_for_the_robot():
    import numpy as np
    occupied = np.ones((12, 12), bool)
    occupied[5:7, 5:7] = False                       # a 0.1 m pocket
    with pytest.raises(ValueError, match='clearance'):
        scenario.central_start(World(occupied, 0.05, (0.0, 0.0), start_pose=(0.3, 0.3, 0)),
                               0.25)


def test_extra_parameters_parse_per_node():
    assert demo.extra_params(['explorer.arrival_tolerance_m=0.4', 'slam.debug=true',
                              'sim.start_pose=[1, 2, 0]']) == {
        'explorer': {'arrival_tolerance_m': 0.4}, 'slam': {'debug': True},
        'sim': {'start_pose': [1, 2, 0]}}
    with pytest.raises(ValueError):
        demo.extra_params(['explorer=3'])


def test_the_demo_refuses_bad_options_with_exit_code_2(tmp_path):
    exe = executable('aslam_bringup', 'demo')
    for argv in (['--world', 'atlantis'], ['--speed', '0'],
                 ['--world', 'small_rooms', '--start', '4.0', '2.5', '0']):
        proc = subprocess.run([sys.executable, str(exe), *argv, '--out', str(tmp_path / 'o')],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2, (argv, proc.stdout, proc.stderr)
        assert ('--world' in proc.stderr or '--speed' in proc.stderr
                or '--start' in proc.stderr), proc.stderr


@pytest.mark.timeout(150)
def test_a_node_dying_at_startup_ends_the_demo_cleanly_with_a_report(tmp_path, ros_domain):
    """Slam refuses its parameters: the demo names it, stops the rest, still writes a report."""
    import json
    import os
    out = tmp_path / 'run'
    exe = executable('aslam_bringup', 'demo')
    proc = subprocess.run(
        [sys.executable, str(exe), '--world', 'small_rooms', '--out', str(out), '--no-bridge',
         '--no-bag', '--domain', str(ros_domain), '--key-file', str(tmp_path / 'k.key'),
         '--set', 'slam.resolution=-1.0', '--startup-timeout', '60'],
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert 'slam exited with code' in proc.stdout, proc.stdout
    report = json.loads((out / 'report.json').read_text())
    assert report['status'] == 'NODE_DIED' and report['message'].startswith('slam exited')
    assert (out / 'logs' / 'slam.log').is_file() and (out / 'report.png').is_file()
    # nothing of the stack survives the demo (every child ran in its own process group)
    leftovers = []
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            cmdline = (pathlib.Path('/proc') / pid / 'cmdline').read_bytes()
        except OSError:
            continue
        if str(out).encode() in cmdline:
            leftovers.append(cmdline.replace(b'\0', b' ')[:120])
    assert not leftovers, leftovers

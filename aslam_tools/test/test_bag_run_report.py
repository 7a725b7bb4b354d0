"""Run reports from a bag: extraction of map, trajectories and status, and the report CLI."""

import json
import math

from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
from rclpy.serialization import serialize_message

from aslam_msgs.msg import ExplorationStatus
from aslam_sim.world import World
from aslam_tools import report
from aslam_tools.core.bag_run import read_bag_run
from aslam_tools.core.bag_writer import BagWriter
from aslam_tools.core.qos_yaml import QosProfile
from aslam_tools.core.schemas import message_definition

TYPES = {'/map': 'nav_msgs/msg/OccupancyGrid',
         '/slam/pose': 'geometry_msgs/msg/PoseWithCovarianceStamped',
         '/sim/ground_truth': 'nav_msgs/msg/Odometry',
         '/exploration/status': 'aslam_msgs/msg/ExplorationStatus'}


def _stamp(header, t):
    header.stamp.sec, header.stamp.nanosec = int(t), int(round((t % 1) * 1e9))


def _pose(pose, x, y, yaw):
    pose.position.x, pose.position.y = x, y
    pose.orientation.z, pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)


def world_grid(world, unknown_box):
    grid = np.where(world.occupied, 100, 0).astype(np.int8)
    (r0, r1), (c0, c1) = unknown_box
    grid[r0:r1, c0:c1] = -1
    return grid


def write_run_bag(path, world, custom=None):
    """Write a small fake run: 3 map updates, a straight drive, two goals (the first failed)."""
    with BagWriter(path, custom_data=custom) as w:
        for topic, type_name in TYPES.items():
            qos = [QosProfile(depth=1, durability='transient_local')] if topic == '/map' else []
            w.add_topic(topic, type_name, message_definition(type_name), qos)
        for k in range(3):
            grid = OccupancyGrid()
            _stamp(grid.header, 10.0 + k)
            grid.info.resolution = world.resolution
            grid.info.height, grid.info.width = world.occupied.shape
            grid.info.origin.position.x, grid.info.origin.position.y = world.origin_xy
            grid.info.origin.orientation.w = 1.0
            box = ((20, 40), (30, 50)) if k == 2 else ((0, 128), (0, 168))
            grid.data = world_grid(world, box).ravel().tolist()
            w.write('/map', int((10 + k) * 1e9), serialize_message(grid))
        for i in range(50):
            t = 10.0 + 0.1 * i
            truth, pose = Odometry(), PoseWithCovarianceStamped()
            _stamp(truth.header, t)
            _stamp(pose.header, t)
            _pose(truth.pose.pose, 0.6 + 0.05 * i, 0.6, 0.0)
            _pose(pose.pose.pose, 0.6 + 0.05 * i + 0.02, 0.6, 0.1)
            w.write('/sim/ground_truth', int(t * 1e9), serialize_message(truth))
            w.write('/slam/pose', int(t * 1e9) + 1, serialize_message(pose))
        for i, (iteration, failed, state) in enumerate(
                [(1, 0, 'MOVING'), (1, 1, 'SELECTING'), (2, 1, 'MOVING'), (2, 1, 'DONE')]):
            st = ExplorationStatus(iteration=iteration, goals_failed=failed, state_name=state,
                                   strategy='paper', coverage_pct=50.0 + 10 * i,
                                   scans_integrated=5 * i, distance_m=0.5 * i)
            st.goal.x, st.goal.y = float(iteration), 2.0
            _stamp(st.header, 11.0 + i)
            w.write('/exploration/status', int((11 + i) * 1e9), serialize_message(st))


def test_extracts_last_map_trajectories_goals_and_status(tmp_path):
    world = World.load('small_rooms')
    write_run_bag(tmp_path / 'bag', world)
    run = read_bag_run(tmp_path / 'bag')
    assert run.map_data.shape == world.occupied.shape
    assert (run.map_data == world_grid(world, ((20, 40), (30, 50)))).all()
    assert run.map_origin_xy == world.origin_xy
    assert abs(run.map_resolution - world.resolution) < 1e-6
    assert run.trajectory.shape == (50, 4) and run.ground_truth.shape == (50, 4)
    assert np.allclose(run.trajectory[:, 3], 0.1) and np.allclose(run.ground_truth[:, 2], 0.6)
    assert run.ground_truth[-1, 0] == 14.9
    meta = run.meta
    assert meta['status'] == 'DONE' and meta['strategy'] == 'paper'
    assert meta['iterations'] == 2 and meta['scans_integrated'] == 15
    assert [(g['iteration'], g['x'], g['reached']) for g in meta['goals']] == [
        (1, 1.0, False), (2, 2.0, True)]
    assert [c[1] for c in meta['coverage_timeline']] == [50.0, 60.0, 70.0, 80.0]
    assert meta['trajectory_source'] == '/slam/pose'


def test_report_cli_on_a_bag_then_on_the_run_directory_it_leaves(tmp_path, capsys):
    world = World.load('small_rooms')
    write_run_bag(tmp_path / 'bag', world, custom={'world': 'small_rooms', 'seed': '3'})
    out = tmp_path / 'out'
    assert report.main([str(tmp_path / 'bag'), '--out', str(out)]) == 0
    first = json.loads((out / 'report.json').read_text())
    assert first['world'] == 'small_rooms' and first['seed'] == 3
    assert first['status'] == 'DONE' and first['iterations'] == 2
    assert 80.0 < first['coverage_pct'] < 100.0          # the unknown box is inside the AOI
    assert first['unknown_cells'] > 0
    assert abs(first['path_length_m'] - 49 * 0.05) < 1e-6
    assert abs(first['ate_rmse_m'] - 0.02) < 1e-3
    assert (out / 'report.png').stat().st_size > 10_000
    assert (out / 'map.yaml').is_file() and (out / 'trajectory.tum').is_file()
    (out / 'report.json').unlink()
    assert report.main([str(out)]) == 0                  # the run directory reports the same
    again = json.loads((out / 'report.json').read_text())
    assert again['coverage_pct'] == first['coverage_pct']
    assert again['ate_rmse_m'] == first['ate_rmse_m']
    assert 'report.json' in capsys.readouterr().out


def test_report_cli_rejects_unknown_input(tmp_path, capsys):
    assert report.main([str(tmp_path / 'nothing')]) == 2
    write_run_bag(tmp_path / 'bag', World.load('small_rooms'))
    assert report.main([str(tmp_path / 'bag')]) == 2     # no world anywhere
    assert '--world' in capsys.readouterr().err

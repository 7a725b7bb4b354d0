"""The demo's run monitor pairs each map's coverage with the true path at the map's stamp."""

from builtin_interfaces.msg import Time
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
import pytest

from aslam_bringup.run_monitor import RunMonitor
from aslam_sim.world import World


def _stamp(t):
    return Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))


def _ground_truth(t, x, y):
    msg = Odometry()
    msg.header.stamp = _stamp(t)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.w = 1.0
    return msg


def _map(world, stamp, known_fraction):
    x0, x1, y0, y1 = world.bounds()
    res = 0.1
    w, h = int(np.ceil((x1 - x0) / res)), int(np.ceil((y1 - y0) / res))
    data = np.full((h, w), -1, np.int8)
    data[:, :int(w * known_fraction)] = 0
    msg = OccupancyGrid()
    msg.header.stamp = _stamp(stamp)
    msg.info.resolution, msg.info.width, msg.info.height = res, w, h
    msg.info.origin.position.x, msg.info.origin.position.y = x0, y0
    msg.data = data.ravel().tolist()
    return msg


@pytest.fixture
def monitor(rclpy_context):
    node = RunMonitor(context=rclpy_context)
    yield node
    node.destroy_node()


def test_path_at_interpolates_the_true_path_between_ground_truth_stamps(monitor):
    assert monitor.path_at(3.0) == 0.0                 # nothing received yet
    for i in range(11):                                # 1 m/s along x for 10 s
        monitor.on_ground_truth(_ground_truth(100.0 + i, 1.0 + i, 2.0))
    assert monitor.path_m == pytest.approx(10.0)
    assert monitor.path_at(102.5) == pytest.approx(2.5)
    assert monitor.path_at(99.0) == 0.0 and monitor.path_at(200.0) == pytest.approx(10.0)


def test_each_map_is_sampled_once_with_the_path_at_its_stamp(monitor):
    world = World.builtin('small_rooms')
    start = world.start_pose[:2]
    for i in range(11):
        monitor.on_ground_truth(_ground_truth(100.0 + i, 1.0 + 0.5 * i, 1.0))
    monitor.sim_time = 110.0                           # the demo samples late ...
    monitor.on_map(_map(world, 104.0, 0.5))            # ... a map of the scan at 104 s
    assert monitor.sample_coverage(world, None, start, 0.25, only_new=True) is not None
    assert monitor.sample_coverage(world, None, start, 0.25, only_new=True) is None
    monitor.on_map(_map(world, 108.0, 1.0))
    full = monitor.sample_coverage(world, None, start, 0.25, only_new=True)
    assert full.aoi_pct == pytest.approx(100.0)
    (t1, pct1, path1, reach1), (t2, pct2, path2, reach2) = monitor.truth_coverage_timeline
    assert (t1, path1) == (pytest.approx(104.0), pytest.approx(2.0))   # not 5.0 at 110 s
    assert (t2, path2) == (pytest.approx(108.0), pytest.approx(4.0))
    assert 0.0 < pct1 < pct2 == pytest.approx(100.0)
    assert 0.0 < reach1 < reach2 == pytest.approx(full.reachable_pct) == pytest.approx(100.0)

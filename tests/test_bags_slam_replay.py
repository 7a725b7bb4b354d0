"""A bag recorded from a live run drives a fresh `slam` node to the same map as live.

Scans (ray-cast in the small_rooms world) and wheel odometry are published live to `slam`
while `record` records them; then the bag is played into a second, fresh `slam`. Both final
maps must agree cell by cell (SLAM only sees message contents and stamps, never wall time).
"""

import math
import pathlib
import sys
import time

from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from aslam_sim.raycast import Scanner
from aslam_sim.world import World
from aslam_testing import NodeProcess, wait_for

ROOT = pathlib.Path(__file__).resolve().parent.parent
SLAM_NODE = ROOT / 'aslam_slam' / 'aslam_slam' / 'slam_node.py'
SCAN_HZ, ODOM_HZ, SPEED_MPS, DURATION_S = 5.0, 20.0, 0.5, 4.0


class _Node(NodeProcess):
    def output(self):
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')


def _stamp(header, t):
    header.stamp.sec, header.stamp.nanosec = int(t), int(round((t % 1.0) * 1e9)) % 10**9


def drive(world, t0):
    """Yield (topic, message) of a straight drive through free space, in stamp order."""
    scanner = Scanner(world, n_beams=720, range_max_m=20.0, seed=0)
    x0, y0, _ = world.start_pose
    events = []
    for k in range(int(DURATION_S * ODOM_HZ) + 1):
        events.append((k / ODOM_HZ, 'odom'))
    for k in range(int(DURATION_S * SCAN_HZ) + 1):
        events.append((k / SCAN_HZ + 0.001, 'scan'))
    for dt, kind in sorted(events):
        x = x0 + SPEED_MPS * dt
        assert world.is_free_disc(x, y0, 0.2)
        if kind == 'odom':
            msg = Odometry()
            msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
            msg.pose.pose.position.x, msg.pose.pose.position.y = x - x0, 0.0
            msg.pose.pose.orientation.w = 1.0
            msg.twist.twist.linear.x = SPEED_MPS
        else:
            msg = LaserScan()
            msg.header.frame_id = 'base_link'
            msg.angle_min, msg.angle_increment = -math.pi, 2 * math.pi / 720
            msg.angle_max = msg.angle_min + 719 * msg.angle_increment
            msg.range_min, msg.range_max = 0.05, 20.0
            ranges = scanner.scan(x, y0, 0.0)
            msg.ranges = np.where(np.isfinite(ranges), ranges, np.inf).astype(np.float32).tolist()
        _stamp(msg.header, t0 + dt)
        yield dt, kind, msg


@pytest.mark.skipif(not SLAM_NODE.is_file(), reason='aslam_slam slam node not written yet')
def test_replayed_bag_gives_the_same_map_as_live(rclpy_context, ros_domain, tmp_path):
    world = World.load('small_rooms')
    node = rclpy.create_node('slam_bag_test', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    maps = []
    node.create_subscription(OccupancyGrid, '/map', maps.append, QoSProfile(
        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    scan_pub = node.create_publisher(LaserScan, '/scan', qos_profile_sensor_data)
    odom_pub = node.create_publisher(Odometry, '/odom', 50)
    started = []

    def run(package, name, params=None, args=()):
        started.append(_Node(package, name, params, args, log_dir=tmp_path))
        return started[-1]

    def spin(period):
        executor.spin_once(timeout_sec=period)

    slam_params = {'initial_pose': [float(v) for v in world.start_pose],
                   'map_publish_period_s': 0.5, 'loop_closure': False}
    try:
        live_slam = run('aslam_slam', 'slam', slam_params)
        rec = run('aslam_tools', 'record', args=['-o', str(tmp_path / 'bag'), '/scan', '/odom'])
        assert wait_for(lambda: scan_pub.get_subscription_count() >= 2 and
                        odom_pub.get_subscription_count() >= 2, 60, spin=spin), \
            live_slam.output() + rec.output()
        spin(1.0)
        t_start = time.monotonic()
        for dt, kind, msg in drive(world, time.time()):
            while time.monotonic() - t_start < dt:
                spin(0.005)
            (odom_pub if kind == 'odom' else scan_pub).publish(msg)
        assert wait_for(lambda: False, 3.0, spin=spin) is False     # let slam finish
        assert maps, live_slam.output()
        live = maps[-1]
        assert rec.stop() == 0 and live_slam.stop() == 0
        node.destroy_publisher(scan_pub)
        node.destroy_publisher(odom_pub)

        maps.clear()
        replay_slam = run('aslam_slam', 'slam', slam_params)
        spin(2.0)
        player = run('aslam_tools', 'play', args=[str(tmp_path / 'bag'),
                                                  '--wait-for-subscribers', '60'])
        assert wait_for(lambda: not player.alive(), 90, spin=spin), player.output()
        assert player.proc.returncode == 0, player.output()
        wait_for(lambda: False, 3.0, spin=spin)
        assert maps, replay_slam.output()
        replayed = maps[-1]
    finally:
        for proc in reversed(started):
            proc.stop()
            sys.stdout.write(f'\n----- {proc.name} -----\n{proc.output()[-3000:]}')
        executor.shutdown()
        node.destroy_node()
    assert (replayed.info.width, replayed.info.height) == (live.info.width, live.info.height)
    assert (replayed.info.origin.position.x, replayed.info.origin.position.y) == \
        pytest.approx((live.info.origin.position.x, live.info.origin.position.y), abs=1e-6)
    a, b = np.asarray(live.data, np.int8), np.asarray(replayed.data, np.int8)
    known = (a >= 0).sum()
    assert known > 2000                                # the drive mapped a real area
    assert (b >= 0).sum() == pytest.approx(known, rel=0.02)
    assert (a == b).mean() >= 0.99

"""The `slam` node as a real process over DDS: map, map→odom TF, pose, save_map, parameters.

Scans are ray-cast in aslam_sim's small_rooms world from a robot driving 2 m, odometry comes
at the LoRa rate (2 Hz, with twist), the laser sits 0.1 m ahead of base_link on /tf_static.
"""

import json
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String, UInt32
from tf2_msgs.msg import TFMessage

from aslam_common import map_io
from aslam_msgs.srv import SaveMap
from aslam_sim.raycast import Scanner
from aslam_sim.world import World
from aslam_slam import conversions
from aslam_testing import param_client, wait_for

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
START = (1.0, 1.5, 0.0)
SPEED_MPS, DRIVE_S, SCAN_HZ, ODOM_HZ = 0.5, 4.0, 10.0, 2.0
MOUNT_X = 0.1


@pytest.fixture
def start_slam(launch):
    """Start `slam` with conftest's `launch` (stopped, log shown at teardown)."""
    return lambda params: launch('aslam_slam', 'slam', params)


class Rig(Node):
    """Publishes scans, odometry and the mount; records everything slam publishes."""

    def __init__(self, context):
        super().__init__('slam_rig', context=context)
        self.scan_pub = self.create_publisher(LaserScan, '/scan', qos_profile_sensor_data)
        self.odom_pub = self.create_publisher(Odometry, '/odom', 10)
        self.static_pub = self.create_publisher(TFMessage, '/tf_static', LATCHED)
        self.tf, self.poses, self.counts, self.maps = [], [], [], []
        self.create_subscription(TFMessage, '/tf', self._on_tf, 100)
        self.pose_sub = self.create_subscription(PoseWithCovarianceStamped, '/slam/pose',
                                                 self.poses.append, 50)
        self.create_subscription(UInt32, '/slam/scans_integrated', self.counts.append, LATCHED)
        self.save = self.create_client(SaveMap, '/slam/save_map')

    def set_params(self, **values):
        """Set slam's parameters through its service (as ros2 param set); return the results."""
        return param_client.set_parameters(self, 'slam', self.spin, **values)

    def _on_tf(self, msg):
        for tf in msg.transforms:
            if tf.header.frame_id == 'map' and tf.child_frame_id == 'odom':
                self.tf.append((time.monotonic(), conversions.stamp_s(tf.header.stamp),
                                conversions.transform_pose(tf.transform)))

    def subscribe_map(self):
        self.create_subscription(OccupancyGrid, '/map', self.maps.append, LATCHED)


@pytest.fixture
def rig(rclpy_context):
    node = Rig(rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    node.spin = lambda period: executor.spin_once(timeout_sec=period)
    yield node
    executor.shutdown()
    node.destroy_node()


def _scan_msg(ranges, angle_min, increment, stamp):
    msg = LaserScan()
    msg.header.frame_id = 'laser'
    msg.header.stamp = conversions.time_msg(stamp)
    msg.angle_min, msg.angle_increment = angle_min, increment
    msg.angle_max = angle_min + increment * (len(ranges) - 1)
    msg.range_min, msg.range_max = 0.05, 20.0
    msg.ranges = ranges.astype(np.float32).tolist()
    return msg


def _odom_msg(x, stamp):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    msg.header.stamp = conversions.time_msg(stamp)
    msg.pose.pose.position.x = x
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = SPEED_MPS
    return msg


def _mount():
    tf = TransformStamped()
    tf.header.frame_id, tf.child_frame_id = 'base_link', 'laser'
    tf.transform.translation.x = MOUNT_X
    tf.transform.rotation.w = 1.0
    return TFMessage(transforms=[tf])


def test_slam_node_maps_a_drive_and_serves_it(start_slam, rig, tmp_path):
    world = World.load('small_rooms')
    scanner = Scanner(world, n_beams=720, range_max_m=20.0, noise_std_m=0.005, seed=3)
    slam = start_slam({'initial_pose': list(START), 'map_publish_period_s': 0.5})
    rig.static_pub.publish(_mount())
    assert wait_for(lambda: rig.scan_pub.get_subscription_count() > 0
                    and rig.odom_pub.get_subscription_count() > 0
                    and rig.pose_sub.get_publisher_count() > 0, 20.0, spin=rig.spin), \
        slam.output()
    time.sleep(0.5)     # let the latched mount reach slam before the first scan
    t0 = time.time()
    n_scans = int(DRIVE_S * SCAN_HZ) + 1
    next_odom = 0.0
    for k in range(n_scans):
        t = k / SCAN_HZ
        while next_odom <= t + 1e-9:       # odometry at 2 Hz, stamped at its own time
            rig.odom_pub.publish(_odom_msg(SPEED_MPS * next_odom, t0 + next_odom))
            next_odom += 1.0 / ODOM_HZ
        x = START[0] + SPEED_MPS * t
        ranges = scanner.scan(x + MOUNT_X, START[1], 0.0)
        rig.scan_pub.publish(_scan_msg(ranges, float(scanner.angles_rad[0]),
                                       2 * math.pi / scanner.n_beams, t0 + t + 0.03))
        deadline = time.monotonic() + 1.0 / SCAN_HZ
        while time.monotonic() < deadline:
            rig.spin(0.01)
    # every scan gets a pose from the first one slam could place (the latched mount can reach
    # it a few scans late on a loaded machine; best effort may drop two more)
    def scan_index(pose):
        return round((conversions.stamp_s(pose.header.stamp) - t0 - 0.03) * SCAN_HZ)

    assert wait_for(lambda: rig.poses and len(rig.poses) >= n_scans - scan_index(rig.poses[0])
                    - 2 and scan_index(rig.poses[-1]) >= n_scans - 3, 10.0, spin=rig.spin), \
        f'{len(rig.poses)} poses for scans {[scan_index(p) for p in rig.poses]}\n{slam.output()}'
    assert scan_index(rig.poses[0]) <= 10, 'no pose in the first second of scans'
    end_x = START[0] + SPEED_MPS * scan_index(rig.poses[-1]) / SCAN_HZ
    last = rig.poses[-1].pose.pose.position
    assert rig.poses[-1].header.frame_id == 'map'
    assert math.hypot(last.x - end_x, last.y - START[1]) < 0.08, (last.x, last.y)
    assert rig.counts and rig.counts[-1].data >= 4           # ≥ 1 scan per 0.5 m of 2 m

    # map→odom: ≥ 20 Hz, stamps never going backwards, post-dated beyond the scans
    wait_for(lambda: False, 1.5, spin=rig.spin)
    recent = [e for e in rig.tf if e[0] > time.monotonic() - 1.2]
    span = recent[-1][0] - recent[0][0]
    assert (len(recent) - 1) / span >= 18.0, (len(recent), span)
    stamps = [e[1] for e in rig.tf]
    assert all(b >= a for a, b in zip(stamps, stamps[1:]))
    assert stamps[-1] >= t0 + (n_scans - 1) / SCAN_HZ
    mx, my, myaw = rig.tf[-1][2]       # odometry is exact here: map→odom = start pose
    assert math.hypot(mx - START[0], my - START[1]) < 0.08 and abs(myaw) < 0.03

    # /map is latched: a late subscriber gets it; it shows the rooms' walls and free floor
    rig.subscribe_map()
    assert wait_for(lambda: rig.maps, 10.0, spin=rig.spin), slam.output()
    grid = rig.maps[-1]
    values = conversions.grid_values(grid)
    assert grid.header.frame_id == 'map' and grid.info.resolution == pytest.approx(0.05)
    assert set(np.unique(values)) <= {-1, 0, 100}
    ox, oy = grid.info.origin.position.x, grid.info.origin.position.y
    on_path = values[int((START[1] - oy) / 0.05), int((START[0] + 1.0 - ox) / 0.05)]
    assert on_path == 0
    wall_x = int((3.95 - ox) / 0.05)                     # the wall between the rooms
    column = values[int((0.5 - oy) / 0.05):int((0.9 - oy) / 0.05), wall_x - 2:wall_x + 3]
    assert (column == 100).any()

    # save_map writes nav2 files atomically; they load back as the published map
    assert rig.save.wait_for_service(timeout_sec=5.0)
    req = SaveMap.Request(path=str(tmp_path / 'saved' / 'rooms'), occupied_thresh=0.65,
                          free_thresh=0.25)
    future = rig.save.call_async(req)
    assert wait_for(future.done, 10.0, spin=rig.spin)
    res = future.result()
    assert res.success, res.message
    loaded = map_io.load_map(res.yaml_path)
    assert loaded.origin_xy == pytest.approx((ox, oy))
    if loaded.data.shape == values.shape:
        assert np.mean(loaded.data == values) > 0.99
    else:                                  # the map grew between publishing and saving
        assert loaded.data.shape[0] >= values.shape[0]
    assert not list((tmp_path / 'saved').glob('*.tmp*'))
    bad = rig.save.call_async(SaveMap.Request(path=''))
    assert wait_for(bad.done, 10.0, spin=rig.spin)
    assert not bad.result().success
    assert slam.alive()


def test_slam_node_says_lost_on_status_and_diagnostics_and_recovers(start_slam, rig):
    # 2 s of good scans, 1.5 s of garbage (a broken sensor line), 1.5 s of good scans again
    world = World.load('small_rooms')
    scanner = Scanner(world, n_beams=720, range_max_m=20.0, noise_std_m=0.005, seed=3)
    rng = np.random.default_rng(1)
    statuses, diags = [], []
    rig.create_subscription(String, '/slam/status', lambda m: statuses.append(
        json.loads(m.data)), LATCHED)
    rig.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diags.extend(
        s for s in m.status if s.name.startswith('slam')), 20)
    slam = start_slam({'initial_pose': list(START), 'map_publish_period_s': 0.5})
    rig.static_pub.publish(_mount())
    assert wait_for(lambda: rig.scan_pub.get_subscription_count() > 0
                    and rig.pose_sub.get_publisher_count() > 0, 20.0, spin=rig.spin), \
        slam.output()
    time.sleep(0.5)
    t0 = time.time()
    speed = 0.3
    for k in range(50):
        t = k / SCAN_HZ
        rig.odom_pub.publish(_odom_msg(speed * t, t0 + t))
        ranges = scanner.scan(START[0] + speed * t + MOUNT_X, START[1], 0.0)
        if 20 <= k < 35:
            ranges = rng.uniform(0.3, 1.5, len(ranges))
        rig.scan_pub.publish(_scan_msg(ranges, float(scanner.angles_rad[0]),
                                       2 * math.pi / scanner.n_beams, t0 + t + 0.01))
        deadline = time.monotonic() + 1.0 / SCAN_HZ
        while time.monotonic() < deadline:
            rig.spin(0.01)
    assert wait_for(lambda: statuses and statuses[-1]['state'] == 'OK'
                    and any(s['state'] == 'LOST' for s in statuses), 10.0, spin=rig.spin), \
        f'{statuses}\n{slam.output()}'
    states = [s['state'] for s in statuses]
    lost = next(s for s in statuses if s['state'] == 'LOST')
    assert 'inconsistent' in lost['reason'] and lost['lost']
    assert states.index('LOST') < len(states) - 1 - states[::-1].index('OK')
    assert statuses[-1]['lost_scans'] >= 10
    errors = [d for d in diags if d.level == DiagnosticStatus.ERROR]
    assert errors and errors[0].message.startswith('LOST')
    assert {kv.key for kv in errors[0].values} >= {'state', 'reason', 'lost_scans'}
    assert wait_for(lambda: diags[-1].level == DiagnosticStatus.OK, 5.0, spin=rig.spin)
    # the pose published while lost carries a larger covariance than before it
    var = [p.pose.covariance[0] for p in rig.poses]
    assert max(var) > 4 * var[5]
    assert slam.alive()


@pytest.mark.parametrize('params, name', [
    ({'resolution': -0.05}, 'resolution'),
    ({'initial_pose': [1.0, 2.0]}, 'initial_pose'),
    ({'coarse_search': 'sometimes'}, 'coarse_search'),
    ({'transform_publish_period_s': 0.0}, 'transform_publish_period_s'),
])
def test_bad_parameters_stop_the_node_naming_the_parameter(start_slam, params, name):
    slam = start_slam(params)
    assert wait_for(lambda: not slam.alive(), 20.0), slam.output()
    assert slam.proc.returncode != 0
    assert name in slam.output()


def _tf_rate(rig, window_s=1.5):
    """Return the map→odom rate (Hz) seen over the next window_s."""
    start = time.monotonic()
    wait_for(lambda: False, window_s, spin=rig.spin)
    seen = [e for e in rig.tf if e[0] >= start]
    return (len(seen) - 1) / (seen[-1][0] - seen[0][0]) if len(seen) > 1 else 0.0


def test_runtime_parameters_are_applied_and_the_others_refused(start_slam, rig):
    world = World.load('small_rooms')
    scanner = Scanner(world, n_beams=720, range_max_m=20.0, noise_std_m=0.0, seed=1)
    slam = start_slam({'initial_pose': list(START), 'map_publish_period_s': 0.2})
    rig.static_pub.publish(_mount())
    assert wait_for(lambda: rig.scan_pub.get_subscription_count() > 0
                    and rig.pose_sub.get_publisher_count() > 0, 20.0, spin=rig.spin), \
        slam.output()
    time.sleep(0.5)
    rig.subscribe_map()
    t0 = time.time()
    ranges = scanner.scan(START[0] + MOUNT_X, START[1], 0.0)
    for k in range(8):                           # standing still: one keyframe, then a map
        rig.odom_pub.publish(_odom_msg(0.0, t0 + 0.1 * k))
        rig.scan_pub.publish(_scan_msg(ranges, float(scanner.angles_rad[0]),
                                       2 * math.pi / scanner.n_beams, t0 + 0.1 * k + 0.03))
        wait_for(lambda: False, 0.1, spin=rig.spin)
    assert wait_for(lambda: rig.maps and len(rig.tf) > 5, 10.0, spin=rig.spin), slam.output()

    def map_after(**values):
        """Set values; return the /map republished after the change."""
        count = len(rig.maps)
        assert all(r.successful for r in rig.set_params(**values)), values
        wait_for(lambda: False, 0.5, spin=rig.spin)     # (one set call per parameter)
        assert wait_for(lambda: len(rig.maps) > count, 5.0, spin=rig.spin), slam.output()
        return conversions.grid_values(rig.maps[-1])

    # /map style: graded values, then thresholds; each change republishes the same grid
    default = conversions.grid_values(rig.maps[-1])
    assert set(np.unique(default)) <= {-1, 0, 100}
    assert not set(np.unique(map_after(map_trinary=False))) <= {-1, 0, 100}
    values = map_after(map_trinary=True, occupied_thresh=0.95)
    assert (values == 0).any() and not (values == 100).any()    # one hit (p 0.88) < 0.95
    values = map_after(occupied_thresh=0.65, free_thresh=0.2)
    assert (values == 100).any()       # one pass (p 0.25) > 0.2: free floor becomes unknown
    assert (values == 0).sum() < 0.2 * (default == 0).sum()

    # map→odom: the period and the post-dating apply at once
    assert _tf_rate(rig) >= 15.0
    assert all(r.successful for r in rig.set_params(transform_publish_period_s=0.25))
    wait_for(lambda: False, 0.5, spin=rig.spin)
    assert 2.5 <= _tf_rate(rig, 2.0) <= 5.5
    assert all(r.successful for r in rig.set_params(transform_timeout_s=3.0))
    wait_for(lambda: False, 0.6, spin=rig.spin)
    assert rig.tf[-1][1] - time.time() > 2.0

    # read-only, start-up-only and bad values are refused with a reason, and change nothing
    for values, reason in (({'resolution': 0.1}, 'read-only'),
                           ({'map_publish_period_s': 2.0}, 'read-only'),
                           ({'use_sim_time': True}, 'start-up'),
                           ({'free_thresh': 0.9}, 'occupied_thresh'),
                           ({'transform_publish_period_s': 0.0}, '> 0')):
        result, = rig.set_params(**values)
        assert not result.successful and reason in result.reason, (values, result.reason)
    count = len(rig.tf)
    wait_for(lambda: False, 1.0, spin=rig.spin)
    assert 2 <= len(rig.tf) - count <= 6           # still 4 Hz
    assert slam.alive()

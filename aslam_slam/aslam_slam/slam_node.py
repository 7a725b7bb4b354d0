"""ROS 2 node `slam`: /scan + /odom + /tf_static → /map, map→odom on /tf, /slam/pose.

Thin wiring around core.slam.Slam. Scans, the map timer and the save service run in one
mutually exclusive callback group (they share the SLAM state). /odom has a group of its own:
its callback only queues the sample, and each scan drains the queue into the SLAM before it
is processed, so odometry keeps being taken off the wire while a long scan callback (a loop
closure, a grid rebuild) runs, and the next scan finds it. The map→odom broadcaster has its
own group too, on a MultiThreadedExecutor, so /tf never stalls below its rate.
"""

from collections import deque
import math
import sys
import threading
import time

from nav_msgs.msg import OccupancyGrid, Odometry
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from sensor_msgs.msg import LaserScan
from std_msgs.msg import UInt32
from tf2_msgs.msg import TFMessage

from aslam_common import map_io
from aslam_msgs.srv import SaveMap
from aslam_slam import conversions
from aslam_slam.core.slam import Slam
from aslam_slam.settings import NODE_PARAMETERS, PARAMETERS, ConfigError, convert, slam_config

TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
TF_STATIC_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL,
                           history=HistoryPolicy.KEEP_LAST)
MAP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)


class SlamNode(Node):
    """KISS-ICP + odometry SLAM publishing the map and the map→odom correction."""

    def __init__(self):
        super().__init__('slam')
        values = {}
        for name, default, kind, description in PARAMETERS + NODE_PARAMETERS:
            descriptor = ParameterDescriptor(description=description, dynamic_typing=True,
                                             read_only=True)
            value = self.declare_parameter(name, default, descriptor).value
            values[name] = convert(name, kind, [] if value is None else value)
        for name in ('map_publish_period_s', 'transform_publish_period_s', 'tf_wait_s'):
            if not values[name] > 0.0:
                raise ConfigError(name, f'must be > 0, got {values[name]}')
        if values['transform_timeout_s'] < 0.0:
            raise ConfigError('transform_timeout_s', 'must be >= 0')
        self.params = values
        self.slam = Slam(slam_config(values))
        self.map_frame = values['map_frame'].strip('/')
        self.odom_frame = values['odom_frame'].strip('/')
        self.base_frame = values['base_frame'].strip('/')
        self._mounts = {}                 # laser frame → base→laser pose
        self._first_scan_wall = None
        self._warned = set()
        self._last_scan_stamp = None
        self._last_tf_stamp = 0.0
        self._map_to_odom = None          # (pose, scan stamp) read by the TF thread
        self._map_version = -1
        self._published_version = None
        self.counters = {'scans': 0, 'dropped_no_tf': 0, 'out_of_order': 0, 'bad_scans': 0,
                         'bad_odom': 0, 'errors': 0}

        self._odom_inbox = deque(maxlen=5000)   # (stamp, pose, twist) waiting for the SLAM
        self._odom_lock = threading.Lock()
        work = MutuallyExclusiveCallbackGroup()
        odom_group = MutuallyExclusiveCallbackGroup()
        tf_group = MutuallyExclusiveCallbackGroup()
        self._map_pub = self.create_publisher(OccupancyGrid, 'map', MAP_QOS)
        self._tf_pub = self.create_publisher(TFMessage, '/tf', TF_QOS)
        self._pose_pub = self.create_publisher(
            conversions.PoseWithCovarianceStamped, 'slam/pose', 10)
        self._count_pub = self.create_publisher(UInt32, 'slam/scans_integrated', MAP_QOS)
        self.create_subscription(LaserScan, 'scan', self._on_scan, qos_profile_sensor_data,
                                 callback_group=work)
        self.create_subscription(Odometry, 'odom', self._on_odom, 50,
                                 callback_group=odom_group)
        self.create_subscription(TFMessage, '/tf_static', self._on_tf_static, TF_STATIC_QOS,
                                 callback_group=work)
        self.create_service(SaveMap, 'slam/save_map', self._on_save_map, callback_group=work)
        self.create_timer(values['map_publish_period_s'], self._publish_map,
                          callback_group=work)
        self.create_timer(values['transform_publish_period_s'], self._publish_tf,
                          callback_group=tf_group)
        cfg = self.slam.config
        self.get_logger().info(
            f'slam: initial pose {cfg.initial_pose}, resolution {cfg.grid.resolution_m} m, '
            f'map update {cfg.map_update_distance_m} m / {cfg.map_update_angle_rad} rad, '
            f'at rest {cfg.rest.distance_m} m / {cfg.rest.angle_rad} rad, '
            f'odometry {"on" if cfg.use_odometry else "off"}, '
            f'loop closure {"on" if cfg.loop.enabled else "off"}')

    # ------------------------------------------------------------ callbacks
    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    def _on_tf_static(self, msg):
        for tf in msg.transforms:
            if tf.header.frame_id.strip('/') == self.base_frame:
                self._mounts[tf.child_frame_id.strip('/')] = conversions.transform_pose(
                    tf.transform)

    def _on_odom(self, msg):
        try:
            stamp, pose, twist = conversions.odometry_sample(msg)
            if not all(math.isfinite(v) for v in (*pose, *twist, stamp)):
                raise ValueError('non-finite odometry')
        except (ValueError, AttributeError) as exc:
            self.counters['bad_odom'] += 1
            self._warn_once('bad_odom', f'ignoring bad /odom message: {exc}')
            return
        child = msg.child_frame_id.strip('/')
        if child and child != self.base_frame:
            self._warn_once('odom_child', f'/odom child frame {child!r} is not base_frame '
                            f'{self.base_frame!r}; using it as the base pose anyway')
        with self._odom_lock:
            self._odom_inbox.append((stamp, pose, twist))

    def _drain_odometry(self):
        """Hand every queued odometry sample to the SLAM (called in the SLAM's group)."""
        with self._odom_lock:
            samples = list(self._odom_inbox)
            self._odom_inbox.clear()
        for stamp, pose, twist in samples:
            self.slam.add_odometry(stamp, pose, twist)

    def _mount_for(self, frame):
        if frame in ('', self.base_frame):
            return (0.0, 0.0, 0.0)
        if frame in self._mounts:
            return self._mounts[frame]
        now = time.monotonic()
        if self._first_scan_wall is None:
            self._first_scan_wall = now
        if now - self._first_scan_wall < self.params['tf_wait_s']:
            return None
        self._warn_once('mount', f'no {self.base_frame}→{frame} on /tf_static after '
                        f'{self.params["tf_wait_s"]} s: assuming the laser at the base origin')
        return (0.0, 0.0, 0.0)

    def _on_scan(self, msg):
        self.counters['scans'] += 1
        stamp = conversions.stamp_s(msg.header.stamp)
        mount = self._mount_for(msg.header.frame_id.strip('/'))
        if mount is None:
            self.counters['dropped_no_tf'] += 1
            return
        if self._last_scan_stamp is not None and stamp <= self._last_scan_stamp:
            self.counters['out_of_order'] += 1
            self._warn_once('order', f'scan stamp {stamp:.3f} not after '
                            f'{self._last_scan_stamp:.3f} (time went backwards?): dropped')
            return
        self._drain_odometry()
        try:
            ranges, angles = conversions.scan_arrays(msg)
            result = self.slam.process_scan(stamp, ranges, angles, mount)
        except (ValueError, FloatingPointError) as exc:
            self.counters['bad_scans'] += 1
            self._warn_once('bad_scan', f'ignoring bad scan: {exc}')
            return
        except Exception as exc:  # noqa: BLE001 - a bad scan must never end the node
            self.counters['errors'] += 1
            self.get_logger().error(f'scan processing failed: {exc!r}')
            return
        self._last_scan_stamp = stamp
        if result is None:
            self.counters['bad_scans'] += 1
            return
        if result.map_to_odom is not None:
            self._map_to_odom = (result.map_to_odom, stamp)
        self._pose_pub.publish(conversions.pose_with_covariance(
            self.map_frame, result.pose, result.covariance, stamp))
        if result.keyframe:
            self._count_pub.publish(UInt32(data=self.slam.keyframes))
            self._map_version += 1
        if result.loop_closures:
            self._map_version += 1
        if result.keyframe and (self._published_version is None or result.rest_keyframe):
            self._publish_map()     # the first map, and the view from a stop, go out at once

    def _publish_tf(self):
        state = self._map_to_odom
        if state is None:
            return
        pose, scan_stamp = state
        now = self.get_clock().now().nanoseconds * 1e-9
        stamp = max(now, scan_stamp) + self.params['transform_timeout_s']
        stamp = max(stamp, self._last_tf_stamp)        # never backwards in time
        self._last_tf_stamp = stamp
        self._tf_pub.publish(conversions.tf_message([conversions.transform_stamped(
            self.map_frame, self.odom_frame, pose, stamp)]))

    def _publish_map(self):
        if self.slam.keyframes == 0 or self._published_version == self._map_version:
            return
        grid = self.slam.grid()
        p = self.params
        values = grid.to_ros_values(p['occupied_thresh'], p['free_thresh'], p['map_trinary'])
        stamp = self._last_scan_stamp or self.get_clock().now().nanoseconds * 1e-9
        self._map_pub.publish(conversions.occupancy_grid(values, grid.resolution, grid.origin_xy,
                                                         self.map_frame, stamp))
        self._published_version = self._map_version

    def _on_save_map(self, request, response):
        prefix = request.path.strip()
        if not prefix:
            response.success, response.message = False, 'empty path'
            return response
        if self.slam.keyframes == 0:
            response.success, response.message = False, 'no map yet (no scan integrated)'
            return response
        try:
            grid = self.slam.grid()
            occ = float(request.occupied_thresh) or 0.65
            free = float(request.free_thresh) or 0.25
            response.yaml_path = map_io.save_map(prefix, grid.to_ros_values(trinary=False),
                                                 grid.resolution, grid.origin_xy, occ, free)
            response.success = True
            response.message = (f'saved {grid.width}x{grid.height} map '
                                f'({self.slam.keyframes} scans) to {response.yaml_path}')
        except (OSError, ValueError) as exc:
            response.success, response.message = False, f'save failed: {exc}'
        self.get_logger().info(response.message)
        return response


def main(args=None):
    rclpy.init(args=args)
    try:
        node = SlamNode()
    except (ConfigError, ParameterException) as exc:
        rclpy.logging.get_logger('slam').fatal(f'invalid configuration: {exc}')
        rclpy.try_shutdown()
        sys.exit(2)
    executor = MultiThreadedExecutor(num_threads=3)   # SLAM work, /odom, /tf
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:  # a take racing SIGINT's shutdown (rclpy): a clean stop
        if rclpy.ok():
            raise
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()

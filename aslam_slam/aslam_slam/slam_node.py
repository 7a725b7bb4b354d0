"""ROS 2 node `slam`: /scan + /odom + /tf_static → /map, map→odom on /tf, /slam/pose.

Thin wiring around core.slam.Slam, run by aslam_common's runner (one SingleThreadedExecutor).
Every executor callback is short: /scan only queues the message on the SLAM worker thread,
/odom only queues the sample, /tf_static records the laser mount, and the map→odom timer
republishes the latest correction. The worker does the SLAM work: it drains the odometry,
registers the scan, publishes /slam/pose, and publishes /map when it changed (at once for the
first map and the view from a stop, else when the map timer asked). So odometry keeps coming
off the wire and /tf keeps its rate while a scan takes long (a loop closure, a grid rebuild),
and no callback waits behind another. The worker's inbox holds as many scans as the
sensor-data queue (5); when the SLAM falls further behind, the oldest is dropped, counted
and logged. The save_map service shares the SLAM state with the worker under one lock: a
save waits for the scan in progress.
"""

from collections import deque
import math
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.node import Node
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String, UInt32
from tf2_msgs.msg import TFMessage

from aslam_common import map_io
from aslam_common.ros.params import NodeParameters
from aslam_common.ros.qos import MAP_QOS, SENSOR_QOS, TF_QOS, TF_STATIC_QOS
from aslam_common.ros.runner import Worker, main_for
from aslam_msgs.srv import SaveMap
from aslam_slam import conversions
from aslam_slam.config import SlamNodeConfig, SlamParameters
from aslam_slam.core.slam import Slam
from aslam_slam.publication import MapPublication, tf_stamp

SCAN_INBOX = 5            # scans waiting for the SLAM, as the sensor-data queue's depth
DROP_LOG_PERIOD_S = 10.0  # at most one "scans dropped" warning this often
_MAP_DUE = object()       # worker item: publish /map if it changed


class SlamNode(Node):
    """KISS-ICP + odometry SLAM publishing the map and the map→odom correction."""

    def __init__(self):
        super().__init__('slam')
        self.params = NodeParameters(self, SlamParameters, SlamNodeConfig,
                                     on_change=self._on_params)
        cfg = self.params[SlamNodeConfig]
        self.slam = Slam(self.params[SlamParameters].to_core())
        self.map_frame = cfg.map_frame.strip('/')
        self.odom_frame = cfg.odom_frame.strip('/')
        self.base_frame = cfg.base_frame.strip('/')
        self._tf_wait_s = cfg.tf_wait_s
        self._tf_timeout_s = cfg.transform_timeout_s
        self._map_style = (cfg.occupied_thresh, cfg.free_thresh, cfg.map_trinary)
        self._mounts = {}                 # laser frame → base→laser pose
        self._first_scan_wall = None
        self._warned = set()
        self._last_scan_stamp = None
        self._last_tf_stamp = 0.0
        self._map_to_odom = None          # (pose, scan stamp): one tuple, read by the /tf timer
        self._maps = MapPublication()
        self._map_due = False
        self._last_drop_log = -math.inf
        self.counters = {'scans': 0, 'dropped_busy': 0, 'dropped_no_tf': 0, 'out_of_order': 0,
                         'bad_scans': 0, 'bad_odom': 0, 'errors': 0}

        self._odom_inbox = deque(maxlen=5000)   # (stamp, pose, twist) waiting for the SLAM
        self._odom_lock = threading.Lock()
        self._slam_lock = threading.Lock()      # the SLAM state: worker and save_map
        self._map_pub = self.create_publisher(OccupancyGrid, 'map', MAP_QOS)
        self._tf_pub = self.create_publisher(TFMessage, '/tf', TF_QOS)
        self._pose_pub = self.create_publisher(
            conversions.PoseWithCovarianceStamped, 'slam/pose', 10)
        self._count_pub = self.create_publisher(UInt32, 'slam/scans_integrated', MAP_QOS)
        # The localisation state: latched on change, and every map period on /diagnostics.
        self._status_pub = self.create_publisher(String, 'slam/status', MAP_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._status = None               # (summary, scan stamp) last published
        self._status_key = None
        self._worker = Worker(self._work, depth=SCAN_INBOX, name='slam',
                              on_error=self._on_worker_error)
        self.create_subscription(LaserScan, 'scan', self._on_scan, SENSOR_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, 50)
        self.create_subscription(TFMessage, '/tf_static', self._on_tf_static, TF_STATIC_QOS)
        self.create_service(SaveMap, 'slam/save_map', self._on_save_map)
        self.create_timer(cfg.map_publish_period_s, self._on_map_timer)
        self._tf_timer = self.create_timer(cfg.transform_publish_period_s, self._publish_tf)
        core = self.slam.config
        self.get_logger().info(
            f'slam: initial pose {core.initial_pose}, resolution {core.grid.resolution_m} m, '
            f'map update {core.map_update_distance_m} m / {core.map_update_angle_rad} rad, '
            f'at rest {core.rest.distance_m} m / {core.rest.angle_rad} rad, '
            f'odometry {"on" if core.use_odometry else "off"}, '
            f'loop closure {"on" if core.loop.enabled else "off"}')

    def shutdown(self):
        """Stop the worker (the scan in progress finishes) and log the counters."""
        self._worker.stop(timeout=5.0)
        self.counters['dropped_busy'] = self._worker.dropped
        self.get_logger().info(f'slam: {self.slam.keyframes} keyframes; {self.counters}')

    # ------------------------------------------------------------ parameters
    def _on_params(self, configs, names):
        """Apply a runtime change (the NodeParameters refuse read-only ones)."""
        cfg = configs[SlamNodeConfig]
        if 'transform_publish_period_s' in names:
            self._tf_timer.timer_period_ns = int(cfg.transform_publish_period_s * 1e9)
        self._tf_timeout_s = cfg.transform_timeout_s
        style = (cfg.occupied_thresh, cfg.free_thresh, cfg.map_trinary)
        if style != self._map_style:
            self._map_style = style       # the worker republishes the grid in the new style
            self._on_map_timer()

    # ------------------------------------------------------------ executor callbacks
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

    def _on_scan(self, msg):
        self.counters['scans'] += 1
        if self._worker.submit(msg):
            return
        self.counters['dropped_busy'] = self._worker.dropped
        now = time.monotonic()
        if now - self._last_drop_log >= DROP_LOG_PERIOD_S:
            self._last_drop_log = now
            self.get_logger().warning(
                f'SLAM behind the scans: {self._worker.dropped} of {self.counters["scans"]} '
                f'scans dropped so far (inbox of {SCAN_INBOX} full)')

    def _on_map_timer(self):
        """Ask the worker for /map: now if it is idle, else after the scan it is on."""
        status = self._status
        if status is not None:
            self._diag_pub.publish(conversions.diagnostics_msg(
                status[0], conversions.time_msg(status[1])))
        self._map_due = True
        if self._worker.pending() == 0:
            self._worker.submit(_MAP_DUE)

    def _publish_tf(self):
        state = self._map_to_odom
        if state is None:
            return
        pose, scan_stamp = state
        now = self.get_clock().now().nanoseconds * 1e-9
        stamp = tf_stamp(now, scan_stamp, self._tf_timeout_s, self._last_tf_stamp)
        self._last_tf_stamp = stamp
        self._tf_pub.publish(conversions.tf_message([conversions.transform_stamped(
            self.map_frame, self.odom_frame, pose, stamp)]))

    def _on_save_map(self, request, response):
        prefix = request.path.strip()
        if not prefix:
            response.success, response.message = False, 'empty path'
            return response
        try:
            with self._slam_lock:
                if self.slam.keyframes == 0:
                    response.success = False
                    response.message = 'no map yet (no scan integrated)'
                    return response
                grid = self.slam.grid()
                values = grid.to_ros_values(trinary=False)
                resolution, origin = grid.resolution, grid.origin_xy
                size, keyframes = (grid.width, grid.height), self.slam.keyframes
            occ = float(request.occupied_thresh) or 0.65
            free = float(request.free_thresh) or 0.25
            response.yaml_path = map_io.save_map(prefix, values, resolution, origin, occ, free)
            response.success = True
            response.message = (f'saved {size[0]}x{size[1]} map ({keyframes} scans) to '
                                f'{response.yaml_path}')
        except (OSError, ValueError) as exc:
            response.success, response.message = False, f'save failed: {exc}'
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------ worker thread
    def _on_worker_error(self, exc):
        self.counters['errors'] += 1
        self.get_logger().error(f'scan processing failed: {exc!r}')

    def _work(self, item):
        with self._slam_lock:
            if item is not _MAP_DUE:
                self._process(item)
            if self._map_due:
                self._map_due = False
                self._publish_map()

    def _mount_for(self, frame):
        if frame in ('', self.base_frame):
            return (0.0, 0.0, 0.0)
        if frame in self._mounts:
            return self._mounts[frame]
        now = time.monotonic()
        if self._first_scan_wall is None:
            self._first_scan_wall = now
        if now - self._first_scan_wall < self._tf_wait_s:
            return None
        self._warn_once('mount', f'no {self.base_frame}→{frame} on /tf_static after '
                        f'{self._tf_wait_s} s: assuming the laser at the base origin')
        return (0.0, 0.0, 0.0)

    def _drain_odometry(self):
        """Hand every queued odometry sample to the SLAM."""
        with self._odom_lock:
            samples = list(self._odom_inbox)
            self._odom_inbox.clear()
        for stamp, pose, twist in samples:
            self.slam.add_odometry(stamp, pose, twist)

    def _process(self, msg):
        """Register one scan; publish its pose, and /map when it is new or a stop's view."""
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
        self._last_scan_stamp = stamp
        self._publish_status(stamp)
        if result is None:
            self.counters['bad_scans'] += 1
            return
        if result.map_to_odom is not None:
            self._map_to_odom = (result.map_to_odom, stamp)
        self._pose_pub.publish(conversions.pose_with_covariance(
            self.map_frame, result.pose, result.covariance, stamp))
        if result.keyframe:
            self._count_pub.publish(UInt32(data=self.slam.keyframes))
        if self._maps.on_scan(result):
            self._map_due = True    # the first map, and the view from a stop, go out at once

    def _publish_status(self, stamp):
        """Publish /slam/status and /diagnostics when the state or its reason changed."""
        summary = self.slam.health.summary()
        self._status = (summary, stamp)
        key = (summary['state'], summary['reason'])
        if key == self._status_key:
            return
        if self._status_key is not None or key[0] != 'OK':
            self.get_logger().info(f'slam: localisation {key[0]}'
                                   + (f' ({key[1]})' if key[1] else ''))
        self._status_key = key
        self._status_pub.publish(String(data=conversions.status_text(summary, stamp)))
        self._diag_pub.publish(conversions.diagnostics_msg(summary, conversions.time_msg(stamp)))

    def _publish_map(self):
        style = self._map_style
        if not self._maps.due(self.slam.keyframes, style):
            return
        version = self._maps.version
        grid = self.slam.grid()
        occupied, free, trinary = style
        values = grid.to_ros_values(occupied, free, trinary)
        stamp = self._last_scan_stamp or self.get_clock().now().nanoseconds * 1e-9
        self._map_pub.publish(conversions.occupancy_grid(values, grid.resolution, grid.origin_xy,
                                                         self.map_frame, stamp))
        self._maps.published(version, style)


main = main_for(SlamNode, 'slam')


if __name__ == '__main__':
    main()

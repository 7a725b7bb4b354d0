"""ROS 2 node `ld_oem_driver`: SICK LD-OEM 1000 over TCP -> /scan, /tf_static, /diagnostics.

Thin wiring only: parameters come from config.py (all read-only: the device is configured
from them at start-up), the device is driven by core.driver_loop.DriverLoop in its own
thread, and its scans are converted with conversions.py and published from that thread
(rclpy publishers are thread-safe).
"""

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import LaserScan

from aslam_common.ros.params import NodeParameters
from aslam_common.ros.qos import SENSOR_QOS, TF_STATIC_QOS
from aslam_common.ros.runner import main_for

from . import conversions
from .config import DriverConfig, PublishConfig
from .core.driver_loop import DriverLoop


class LdOemDriverNode(Node):
    """Publish LaserScans from an LD-OEM 1000 and report its health."""

    def __init__(self):
        super().__init__('ld_oem_driver')
        self.params = NodeParameters(self, DriverConfig, PublishConfig)
        self.config = self.params[DriverConfig]
        pub = self.params[PublishConfig]
        self._scan_pub = self.create_publisher(LaserScan, 'scan', SENSOR_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        if pub.publish_tf and conversions.TFMessage is None:
            self.get_logger().warning('tf2_msgs is not installed: no /tf_static '
                                      f'{pub.base_frame_id} -> {self.config.frame_id}')
        elif pub.publish_tf:
            self._tf_pub = self.create_publisher(conversions.TFMessage, '/tf_static',
                                                 TF_STATIC_QOS)
            self._tf_pub.publish(conversions.mount_transform(
                pub.base_frame_id, self.config.frame_id, pub.mount_x, pub.mount_y,
                pub.mount_yaw, self._now_s() or 0.0))
        self._loop = DriverLoop(self.config, self._publish_scan, self._now_s, self._log)
        self.create_timer(pub.diagnostics_period_s, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._loop.start()
        self.get_logger().info(
            f'ld_oem_driver: {self.config.host}:{self.config.port}, {self.config.motor_hz} Hz, '
            f'{self.config.angle_step_deg} deg, frame {self.config.frame_id}')

    def _now_s(self):
        """Return ROS time in s, or None while it is unset (sim time before /clock)."""
        nanoseconds = self.get_clock().now().nanoseconds
        return nanoseconds * 1e-9 if nanoseconds > 0 else None

    def _publish_scan(self, fields, stamp_s):
        cfg = self.config
        msg = conversions.to_laser_scan(fields, stamp_s, cfg.frame_id, cfg.range_min_m,
                                        cfg.range_max_m)
        try:
            self._scan_pub.publish(msg)
        except Exception:
            # Ctrl-C shuts the context down before shutdown() stops the worker: keep the
            # session alive so that shutdown() can still park the device.
            if self.context.ok():
                raise

    def _publish_diagnostics(self):
        status = self._loop.status()
        self._diag_pub.publish(conversions.diagnostics(status, self.config,
                                                       self._now_s() or 0.0))
        deadline = self.config.connect_deadline_s
        if deadline > 0.0 and status.state != 'streaming' and status.link_down_s > deadline:
            self.get_logger().fatal(
                f'no link to {self.config.host}:{self.config.port} for {deadline:g} s '
                f'(connect_deadline_s): {status.last_error or "not connected"}; exiting')
            raise SystemExit(1)

    def _log(self, level, text):
        # one call site per severity: rclpy refuses to change the severity of a call site
        logger = self.get_logger()
        if level == 'error':
            logger.error(text)
        elif level == 'warn':
            logger.warning(text)
        else:
            logger.info(text)

    def shutdown(self):
        """Park the device (CANCEL_PROFILE, TRANS_IDLE) and close the link."""
        loop = getattr(self, '_loop', None)
        if loop is not None:
            loop.stop()


main = main_for(LdOemDriverNode, 'ld_oem_driver')


if __name__ == '__main__':
    main()

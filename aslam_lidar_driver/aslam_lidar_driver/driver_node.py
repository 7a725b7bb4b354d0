"""ROS 2 node `ld_oem_driver`: SICK LD-OEM 1000 over TCP -> /scan, /tf_static, /diagnostics.

Thin wiring only: parameters are declared and validated here (one table), the device is
driven by core.driver_loop.DriverLoop in a worker thread, and its scans are converted with
conversions.py and published from that thread (rclpy publishers are thread-safe).
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from . import conversions
from .core.config import ConfigError, DriverConfig
from .core.driver_loop import DriverLoop

# name, default, kind, description. Kinds: str, int, float, bool, floats (list of numbers).
PARAMETERS = (
    ('host', '192.168.1.10', 'str', 'device IP address (factory default 192.168.1.10)'),
    ('port', 49152, 'int', 'device TCP port'),
    ('frame_id', 'laser', 'str', 'frame of the published scans'),
    ('base_frame_id', 'base_link', 'str', 'parent frame of the static mounting transform'),
    ('sensor_id', 1, 'int', 'sensor ID written with the global configuration (1-254)'),
    ('motor_hz', 10, 'int', 'scan frequency in Hz, integer 5-20'),
    ('angle_step_deg', 0.5, 'float', 'angle step, a multiple of 0.125 deg up to 1.0 deg'),
    ('sectors_deg', [], 'floats',
     'measuring sectors as [min, max, ...] in the laser frame, degrees CCW from +x; '
     'empty = full circle'),
    ('inverted', False, 'bool', 'scanner mounted upside down (mirrors the angles)'),
    ('range_min_m', 0.5, 'float', 'LaserScan range_min in m'),
    ('range_max_m', 250.0, 'float', 'LaserScan range_max in m; farther points become +inf'),
    ('echo', False, 'bool', 'request echo amplitudes and publish them as intensities'),
    ('connect_timeout_s', 2.0, 'float', 'TCP connect timeout in s'),
    ('reply_timeout_s', 2.0, 'float', 'timeout for each command reply (and motor spin-up) in s'),
    ('stream_timeout_s', 1.0, 'float', 'longest wait for the next profile before reconnecting'),
    ('reconnect_backoff_s', 0.1, 'float', 'first wait before a reconnect in s (doubles)'),
    ('reconnect_backoff_max_s', 1.0, 'float', 'longest wait between reconnects in s'),
    ('publish_tf', True, 'bool', 'publish base_frame_id -> frame_id on /tf_static'),
    ('mount_x', 0.0, 'float', 'laser position in base_frame_id, x in m'),
    ('mount_y', 0.0, 'float', 'laser position in base_frame_id, y in m'),
    ('mount_yaw', 0.0, 'float', 'laser yaw in base_frame_id in rad'),
    ('diagnostics_period_s', 1.0, 'float', 'period of /diagnostics in s (wall time)'),
)
CONFIG_FIELDS = set(DriverConfig.__dataclass_fields__)


def _convert(name, kind, value):
    """Return a parameter value in its kind, or raise ConfigError naming the parameter."""
    ok = {
        'str': isinstance(value, str),
        'int': isinstance(value, int) and not isinstance(value, bool),
        'float': isinstance(value, (int, float)) and not isinstance(value, bool),
        'bool': isinstance(value, bool),
        'floats': (isinstance(value, (list, tuple, bytes))
                   or type(value).__name__ == 'array')
                  and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                          for v in value),
    }[kind]
    if not ok:
        raise ConfigError(name, f'{value!r} is not a {kind} value')
    if kind == 'float':
        return float(value)
    if kind == 'floats':
        return tuple(float(v) for v in value)
    return value


class LdOemDriverNode(Node):
    """Publish LaserScans from an LD-OEM 1000 and report its health."""

    def __init__(self):
        super().__init__('ld_oem_driver')
        values = {}
        for name, default, kind, description in PARAMETERS:
            descriptor = ParameterDescriptor(description=description, dynamic_typing=True,
                                             read_only=True)
            value = self.declare_parameter(name, default, descriptor).value
            values[name] = _convert(name, kind, [] if value is None else value)
        self.params = values
        self.config = DriverConfig(**{k: v for k, v in values.items() if k in CONFIG_FIELDS})
        if not values['diagnostics_period_s'] > 0:
            raise ConfigError('diagnostics_period_s', 'must be > 0')
        self._scan_pub = self.create_publisher(LaserScan, 'scan', qos_profile_sensor_data)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        if values['publish_tf'] and conversions.TFMessage is None:
            self.get_logger().warning('tf2_msgs is not installed: no /tf_static '
                                      f'{values["base_frame_id"]} -> {values["frame_id"]}')
        elif values['publish_tf']:
            latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                 reliability=ReliabilityPolicy.RELIABLE)
            self._tf_pub = self.create_publisher(conversions.TFMessage, '/tf_static', latched)
            self._tf_pub.publish(conversions.mount_transform(
                values['base_frame_id'], values['frame_id'], values['mount_x'],
                values['mount_y'], values['mount_yaw'], self._now_s() or 0.0))
        self._loop = DriverLoop(self.config, self._publish_scan, self._now_s, self._log)
        self.create_timer(values['diagnostics_period_s'], self._publish_diagnostics,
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
            # Ctrl-C shuts the context down before destroy_node() stops the worker: keep the
            # session alive so that destroy_node() can still park the device.
            if self.context.ok():
                raise

    def _publish_diagnostics(self):
        self._diag_pub.publish(conversions.diagnostics(self._loop.status(), self.config,
                                                       self._now_s() or 0.0))

    def _log(self, level, text):
        # one call site per severity: rclpy refuses to change the severity of a call site
        logger = self.get_logger()
        if level == 'error':
            logger.error(text)
        elif level == 'warn':
            logger.warning(text)
        else:
            logger.info(text)

    def destroy_node(self):
        """Park the device (CANCEL_PROFILE, TRANS_IDLE), close the link, then destroy."""
        loop = getattr(self, '_loop', None)
        if loop is not None:
            loop.stop()
        return super().destroy_node()


def main(args=None):
    rclpy.init(args=args)
    try:
        node = LdOemDriverNode()
    except (ConfigError, ParameterException) as exc:
        rclpy.logging.get_logger('ld_oem_driver').fatal(f'invalid configuration: {exc}')
        rclpy.try_shutdown()
        sys.exit(2)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:  # a take racing SIGINT's shutdown (rclpy): a clean stop
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()

"""Message conversions of the LD-OEM driver: ScanFields -> LaserScan, mount TF, diagnostics."""

import array
import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TransformStamped
import numpy as np
from sensor_msgs.msg import LaserScan

from aslam_usp.services import MotorMode, SensorMode

try:
    from tf2_msgs.msg import TFMessage
except ImportError:  # no tf2_msgs wheel for pip installs; a full ROS 2 install has it
    TFMessage = None


def time_msg(stamp_s):
    """Convert float seconds to builtin_interfaces/Time."""
    sec = math.floor(stamp_s)
    nanosec = int(round((stamp_s - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return Time(sec=int(sec), nanosec=nanosec)


def _float32_array(values):
    out = array.array('f')
    out.frombytes(np.ascontiguousarray(values, dtype=np.float32).tobytes())
    return out


def to_laser_scan(fields, stamp_s, frame_id, range_min_m, range_max_m):
    """Build a sensor_msgs/LaserScan from ScanFields stamped at stamp_s (ray 0's time)."""
    msg = LaserScan()
    msg.header.stamp = time_msg(stamp_s)
    msg.header.frame_id = frame_id
    msg.angle_min = fields.angle_min_rad
    msg.angle_max = fields.angle_max_rad
    msg.angle_increment = fields.angle_increment_rad
    msg.time_increment = fields.time_increment_s
    msg.scan_time = fields.scan_time_s
    msg.range_min = float(range_min_m)
    msg.range_max = float(range_max_m)
    msg.ranges = _float32_array(fields.ranges)
    msg.intensities = _float32_array(fields.intensities)
    return msg


def mount_transform(parent_frame, child_frame, x_m, y_m, yaw_rad, stamp_s):
    """Return a TFMessage with the static base -> laser mounting transform."""
    if TFMessage is None:
        raise RuntimeError('tf2_msgs is not installed')
    tf = TransformStamped()
    tf.header.stamp = time_msg(stamp_s)
    tf.header.frame_id = parent_frame
    tf.child_frame_id = child_frame
    tf.transform.translation.x = float(x_m)
    tf.transform.translation.y = float(y_m)
    tf.transform.rotation.z = math.sin(yaw_rad / 2.0)
    tf.transform.rotation.w = math.cos(yaw_rad / 2.0)
    return TFMessage(transforms=[tf])


def _enum_name(enum_type, value):
    if value is None:
        return 'unknown'
    try:
        return enum_type(value).name
    except ValueError:
        return f'0x{value:X}'


def diagnostics(status, config, stamp_s, hardware_id_fallback='ld_oem'):
    """Return a DiagnosticArray describing a DriverStatus."""
    expected_hz = float(config.motor_hz)
    if status.state != 'streaming':
        level = DiagnosticStatus.ERROR
        message = (f'no link to {config.host}:{config.port} for {status.link_down_s:.0f} s '
                   f'({status.state}): {status.last_error or "not connected yet"}')
    elif status.motor_mode not in (None, MotorMode.OK):
        level, message = DiagnosticStatus.WARN, 'motor not at speed'
    elif status.profile_rate_hz < 0.5 * expected_hz:
        level = DiagnosticStatus.WARN
        message = f'profile rate {status.profile_rate_hz:.1f} Hz, expected {expected_hz:.0f}'
    else:
        level, message = DiagnosticStatus.OK, 'streaming'
    values = {
        'host': f'{config.host}:{config.port}',
        'state': status.state,
        'sensor mode': _enum_name(SensorMode, status.sensor_mode),
        'motor status': _enum_name(MotorMode, status.motor_mode),
        'profile rate (Hz)': f'{status.profile_rate_hz:.2f}',
        'expected rate (Hz)': f'{expected_hz:.0f}',
        'scans published': str(status.scans),
        'dropped telegrams': str(status.dropped_telegrams),
        'unparsable profiles': str(status.bad_profiles),
        'missed profiles': str(status.missed_profiles),
        'unexpected telegrams': str(status.skipped_telegrams),
        'connections': str(status.sessions),
        'link losses': str(status.link_losses),
        'configuration writes': str(status.reconfigurations),
        'scans waiting for clock': str(status.waiting_for_clock),
        'last error': status.last_error,
        'link down (s)': f'{status.link_down_s:.1f}',
    }
    for key, value in sorted(status.identity.items()):
        values[key.replace('_', ' ')] = value
    diag = DiagnosticStatus(
        level=level, name='ld_oem_driver: LD-OEM 1000', message=message,
        hardware_id=status.identity.get('sensor_serial_number') or hardware_id_fallback,
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    msg = DiagnosticArray(status=[diag])
    msg.header.stamp = time_msg(stamp_s)
    return msg

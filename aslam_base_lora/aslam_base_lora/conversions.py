"""Message <-> core conversions for base_driver (Odometry, TF, Path, BaseStatus, diagnostics)."""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Header

try:
    from tf2_msgs.msg import TFMessage
except ImportError:     # no tf2_msgs wheel for pip installs; a full ROS 2 install has it
    TFMessage = None

from aslam_common.ros.conversions import set_yaw, yaw_of
from aslam_lora_protocol import messages as m
from aslam_msgs.msg import BaseStatus


def path_points(path_msg):
    """Return [(x, y), ...] of a nav_msgs/Path (positions only; the base holds its heading)."""
    return [(p.pose.position.x, p.pose.position.y) for p in path_msg.poses]


def transform_points(points, pose):
    """Express points given in frame B in frame A, with pose = B's pose in A (x, y, yaw)."""
    x0, y0, th = pose
    c, s = math.cos(th), math.sin(th)
    return [(x0 + c * x - s * y, y0 + s * x + c * y) for x, y in points]


def _diag(values):
    cov = [0.0] * 36
    for i, v in enumerate(values):
        cov[6 * i + i] = float(v)
    return cov


def odometry_msg(odom, stamp, odom_frame, base_frame, pose_diag, twist_diag):
    """Return nav_msgs/Odometry for a core ODOM telemetry message (twist in base_frame)."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = odom_frame
    msg.child_frame_id = base_frame
    x, y, yaw = odom.pose
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    set_yaw(msg.pose.pose.orientation, yaw)
    msg.pose.covariance = _diag(pose_diag)
    vx, vy, wz = odom.twist
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = vx, vy, wz
    msg.twist.covariance = _diag(twist_diag)
    return msg


def tf_msg(odom, stamp, odom_frame, base_frame):
    """Return a TFMessage with odom -> base_link, or None without tf2_msgs."""
    if TFMessage is None:
        return None
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = odom_frame
    t.child_frame_id = base_frame
    x, y, yaw = odom.pose
    t.transform.translation.x, t.transform.translation.y = x, y
    set_yaw(t.transform.rotation, yaw)
    return TFMessage(transforms=[t])


def find_transform(tf_message, parent, child):
    """Return (x, y, yaw) of child in parent from a TFMessage, or None."""
    for t in tf_message.transforms:
        if t.header.frame_id.lstrip('/') == parent and t.child_frame_id.lstrip('/') == child:
            tr = t.transform
            return tr.translation.x, tr.translation.y, yaw_of(tr.rotation)
    return None


def status_msg(link, now_s, stamp):
    """Return aslam_msgs/BaseStatus from the host link's state."""
    msg = BaseStatus()
    msg.header.stamp = stamp
    msg.link_up = link.link_up
    msg.last_rx_age_s = float(min(link.rx_age_s(now_s), 1e9))
    msg.rssi_dbm = math.nan
    msg.snr_db = math.nan
    band = link.budget.band
    msg.region, msg.sub_band = band.region, band.label
    msg.duty_cycle_limit = band.duty_limit
    budget = link.budget
    msg.airtime_window_s = budget.window_s
    msg.airtime_used_s = budget.used_s(now_s)
    msg.airtime_left_s = budget.left_s(now_s)
    c = link.counters()
    msg.frames_sent, msg.frames_received = c['sent'], c['received']
    msg.frames_lost, msg.frames_rejected = c['lost'], c['rejected']
    msg.frames_retried, msg.frames_deferred = c['retried'], c['deferred']
    odom = link.last_odom
    battery = odom.battery_v if odom is not None else None
    msg.battery_voltage = math.nan if battery is None else battery
    msg.battery_pct = math.nan
    p = link.path
    if p is not None:
        msg.path_state, msg.path_id = p.state, p.path_id
        msg.waypoint_index, msg.waypoint_count = p.waypoint_index, p.waypoint_count
    msg.base_flags = odom.status if odom is not None else 0
    return msg


def diagnostics_msg(link, port, now_s, stamp, name='base_driver: LoRa link', port_error=''):
    """Return a DiagnosticArray summarising link health and budget use.

    port_error: why the serial port is not open (ERROR with that reason), '' when it is.
    """
    st = DiagnosticStatus(name=name, hardware_id=port)
    age = link.rx_age_s(now_s)
    left = link.budget.left_s(now_s)
    if port_error:
        st.level, st.message = DiagnosticStatus.ERROR, port_error
    elif not link.link_up:
        st.level, st.message = DiagnosticStatus.ERROR, 'no telemetry from the base'
    elif left < 0.1 * link.budget.allowed_s:
        st.level, st.message = DiagnosticStatus.WARN, 'airtime budget almost used up'
    elif link.last_odom is not None and link.last_odom.status & m.STATUS_LOW_BATTERY:
        st.level, st.message = DiagnosticStatus.WARN, 'base battery low'
    else:
        st.level, st.message = DiagnosticStatus.OK, 'link up'
    c = link.counters()
    values = {'radio': link.radio.describe(), 'band': link.budget.band.label,
              'last_rx_age_s': f'{age:.2f}', 'airtime_left_s': f'{left:.2f}',
              'loss_estimate': f'{link.loss_estimate:.2f}',
              'telemetry_period_s': f'{link.telemetry_period_s:.2f}',
              **{f'frames_{k}': str(v) for k, v in c.items()},
              'rejected_by_reason': ', '.join(
                  f'{k}={v}' for k, v in link.endpoint.stats.rejected.items() if v) or 'none'}
    odom = link.last_odom
    if odom is not None and odom.wheel_crads is not None:
        values['wheel_speeds_radps'] = ' '.join(f'{w / 100:.2f}' for w in odom.wheel_crads)
    st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    return DiagnosticArray(header=Header(stamp=stamp), status=[st])

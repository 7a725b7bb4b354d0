"""Message ↔ numpy conversions of the slam node (the only module that knows message types)."""

import array
import json
import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped
from nav_msgs.msg import OccupancyGrid
import numpy as np
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

from aslam_common import se2
from aslam_common.ros.conversions import stamp_s
from aslam_slam.core.scan_points import rep117_ranges

DIAG_LEVEL = {'OK': DiagnosticStatus.OK, 'DEGRADED': DiagnosticStatus.WARN,
              'LOST': DiagnosticStatus.ERROR}


def status_text(summary, scan_stamp_s):
    """Return the /slam/status JSON: the localisation state (core/health.py) at a scan."""
    return json.dumps({'stamp': round(scan_stamp_s, 3), **summary}, sort_keys=True)


def diagnostics_msg(summary, stamp, name='slam: localisation'):
    """Return a DiagnosticArray: OK / WARN (DEGRADED) / ERROR (LOST), with the reason."""
    st = DiagnosticStatus(name=name, hardware_id='slam')
    st.level = DIAG_LEVEL[summary['state']]
    reason = f': {summary["reason"]}' if summary['reason'] else ''
    st.message = f'{summary["state"]}{reason} ({summary["since_scans"]} scans)'
    st.values = [KeyValue(key=k, value=str(v)) for k, v in summary.items()]
    return DiagnosticArray(header=Header(stamp=stamp), status=[st])


def time_msg(stamp_s):
    """Convert float seconds to builtin_interfaces/Time."""
    sec = math.floor(stamp_s)
    nanosec = int(round((stamp_s - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return Time(sec=int(sec), nanosec=nanosec)


def scan_arrays(msg):
    """Return (ranges float32, angles float64) of a LaserScan; the counts always agree.

    Ranges outside the message's own [range_min, range_max] get REP 117's special values
    (rep117_ranges), so a driver that publishes finite values below its range_min is read
    as a REP 117 one. A message without limits (range_max <= range_min) is taken as it is.
    """
    ranges = np.frombuffer(msg.ranges, dtype=np.float32) if isinstance(msg.ranges, array.array) \
        else np.asarray(msg.ranges, dtype=np.float32)
    angles = msg.angle_min + msg.angle_increment * np.arange(len(ranges), dtype=float)
    if math.isfinite(msg.range_min) and msg.range_max > msg.range_min >= 0.0:
        ranges = rep117_ranges(ranges, msg.range_min, msg.range_max)
    return ranges, angles


def odometry_sample(msg):
    """Return (stamp_s, (x, y, yaw), (vx, vy, wz)) of a nav_msgs/Odometry."""
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    t = msg.twist.twist
    yaw = se2.quaternion_to_yaw(q.x, q.y, q.z, q.w)
    return (stamp_s(msg.header.stamp), (p.x, p.y, yaw), (t.linear.x, t.linear.y, t.angular.z))


def transform_pose(transform):
    """Return (x, y, yaw) of a geometry_msgs/Transform."""
    q = transform.rotation
    return (transform.translation.x, transform.translation.y,
            se2.quaternion_to_yaw(q.x, q.y, q.z, q.w))


def find_transform(msg, parent, child):
    """Return the (x, y, yaw) of parent→child in a TFMessage, or None."""
    for tf in msg.transforms:
        if tf.header.frame_id.lstrip('/') == parent and tf.child_frame_id.lstrip('/') == child:
            return transform_pose(tf.transform)
    return None


def transform_stamped(parent, child, pose, stamp):
    """Return a TransformStamped parent→child for a planar pose at float stamp."""
    tf = TransformStamped()
    tf.header.stamp = time_msg(stamp)
    tf.header.frame_id = parent
    tf.child_frame_id = child
    tf.transform.translation.x = float(pose[0])
    tf.transform.translation.y = float(pose[1])
    _, _, qz, qw = se2.yaw_to_quaternion(pose[2])
    tf.transform.rotation.z = qz
    tf.transform.rotation.w = qw
    return tf


def tf_message(transforms):
    return TFMessage(transforms=list(transforms))


def pose_with_covariance(frame_id, pose, covariance3, stamp):
    """Return a PoseWithCovarianceStamped; the 3 × 3 (x, y, yaw) covariance fills 6 × 6."""
    msg = PoseWithCovarianceStamped()
    msg.header.stamp = time_msg(stamp)
    msg.header.frame_id = frame_id
    msg.pose.pose.position.x = float(pose[0])
    msg.pose.pose.position.y = float(pose[1])
    _, _, qz, qw = se2.yaw_to_quaternion(pose[2])
    msg.pose.pose.orientation.z = qz
    msg.pose.pose.orientation.w = qw
    cov = np.zeros((6, 6))
    idx = (0, 1, 5)
    c3 = np.asarray(covariance3, dtype=float)
    for a in range(3):
        for b in range(3):
            cov[idx[a], idx[b]] = c3[a, b]
    cov[2, 2] = cov[3, 3] = cov[4, 4] = 1e-6    # z, roll, pitch: fixed (planar robot)
    msg.pose.covariance = cov.ravel().tolist()
    return msg


def occupancy_grid(values, resolution, origin_xy, frame_id, stamp):
    """Return a nav_msgs/OccupancyGrid of int8 (H, W) values, row 0 = lowest y."""
    msg = OccupancyGrid()
    msg.header.stamp = time_msg(stamp)
    msg.header.frame_id = frame_id
    msg.info.map_load_time = msg.header.stamp
    msg.info.resolution = float(resolution)
    msg.info.height, msg.info.width = (int(v) for v in values.shape)
    msg.info.origin.position.x = float(origin_xy[0])
    msg.info.origin.position.y = float(origin_xy[1])
    msg.info.origin.orientation.w = 1.0
    msg.data = array.array('b', np.ascontiguousarray(values, dtype=np.int8).tobytes())
    return msg


def grid_values(msg):
    """Return the (H, W) int8 values of an OccupancyGrid (row 0 = lowest y)."""
    data = np.frombuffer(msg.data, dtype=np.int8) if isinstance(msg.data, array.array) \
        else np.asarray(msg.data, dtype=np.int8)
    return data.reshape(msg.info.height, msg.info.width)

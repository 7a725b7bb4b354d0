"""Message builders for the sim node: sim state (plain values) → ROS messages."""

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import Marker, MarkerArray

try:
    from tf2_msgs.msg import TFMessage
except ImportError:   # no tf2_msgs wheel for pip installs: /tf is then not published
    TFMessage = None

MAP_FRAME = 'map'
GROUND_TRUTH_FRAME = 'sim_ground_truth'
PERSON_HEIGHT_M = 1.7
PERSON_RGBA = (1.0, 0.55, 0.0, 0.9)


def time_msg(t_s):
    """Return builtin_interfaces/Time for t_s seconds (>= 0), nanoseconds exact."""
    ns = int(round(t_s * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def clock_msg(t_s):
    return Clock(clock=time_msg(t_s))


def yaw_quaternion(yaw):
    """Return (x, y, z, w) of a rotation by yaw about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def ground_truth_odometry(t_s, pose, body_velocity):
    """Return nav_msgs/Odometry of the true pose in map (twist in the body frame)."""
    msg = Odometry()
    msg.header.stamp = time_msg(t_s)
    msg.header.frame_id = MAP_FRAME
    msg.child_frame_id = GROUND_TRUTH_FRAME
    x, y, yaw = pose
    msg.pose.pose.position.x = float(x)
    msg.pose.pose.position.y = float(y)
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = yaw_quaternion(yaw)
    vx, vy, wz = body_velocity
    msg.twist.twist.linear.x = float(vx)
    msg.twist.twist.linear.y = float(vy)
    msg.twist.twist.angular.z = float(wz)
    return msg


def ground_truth_tf(t_s, pose):
    """Return a TFMessage with map → sim_ground_truth at the true pose."""
    tf = TransformStamped()
    tf.header.stamp = time_msg(t_s)
    tf.header.frame_id = MAP_FRAME
    tf.child_frame_id = GROUND_TRUTH_FRAME
    x, y, yaw = pose
    tf.transform.translation.x = float(x)
    tf.transform.translation.y = float(y)
    r = tf.transform.rotation
    r.x, r.y, r.z, r.w = yaw_quaternion(yaw)
    return TFMessage(transforms=[tf])


def people_markers(t_s, discs):
    """Return a MarkerArray with one cylinder per person (id = index) in map."""
    out = MarkerArray()
    for i, (x, y, r) in enumerate(discs):
        m = Marker()
        m.header.stamp = time_msg(t_s)
        m.header.frame_id = MAP_FRAME
        m.ns = 'people'
        m.id = i
        m.type = Marker.CYLINDER
        m.action = Marker.ADD
        m.pose.position.x = float(x)
        m.pose.position.y = float(y)
        m.pose.position.z = PERSON_HEIGHT_M / 2.0
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = 2.0 * float(r)
        m.scale.z = PERSON_HEIGHT_M
        m.color.r, m.color.g, m.color.b, m.color.a = PERSON_RGBA
        out.markers.append(m)
    return out

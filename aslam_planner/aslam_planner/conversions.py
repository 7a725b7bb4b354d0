"""Conversions between ROS messages and the planner core's numpy types (no algorithm here)."""

import math

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np

from aslam_common.ros.conversions import grid_from_msg, set_yaw, yaw_of

__all__ = ['grid_from_msg', 'path_to_msg', 'set_yaw', 'yaw_of']


def path_to_msg(xy, frame_id, stamp, final_yaw=None):
    """Return a nav_msgs/Path through points xy (N, 2) [m], each pose facing the next point.

    The last pose faces final_yaw when given, else the direction of the last segment.
    """
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    xy = np.asarray(xy, float).reshape(-1, 2)
    yaw = 0.0
    for i, (x, y) in enumerate(xy):
        if i + 1 < len(xy) and np.hypot(*(xy[i + 1] - xy[i])) > 1e-9:
            yaw = math.atan2(xy[i + 1, 1] - y, xy[i + 1, 0] - x)
        if i == len(xy) - 1 and final_yaw is not None:
            yaw = final_yaw
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        set_yaw(pose.pose.orientation, yaw)
        msg.poses.append(pose)
    return msg

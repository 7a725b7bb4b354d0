"""The explorer's message building: the piece of a planned path that goes to the base.

The poses face the next point, as the planner's paths do (aslam_planner builds its own; its
conversions module is not part of its public API, and aslam_common has no path builder yet).
"""

import math

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np

from aslam_common.ros.conversions import set_yaw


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

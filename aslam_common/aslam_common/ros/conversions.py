"""Message ↔ numpy conversions shared by several nodes (maps, paths, yaw, stamps)."""

import math

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np

from aslam_common.grid import GridGeometry, ternary_grid


def yaw_of(q):
    """Return the yaw [rad] of a geometry_msgs Quaternion (REP 103)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def set_yaw(q, yaw):
    """Write a yaw-only rotation into a geometry_msgs Quaternion."""
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def stamp_s(stamp):
    """Return a builtin_interfaces Time as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def occupancy_from_msg(msg):
    """Return (values int8 (H, W) row 0 = lowest y, GridGeometry, origin yaw [rad]) of a map.

    Raises ValueError for an inconsistent message (size mismatch, bad resolution), which
    callers count and log instead of crashing.
    """
    info = msg.info
    h, w = int(info.height), int(info.width)
    if h <= 0 or w <= 0 or len(msg.data) != h * w:
        raise ValueError(f'map data has {len(msg.data)} cells, expected {w} x {h}')
    if not info.resolution > 0.0:
        raise ValueError(f'map resolution {info.resolution} is not positive')
    data = np.asarray(msg.data, np.int8).reshape(h, w)
    geometry = GridGeometry(float(info.resolution),
                            (float(info.origin.position.x), float(info.origin.position.y)), (h, w))
    return data, geometry, yaw_of(info.origin.orientation)


def grid_from_msg(msg, occupied_thresh=65, free_thresh=25):
    """Return (0 free / 1 occupied / -1 unknown grid (H, W) int8, GridGeometry) of a map."""
    data, geometry, yaw = occupancy_from_msg(msg)
    if abs(yaw) > 1e-6:
        raise ValueError('map origin is rotated; only axis-aligned maps are supported')
    return ternary_grid(data, occupied_thresh, free_thresh), geometry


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

"""Conversions between goal-selection results and ROS messages (no algorithm here)."""

from geometry_msgs.msg import Point
import numpy as np
from visualization_msgs.msg import Marker, MarkerArray

from aslam_common.ros.conversions import grid_from_msg
from aslam_msgs.msg import Frontier, FrontierArray

__all__ = ['grid_from_msg', 'point', 'selection_to_msg', 'selection_markers']


def point(xy):
    """Return a geometry_msgs/Point at (x, y) [m], z = 0."""
    return Point(x=float(xy[0]), y=float(xy[1]), z=0.0)


def selection_to_msg(selection, frame_id, stamp):
    """Return the aslam_msgs/FrontierArray of a GoalSelection."""
    msg = FrontierArray()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.strategy = selection.strategy
    msg.candidate_cells = int(selection.candidate_count)
    msg.selected = -1
    for i, c in enumerate(selection.clusters):
        msg.frontiers.append(Frontier(centroid=point(c.centroid_xy), best_cell=point(c.best_xy),
                                      size=int(c.size), distance_m=float(c.distance_m),
                                      weight=float(c.weight), in_aoi=bool(c.in_aoi),
                                      blacklisted=bool(c.blacklisted)))
        if not selection.go_home and c.label == selection.selected:
            msg.selected = i
    msg.go_home = bool(selection.go_home)
    msg.goal = point(selection.goal_xy)
    msg.compute_time_s = float(selection.compute_time_s)
    return msg


def _marker(frame_id, stamp, ns, marker_id, kind, rgba):
    m = Marker()
    m.header.frame_id = frame_id
    m.header.stamp = stamp
    m.ns, m.id, m.type, m.action = ns, marker_id, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in rgba)
    return m


def selection_markers(selection, frame_id, stamp, blacklist_xy=(), blacklist_radius_m=1.0,
                      max_points=2000):
    """Return a MarkerArray for Foxglove/RViz: DELETEALL, candidates, clusters, the goal.

    Clusters are spheres at their best cell sized by cluster size (green, grey when excluded,
    red when blacklisted); the goal is a large magenta sphere; blacklisted points are red
    cylinders; candidate cells are small points (at most max_points, evenly subsampled).
    """
    out = MarkerArray()
    clear = Marker()
    clear.header.frame_id = frame_id
    clear.header.stamp = stamp
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    xy = np.asarray(selection.candidate_xy).reshape(-1, 2)
    if len(xy):
        cells = _marker(frame_id, stamp, 'candidates', 0, Marker.POINTS, (0.2, 0.6, 1.0, 0.8))
        cells.scale.x = cells.scale.y = 0.05
        step = max(1, int(np.ceil(len(xy) / max_points)))
        cells.points = [point(p) for p in xy[::step]]
        out.markers.append(cells)
    for i, c in enumerate(selection.clusters):
        rgba = (1.0, 0.1, 0.1, 0.8) if c.blacklisted else (
            (0.1, 0.9, 0.2, 0.8) if c.weight > 0 else (0.5, 0.5, 0.5, 0.6))
        m = _marker(frame_id, stamp, 'clusters', i, Marker.SPHERE, rgba)
        m.pose.position = point(c.best_xy)
        m.scale.x = m.scale.y = m.scale.z = float(min(1.5, 0.15 + 0.02 * np.sqrt(c.size)))
        out.markers.append(m)
    goal = _marker(frame_id, stamp, 'goal', 0, Marker.SPHERE, (1.0, 0.0, 1.0, 1.0)
                   if not selection.go_home else (1.0, 0.6, 0.0, 1.0))
    goal.pose.position = point(selection.goal_xy)
    goal.scale.x = goal.scale.y = goal.scale.z = 0.4
    out.markers.append(goal)
    for i, p in enumerate(np.asarray(blacklist_xy, float).reshape(-1, 2)):
        m = _marker(frame_id, stamp, 'blacklist', i, Marker.CYLINDER, (1.0, 0.0, 0.0, 0.25))
        m.pose.position = point(p)
        m.scale.x = m.scale.y = 2.0 * float(blacklist_radius_m)
        m.scale.z = 0.05
        out.markers.append(m)
    return out

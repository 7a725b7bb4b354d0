"""What the explorer checks on each new map and each scan while the base drives (no rclpy).

The explorer node and the batch runner (aslam_eval.batch) both call these: on every /map,
``path_commands`` re-plans (through the core) when the map puts a lethal cell on the path
ahead or the SLAM pose has drifted off it (the base follows the path in odom), and
``frontier_commands`` leaves a goal once the map has seen its frontier; on every /scan,
``scan_commands`` stops the base when a return the map does not explain lies in the corridor
of the path just ahead, and sends a new path once it is clear (core/scan_guard.py).
"""

from aslam_explorer.core.blocked import distance_to_path, first_blocked_point
from aslam_explorer.core.coverage import frontier_seen
from aslam_explorer.core.scan_guard import find_obstruction, scan_points
from aslam_explorer.core.types import Phase


def path_commands(core, follow_xy, grid, now):
    """Return the core's commands for the path being followed on grid (data, res, origin)."""
    c = core.config
    cmds = []
    if c.replan_on_blocked:
        data, resolution, origin = grid
        where = first_blocked_point(follow_xy, core.robot_xy, data, resolution, origin,
                                    c.robot_radius_m + c.inflation_margin_m)
        if where is not None:
            cmds = core.on_path_blocked(now, where)
    if not cmds and c.replan_deviation_m > 0.0:
        cmds = core.on_path_deviation(now, distance_to_path(follow_xy, core.robot_xy))
    return cmds


def frontier_commands(core, goal_frontier, grid, aoi, now):
    """Return the core's commands once grid has seen the goal's frontier cell, else []."""
    if (core.config.seen_stop_m <= 0.0 or goal_frontier is None
            or core.phase != Phase.MOVING or grid is None):
        return []
    data, resolution, origin = grid
    if frontier_seen(data, resolution, origin, goal_frontier, aoi):
        return core.on_frontier_seen(now)
    return []


def scan_commands(core, follow_xy, ranges, angles, grid, now, mount=(0.0, 0.0, 0.0),
                  range_min_m=0.0):
    """Return the core's commands for one scan against the path being followed (or held).

    ranges, angles: the scan (laser frame; inf = no return); mount: the laser's (x, y, yaw)
    on the robot; grid: the latest /map (data, resolution, origin) or None. Returns [] when
    nothing is guarded (no path, scan_guard off) or the robot's heading is not known yet.
    """
    c = core.config
    pose = core.robot_pose
    if follow_xy is None or pose is None or not core.guarding:
        return []
    points = scan_points(ranges, angles, pose, mount, range_min_m)
    found = find_obstruction(follow_xy, pose[:2], points, c.robot_radius_m + c.guard_margin_m,
                             c.guard_lookahead_m, grid, c.guard_explained_m,
                             c.guard_min_returns, core.recent_obstacles, now,
                             c.robot_radius_m + c.guard_near_m)
    if found is None:
        return core.on_path_clear(now)
    return core.on_path_obstructed(now, found.where_xy, found.ahead_m)

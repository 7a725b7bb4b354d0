"""The host-side nodes of a batch run: SLAM, frontier, planner and explorer, without ROS.

Each class holds the core object its node holds and does what the node's callbacks do with
it, in sim time (see aslam_eval/README.md for the mapping):

- ``SlamSide`` (slam_node): odometry samples queue until the next scan; a scan is registered
  with Slam.process_scan; /slam/pose goes out per scan, map->odom on /tf at
  transform_publish_period_s (post-dated by transform_timeout_s), /map when it changed at
  map_publish_period_s, and at once for the first map and the view from a stop.
- ``FrontierSide`` (frontier_node) and ``PlannerSide`` (planner_node): the latest /map as a
  ternary grid; GoalSelector.select / PathPlanner.plan answer the requests.
- ``ExplorerSide`` (aslam_explorer/node.py): feeds the Explorer its sensors and executes the
  commands it returns; service answers arrive one physics step later (asynchronous calls).
"""

import math

import numpy as np

from aslam_common import map_io, se2
from aslam_common.grid import GridGeometry, ternary_grid
from aslam_explorer.core.blocked import distance_along_path
from aslam_explorer.core.coverage import map_coverage
from aslam_explorer.core.explorer import Explorer
from aslam_explorer.core.frames import MapOdomEstimator, truncate_polyline
from aslam_explorer.core.types import FollowCode, Phase, RelocaliseMove
from aslam_explorer.core.watch import frontier_commands, path_commands, scan_commands
from aslam_frontier.core.goal_selection import GoalSelector
from aslam_frontier.core.reachability import FreeSpace
from aslam_frontier.core.strategies import STRATEGIES
from aslam_planner.core.path_planner import PathPlanner
from aslam_slam.core.occupancy_grid import OccupancyGrid
from aslam_slam.core.rest import RestDetector
from aslam_slam.core.scan_points import scan_to_rays
from aslam_slam.core.slam import Slam
from aslam_slam.publication import MapPublication, tf_stamp


class MapMsg:
    """A published /map: int8 values (H, W) row 0 = lowest y, resolution, origin, stamp."""

    __slots__ = ('data', 'resolution', 'origin_xy', 'stamp')

    def __init__(self, data, resolution, origin_xy, stamp):
        self.data, self.resolution, self.origin_xy, self.stamp = data, resolution, origin_xy, stamp

    def ternary(self, occupied_thresh, free_thresh):
        geometry = GridGeometry(float(self.resolution), tuple(map(float, self.origin_xy)),
                                self.data.shape)
        return ternary_grid(self.data, occupied_thresh, free_thresh), geometry


class SlamSide:
    """slam_node's work on its Slam (see the module docstring)."""

    def __init__(self, core_config, node_cfg):
        self.slam = Slam(core_config)
        self.cfg = node_cfg
        self.odom_inbox = []
        self.last_scan_stamp = None
        self.map_to_odom = None           # (pose, scan stamp)
        self.maps = MapPublication()
        self.last_tf_stamp = 0.0
        self.bad_scans = 0

    def add_odometry(self, stamp, pose, twist):
        self.odom_inbox.append((stamp, pose, twist))

    def process_scan(self, stamp, ranges, angles):
        """Register a scan; return (ScanResult or None, publish the map now)."""
        if self.last_scan_stamp is not None and stamp <= self.last_scan_stamp:
            return None, False
        for sample in self.odom_inbox:
            self.slam.add_odometry(*sample)
        self.odom_inbox.clear()
        result = self.slam.process_scan(stamp, ranges, angles, (0.0, 0.0, 0.0))
        self.last_scan_stamp = stamp
        if result is None:
            self.bad_scans += 1
            return None, False
        if result.map_to_odom is not None:
            self.map_to_odom = (result.map_to_odom, stamp)
        return result, self.maps.on_scan(result)

    def _grid(self):
        return self.slam.grid() if self.slam.keyframes else None

    @property
    def keyframes(self):
        return self.slam.keyframes

    def tf(self, now):
        """Return (stamp, map->odom) as the /tf timer publishes it, or None."""
        if self.map_to_odom is None:
            return None
        pose, scan_stamp = self.map_to_odom
        self.last_tf_stamp = tf_stamp(now, scan_stamp, self.cfg.transform_timeout_s,
                                      self.last_tf_stamp)
        return self.last_tf_stamp, pose

    def publish_map(self, now):
        """Return the MapMsg if the map changed since the last one, else None."""
        style = (self.cfg.occupied_thresh, self.cfg.free_thresh, self.cfg.map_trinary)
        if not self.maps.due(self.keyframes, style):
            return None
        version, grid = self.maps.version, self._grid()
        values = grid.to_ros_values(*style)
        self.maps.published(version, style)
        stamp = self.last_scan_stamp or now
        return MapMsg(np.asarray(values, np.int8).reshape(grid.height, grid.width),
                      grid.resolution, tuple(grid.origin_xy), stamp)

    def save_map(self, prefix, occupied_thresh, free_thresh):
        """Answer save_map: return (success, yaml path, message)."""
        grid = self._grid()
        if grid is None:
            return False, '', 'no map yet (no scan integrated)'
        values = grid.to_ros_values(trinary=False)
        try:
            path = map_io.save_map(prefix, values, grid.resolution, grid.origin_xy,
                                   float(occupied_thresh) or 0.65, float(free_thresh) or 0.25)
        except (OSError, ValueError) as exc:
            return False, '', f'save failed: {exc}'
        return True, path, f'saved {grid.width}x{grid.height} map to {path}'


class _TruthResult:
    """What TruthSlamSide.process_scan returns (the ScanResult fields the wiring reads)."""

    def __init__(self, pose, map_to_odom, keyframe, rest_keyframe):
        self.pose, self.map_to_odom = pose, map_to_odom
        self.keyframe, self.rest_keyframe, self.loop_closures = keyframe, rest_keyframe, 0


class TruthSlamSide(SlamSide):
    """The ground-truth pose option: the simulator's pose in place of SLAM's registration.

    Scans go into the SLAM core's own OccupancyGrid (same GridConfig, range limits and
    no-return clearing) at the true laser pose, on the SLAM's keyframe rule (after
    map_update_distance_m / map_update_angle_rad of travel, and once where the robot comes
    to rest); map->odom is the true pose composed with the inverse of the base's odometry.
    """

    def __init__(self, core_config, node_cfg, truth):
        super().__init__(core_config, node_cfg)
        self.core = core_config
        self.truth = truth                   # () -> (true pose, base odometry pose)
        self.grid_ = OccupancyGrid(core_config.grid)
        self.integrated = 0
        self.last_kf = self.last_pose = None
        self.rest = RestDetector(core_config.rest)

    def process_scan(self, stamp, ranges, angles):
        if self.last_scan_stamp is not None and stamp <= self.last_scan_stamp:
            return None, False
        self.odom_inbox.clear()
        self.last_scan_stamp = stamp
        pose, odom = self.truth()
        c = self.core
        rays = scan_to_rays(ranges, angles, c.range_min_m, c.range_max_m, (0.0, 0.0, 0.0),
                            c.no_return_clear_m)
        if len(rays.hit_points) < 5:
            self.bad_scans += 1
            return None, False
        keyframe, rest = self.last_kf is None, False
        if not keyframe:
            d = se2.relative(self.last_kf, pose)
            keyframe = (math.hypot(d[0], d[1]) >= c.map_update_distance_m
                        or abs(d[2]) >= c.map_update_angle_rad)
            rest = self.rest.update(se2.relative(self.last_pose, pose), d) and not keyframe
            keyframe = keyframe or rest
        self.last_pose = pose
        if keyframe:
            self.last_kf = pose
            self.grid_.integrate(se2.transform_points(pose, np.asarray([rays.origin_xy]))[0],
                                 se2.transform_points(pose, rays.end_xy), rays.hit)
            self.integrated += 1
        map_to_odom = se2.compose(pose, se2.inverse(odom))
        self.map_to_odom = (map_to_odom, stamp)
        result = _TruthResult(pose, map_to_odom, keyframe, rest)
        return result, self.maps.on_scan(result)

    def _grid(self):
        return self.grid_ if self.integrated else None

    @property
    def keyframes(self):
        return self.integrated


class FrontierSide:
    """frontier_node: GoalSelector on the latest map, reachability by its own PathPlanner."""

    def __init__(self, selection, node_cfg):
        self.node = node_cfg
        self.config = node_cfg.selection(selection)
        self.selector = GoalSelector(self.config)
        self.planner = PathPlanner(node_cfg.planner())
        self.grid = self.geometry = self.free_space = None

    def on_map(self, msg):
        self.grid, self.geometry = msg.ternary(self.node.occupied_thresh, self.node.free_thresh)
        self.free_space = None
        self.planner.set_map(self.grid, self.geometry)

    def select(self, cmd, now):
        """Answer a SelectGoal command: (success, go_home, goal, weight, message, frontier)."""
        strategy = cmd.strategy or self.config.strategy
        if strategy not in STRATEGIES:
            return False, False, (0.0, 0.0), 0.0, f'unknown strategy {strategy!r}', None
        if self.grid is None:
            return False, False, (0.0, 0.0), 0.0, 'no map received yet', None
        aoi = tuple(cmd.aoi) if cmd.aoi is not None else self.node.aoi
        if cmd.clear_blacklist:
            self.selector.clear_blacklist()
        for failed in cmd.failed_goals:
            self.selector.report_failed(tuple(failed), now)
        robot = tuple(cmd.robot_xy)
        if self.free_space is None:
            costmap, _ = self.planner.costmap('lethal')
            self.free_space = FreeSpace.from_costmap(costmap, self.grid,
                                                     self.config.unknown_clearance_m)
        reachable = None
        if self.node.check_reachability:
            def reachable(goal_xy):
                return self.planner.reachable(goal_xy, robot)
        r = self.selector.select(self.grid, self.geometry.resolution, self.geometry.origin_xy,
                                 robot, tuple(cmd.home_xy), aoi, now, strategy,
                                 free_space=self.free_space, reachable=reachable)
        frontier = None
        if not r.go_home:
            for c in r.clusters:
                if c.label == r.selected:
                    frontier = tuple(c.best_xy)
        return True, r.go_home, tuple(r.goal_xy), float(r.weight), r.message, frontier


class PlannerSide:
    """planner_node: PathPlanner on the latest map."""

    def __init__(self, planner_cfg, node_cfg):
        self.node = node_cfg
        self.planner = PathPlanner(planner_cfg)

    def on_map(self, msg):
        self.planner.set_map(*msg.ternary(self.node.occupied_thresh, self.node.free_thresh))

    def plan(self, cmd):
        """Answer a PlanPath command: (success, path (N, 2) map frame, length, message)."""
        r = self.planner.plan(tuple(cmd.start_xy), tuple(cmd.goal_xy), cmd.tolerance_m, None,
                              cmd.escape)
        return r.success, (np.asarray(r.xy, float) if r.success else None), \
            (r.length_m if r.success else 0.0), r.message


class ExplorerSide:
    """aslam_explorer/node.py's wiring around an Explorer (see the module docstring)."""

    def __init__(self, config, node_cfg, frontier, planner, slam, base, later):
        self.core = Explorer(config)
        self.p = node_cfg
        self.frontier, self.planner, self.slam, self.base = frontier, planner, slam, base
        self.later = later                    # later(fn): call fn() at the next physics step
        self.grid = None
        self.coverage = map_coverage(np.zeros((0, 0), np.int8), 1.0, (0.0, 0.0), None)
        self.scans_integrated = 0
        self.map_to_odom = None
        self.frames = MapOdomEstimator()
        self.pose_stamp = -math.inf
        self.follow = None                    # [request_id, base goal]
        self.follow_xy = None
        self.last_scan = None          # (ranges, angles): a new path is checked against it
        self.last_path_check = -math.inf
        self.goal_frontier = None
        self.finished = None
        self.dispatched = []                  # GoalDispatched commands
        self.on_select = None                 # recorder hook: (goal_xy, weight, go_home)

    # ---- sensors ------------------------------------------------------------------------------
    def on_map(self, msg, now):
        self.grid = (msg.data, msg.resolution, msg.origin_xy)
        self.update_coverage()
        self.core.on_map(now)
        self.check_path(now)
        self.check_frontier_seen(now)

    def check_path(self, now):
        c = self.core.config
        if (self.follow is None or self.follow_xy is None
                or now - self.last_path_check < c.replan_check_period_s):
            return
        self.last_path_check = now
        if self.grid is None:
            return
        self.run(path_commands(self.core, self.follow_xy, self.grid, now), now)

    def check_frontier_seen(self, now):
        self.run(frontier_commands(self.core, self.goal_frontier, self.grid,
                                   self.current_aoi(), now), now)

    def update_coverage(self):
        if self.grid is not None:
            self.coverage = map_coverage(*self.grid, self.current_aoi())

    def current_aoi(self):
        return self.core.aoi if self.core.phase != Phase.IDLE else self.p.area

    def on_scan(self, now, ranges, angles):
        """Feed /scan to the watchdog and the scan guard on the path ahead (scan_commands)."""
        self.core.on_scan(now)
        self.last_scan = (ranges, angles)
        self.run(scan_commands(self.core, self.follow_xy, ranges, angles, self.grid, now,
                               self.p.laser_mount), now)

    def on_odom(self, stamp, pose, now):
        self.core.on_odom(now, pose[:2])
        self.frames.add_odom(stamp, pose)
        if self.map_to_odom is not None and stamp >= self.pose_stamp:
            mx, my, myaw = self.map_to_odom
            c, s = math.cos(myaw), math.sin(myaw)
            self.pose_stamp = stamp
            self.core.on_pose(now, (mx + c * pose[0] - s * pose[1],
                                    my + s * pose[0] + c * pose[1]), myaw + pose[2])

    def on_tf(self, stamp, map_to_odom):
        self.map_to_odom = tuple(map_to_odom)
        self.frames.set_map_to_odom(stamp, self.map_to_odom)

    def on_slam_pose(self, stamp, pose, now):
        if self.map_to_odom is None:
            self.frames.add_slam_pose(stamp, pose)
        if stamp >= self.pose_stamp:
            self.pose_stamp = stamp
            self.core.on_pose(now, pose[:2], pose[2])

    def on_slam_status(self, now, result):
        """As the node's /slam/status: the SLAM's localisation state (none for truth poses)."""
        state = getattr(result, 'state', None)
        if state is not None:
            self.core.on_slam_status(now, state, ', '.join(result.reasons))

    # ---- the clock and the action ------------------------------------------------------------
    def start(self, now, aoi, max_iterations, strategy, save_map_path):
        self.run(self.core.start(now, aoi, max_iterations, strategy, save_map_path), now)
        self.update_coverage()

    def tick(self, now):
        if self.follow is not None and self.follow_xy is not None:
            self.core.on_path_progress(now, distance_along_path(self.follow_xy,
                                                                self.core.robot_xy))
        self.run(self.core.tick(now), now)

    # ---- commands -----------------------------------------------------------------------------
    def run(self, cmds, now):
        for cmd in cmds:
            getattr(self, 'do_' + type(cmd).__name__)(cmd, now)

    def _answer(self, fn):
        self.later(fn)

    def do_SelectGoal(self, cmd, now):  # noqa: N802 (named after the command type)
        ok, home, goal, weight, message, frontier = self.frontier.select(cmd, now)

        def answer(t):
            self.goal_frontier = frontier if ok and not home else None
            if ok and self.on_select is not None:
                self.on_select(goal, weight, home)
            self.run(self.core.on_goal_selected(t, cmd.request_id, ok, home, goal, weight,
                                                message), t)
        self._answer(answer)

    def do_PlanPath(self, cmd, now):  # noqa: N802
        ok, path, length, message = self.planner.plan(cmd)
        self._answer(lambda t: self.run(self.core.on_path_planned(
            t, cmd.request_id, ok, path, length, message), t))

    def do_SaveMap(self, cmd, now):  # noqa: N802
        ok, path, message = self.slam.save_map(cmd.path, *self.p.save_thresholds)
        self._answer(lambda t: self.run(self.core.on_map_saved(
            t, cmd.request_id, ok, path, message), t))

    def do_FollowPath(self, cmd, now):  # noqa: N802
        rid = cmd.request_id
        # the core's own move while re-localising: its points (the LoRa path has no heading)
        path = cmd.path.points_xy if isinstance(cmd.path, RelocaliseMove) else cmd.path
        xy = np.asarray(path, float).reshape(-1, 2)
        self.follow_xy = truncate_polyline(xy, cmd.max_length_m) if len(xy) else None
        cut = truncate_polyline(xy, cmd.max_length_m)
        frame_is_map = True
        if self.p.path_frame == 'odom':
            moved = self.frames.map_to_odom_points(cut)
            if moved is not None:
                cut, frame_is_map = moved, False
        self.follow = [rid, None]
        if self.last_scan is not None:     # never send a path the last scan obstructs
            held = scan_commands(self.core, self.follow_xy, *self.last_scan, self.grid, now,
                                 self.p.laser_mount)
            if held:
                self.run(held, now)
                return

        def on_result(code, message):
            if self.follow is not None and self.follow[0] == rid:
                self.follow = None
            self._answer(lambda t: self.run(self.core.on_follow_result(
                t, rid, FollowCode(code), message), t))

        def on_feedback(t, following):
            self.core.on_follow_feedback(t, rid, following)
        try:
            goal = self.base.start_path(cut, frame_is_map, self.p.max_speed_mps, now, on_result,
                                        on_feedback)
        except ValueError as exc:
            self.follow, why = None, str(exc)
            self._answer(lambda t: self.run(self.core.on_follow_result(
                t, rid, FollowCode.REJECTED, why), t))
            return
        self.follow[1] = goal

    def do_CancelFollow(self, _cmd, now):  # noqa: N802
        if self.follow is not None and self.follow[1] is not None:
            self.base.cancel(self.follow[1])
        self.follow = None

    def do_GoalDispatched(self, cmd, now):  # noqa: N802
        self.dispatched.append(cmd)

    def do_Finished(self, cmd, now):  # noqa: N802
        self.finished = cmd

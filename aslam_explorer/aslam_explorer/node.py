"""Node `explorer`: the exploration loop (aslam_msgs/Explore action `explore`).

Thin ROS wiring around aslam_explorer.core.explorer.Explorer: it converts messages, calls
frontier/select_goal, planner/plan_path, the base's follow_path action and slam/save_map as
the core asks, and publishes exploration/status and goal_pose. Everything runs in one
single-threaded executor (service and action answers arrive as future callbacks), so the core
needs no locks. Coverage is computed from /map alone (known share of the AOI cells).

Parameters (config.py): the loop's runtime ones (strategy, max_iterations, return_home,
startup_timeout_s, silence_limit_s) go to Explorer.reconfigure, max_speed_mps to the next
FollowPath goal; every other one is read-only.
"""

import json
import math
import time

from geometry_msgs.msg import Point, PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
import rclpy
from rclpy.action import ActionClient, ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String, UInt32

try:
    from tf2_msgs.msg import TFMessage
except ImportError:     # no tf2_msgs wheel on pip installs: the pose then comes from slam/pose
    TFMessage = None

from aslam_common.ros.conversions import path_to_msg, yaw_of
from aslam_common.ros.params import NodeParameters
from aslam_common.ros.qos import MAP_QOS, SENSOR_QOS, TF_QOS, TF_STATIC_QOS
from aslam_common.ros.runner import StopSignals, main_for
from aslam_explorer.config import ExplorerConfig, ExplorerNodeConfig
from aslam_explorer.core.blocked import distance_along_path
from aslam_explorer.core.coverage import map_coverage
from aslam_explorer.core.explorer import Explorer
from aslam_explorer.core.frames import MapOdomEstimator, truncate_polyline
from aslam_explorer.core.types import (
    CancelFollow,
    Finished,
    FollowCode,
    FollowPath,
    GoalDispatched,
    Phase,
    PlanPath,
    RelocaliseMove,
    SaveMap,
    SelectGoal,
    State,
)
from aslam_explorer.core.watch import frontier_commands, path_commands, scan_commands
from aslam_msgs.action import Explore
from aslam_msgs.action import FollowPath as FollowPathAction
from aslam_msgs.msg import BaseStatus, ExplorationStatus
from aslam_msgs.srv import PlanPath as PlanPathSrv
from aslam_msgs.srv import SaveMap as SaveMapSrv
from aslam_msgs.srv import SelectGoal as SelectGoalSrv

RESULT_CODES = {State.DONE: 'succeed', State.ABORTED: 'canceled', State.FAILED: 'abort'}


def pose_stamped(xy, frame_id, stamp):
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.pose.position.x, msg.pose.position.y = float(xy[0]), float(xy[1])
    msg.pose.orientation.w = 1.0
    return msg


class ExplorerNode(Node):
    """Explore action server driving the frontier, planner, base and SLAM nodes."""

    def __init__(self):
        super().__init__('explorer')
        self.params = NodeParameters(self, ExplorerConfig, ExplorerNodeConfig,
                                     on_change=self.on_params)   # ParameterError if bad
        self.p = self.params[ExplorerNodeConfig]        # read-only but for max_speed_mps
        self.core = Explorer(self.params[ExplorerConfig])
        self.grid = None                                # (data int8 (H, W), resolution, origin)
        self.coverage = map_coverage(np.zeros((0, 0), np.int8), 1.0, (0.0, 0.0), None)
        self.scans_integrated = 0
        self.map_to_odom = None                         # (x, y, yaw) from /tf
        self.map_to_odom_at = -math.inf                 # ROS time it last came
        self.frames = MapOdomEstimator()                # map→odom from slam/pose + /odom
        self.pose_stamp_ns = -1
        self.goal_handle = None
        self.finished_future = None
        self.follow = None                              # [request_id, ClientGoalHandle | None]
        self.follow_xy = None                           # map-frame points sent to the base
        self.last_path_check = -math.inf
        self.goal_frontier = None                       # candidate cell the goal was chosen for
        self.mounts = {}                                # laser frame → (x, y, yaw) on base
        self.last_scan = None                           # (ranges, angles, mount) guarded last
        self.clock_watch = (None, time.monotonic())
        self.waiting_calls = []                         # calls to a service not up (yet)
        self.last_result = None

        self.select_client = self.create_client(SelectGoalSrv, 'frontier/select_goal')
        self.plan_client = self.create_client(PlanPathSrv, 'planner/plan_path')
        self.save_client = self.create_client(SaveMapSrv, 'slam/save_map')
        self.follow_client = ActionClient(self, FollowPathAction, 'follow_path')
        self.status_pub = self.create_publisher(ExplorationStatus, 'exploration/status', 10)
        self.goal_pub = self.create_publisher(PoseStamped, 'goal_pose', 10)
        self.create_subscription(OccupancyGrid, 'map', self.on_map, MAP_QOS)
        self.create_subscription(LaserScan, 'scan', self.on_scan, SENSOR_QOS)
        self.create_subscription(Odometry, 'odom', self.on_odom, 10)
        if TFMessage is not None:
            self.create_subscription(TFMessage, '/tf', self.on_tf, TF_QOS)
            self.create_subscription(TFMessage, '/tf_static', self.on_tf_static, TF_STATIC_QOS)
        self.create_subscription(PoseWithCovarianceStamped, 'slam/pose', self.on_slam_pose, 10)
        self.create_subscription(UInt32, 'slam/scans_integrated', self.on_scans_integrated, 10)
        self.create_subscription(BaseStatus, 'base/status', self.on_base_status, 10)
        self.create_subscription(String, 'slam/status', self.on_slam_status, MAP_QOS)
        self.server = ActionServer(self, Explore, 'explore', execute_callback=self.execute,
                                   goal_callback=self.on_goal_request,
                                   cancel_callback=lambda _: CancelResponse.ACCEPT)
        # a steady (wall) timer keeps timeouts alive even if the simulated clock stalls
        self.create_timer(self.p.tick_period_s, self.on_tick,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'explorer ready: strategy {self.core.config.strategy}, max_iterations '
            f'{self.core.config.max_iterations}, aoi {self.p.area or "whole map"}')
        if self.p.autostart:
            self.run(self.core.start(self.now(), self.p.area, 0, '', self.p.save_map_path))

    def on_params(self, configs, names):
        """Apply parameters set at runtime (the runtime ones; rclpy refuses the others)."""
        self.p = configs[ExplorerNodeConfig]
        self.run(self.core.reconfigure(self.now(), configs[ExplorerConfig], names))
        if self.core.running and ('strategy' in names or 'max_iterations' in names):
            self.get_logger().info(f'running exploration now: strategy {self.core.strategy}, '
                                   f'max_iterations {self.core.max_iterations}')

    def now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    # ---- sensor inputs ------------------------------------------------------------------------

    def on_map(self, msg):
        info = msg.info
        data = np.asarray(msg.data, dtype=np.int8).reshape(info.height, info.width)
        self.grid = (data, info.resolution, (info.origin.position.x, info.origin.position.y))
        self.update_coverage()
        self.core.on_map(self.now())
        self.check_path(self.now())
        self.check_frontier_seen(self.now())

    def check_path(self, now):
        """Re-plan (through the core) when the new map puts a lethal cell on the path ahead.

        Or when the SLAM pose has drifted off the path (the base follows it in odom).
        """
        c = self.core.config
        if (self.follow is None or self.follow_xy is None
                or now - self.last_path_check < c.replan_check_period_s):
            return
        self.last_path_check = now
        if self.grid is None:
            return
        cmds = path_commands(self.core, self.follow_xy, self.grid, now)
        if cmds:
            self.get_logger().info(self.core.message)
        self.run(cmds)

    def check_frontier_seen(self, now):
        """Leave a near goal (through the core) once the new map has seen its frontier."""
        cmds = frontier_commands(self.core, self.goal_frontier, self.grid, self.current_aoi(),
                                 now)
        if cmds:
            self.get_logger().info(self.core.message)
        self.run(cmds)

    def update_coverage(self):
        if self.grid is not None:
            data, resolution, origin = self.grid
            self.coverage = map_coverage(data, resolution, origin, self.current_aoi())

    def on_scan(self, msg):
        """Feed the watchdog, and the scan guard on the path ahead (watch.scan_commands)."""
        now = self.now()
        self.core.on_scan(now)
        ranges = np.asarray(msg.ranges, dtype=float)
        angles = msg.angle_min + msg.angle_increment * np.arange(len(ranges))
        if msg.range_max > msg.range_min:
            ranges[~((ranges >= msg.range_min) & (ranges <= msg.range_max))] = np.inf
        mount = self.mounts.get(msg.header.frame_id.strip('/'), self.p.laser_mount)
        self.last_scan = (ranges, angles, mount)     # a new path is checked against it too
        if not self.core.guarding or self.follow_xy is None:
            return
        cmds = scan_commands(self.core, self.follow_xy, ranges, angles, self.grid, now, mount)
        if cmds:
            self.get_logger().info(self.core.message)
        self.run(cmds)

    def on_tf_static(self, msg):
        """Record base_frame → laser mounts (the scan guard puts returns in the map with them)."""
        for t in msg.transforms:
            if t.header.frame_id.strip('/') == self.p.base_frame:
                tr = t.transform.translation
                self.mounts[t.child_frame_id.strip('/')] = (tr.x, tr.y,
                                                            yaw_of(t.transform.rotation))

    def on_odom(self, msg):
        p = msg.pose.pose.position
        now = self.now()
        self.core.on_odom(now, (p.x, p.y))
        stamp_ns = rclpy.time.Time.from_msg(msg.header.stamp).nanoseconds
        self.frames.add_odom(stamp_ns * 1e-9, (p.x, p.y, yaw_of(msg.pose.pose.orientation)))
        if self.map_to_odom is not None and stamp_ns >= self.pose_stamp_ns and self.fresh_tf(now):
            mx, my, myaw = self.map_to_odom
            c, s = math.cos(myaw), math.sin(myaw)
            self.pose_stamp_ns = stamp_ns
            self.core.on_pose(now, (mx + c * p.x - s * p.y, my + s * p.x + c * p.y),
                              myaw + yaw_of(msg.pose.pose.orientation))

    def fresh_tf(self, now):
        """Return True unless the last map→odom is older than its silence limit.

        A stale correction (SLAM frozen) combined with fresh /odom would look like a fresh
        pose: the pose is then not updated, and the watchdog pauses the loop.
        """
        limit_s = self.core.config.map_to_odom_silence_s
        return limit_s <= 0.0 or now - self.map_to_odom_at <= limit_s

    def on_tf(self, msg):
        for t in msg.transforms:
            if t.header.frame_id == self.p.map_frame and t.child_frame_id == self.p.odom_frame:
                tr = t.transform.translation
                self.map_to_odom = (tr.x, tr.y, yaw_of(t.transform.rotation))
                self.map_to_odom_at = self.now()
                self.core.on_map_to_odom(self.map_to_odom_at)
                stamp_s = rclpy.time.Time.from_msg(t.header.stamp).nanoseconds * 1e-9
                self.frames.set_map_to_odom(stamp_s, self.map_to_odom)

    def on_slam_pose(self, msg):
        stamp_ns = rclpy.time.Time.from_msg(msg.header.stamp).nanoseconds
        p = msg.pose.pose.position
        if self.map_to_odom is None:        # no /tf: estimate map→odom from the two poses
            self.frames.add_slam_pose(stamp_ns * 1e-9,
                                      (p.x, p.y, yaw_of(msg.pose.pose.orientation)))
        if stamp_ns >= self.pose_stamp_ns:
            self.pose_stamp_ns = stamp_ns
            self.core.on_pose(self.now(), (p.x, p.y), yaw_of(msg.pose.pose.orientation))

    def on_slam_status(self, msg):
        """Take the SLAM's localisation state (JSON on /slam/status, aslam_slam)."""
        try:
            status = json.loads(msg.data)
            state, reason = str(status['state']), str(status.get('reason', ''))
        except (ValueError, KeyError, TypeError):
            self.get_logger().warning(f'ignoring a bad /slam/status: {msg.data[:80]!r}')
            return
        self.core.on_slam_status(self.now(), state, reason)

    def on_scans_integrated(self, msg):
        self.scans_integrated = msg.data

    def on_base_status(self, _msg):
        self.core.on_base_status(self.now())

    # ---- the Explore action -------------------------------------------------------------------

    def on_goal_request(self, _goal):
        if self.core.active:
            self.get_logger().warning('explore goal rejected: an exploration is running')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def execute(self, goal_handle):
        g = goal_handle.request
        aoi = (g.aoi_x_min, g.aoi_x_max, g.aoi_y_min, g.aoi_y_max) if g.use_aoi else self.p.area
        self.goal_handle = goal_handle
        self.finished_future = Future()
        self.get_logger().info(f'exploring: aoi {aoi or "whole map"}, strategy '
                               f'{g.strategy or self.core.config.strategy}, max_iterations '
                               f'{g.max_iterations or self.core.config.max_iterations}')
        self.run(self.core.start(self.now(), aoi, g.max_iterations, g.strategy,
                                 g.save_map_path))
        self.update_coverage()
        finished = await self.finished_future
        self.goal_handle = None
        getattr(goal_handle, RESULT_CODES[finished.state])()
        return self.result_msg(finished)

    def result_msg(self, finished):
        r = Explore.Result()
        r.status, r.message = int(finished.state), finished.message
        r.coverage_pct = float(self.coverage.pct)
        r.iterations = self.core.progress.iteration
        r.distance_m = float(self.core.progress.distance_m)
        r.scans_integrated = int(self.scans_integrated)
        r.map_yaml_path = finished.map_yaml_path
        return r

    def current_aoi(self):
        return self.core.aoi if self.core.phase != Phase.IDLE else self.p.area

    # ---- the clock ----------------------------------------------------------------------------

    def on_tick(self):
        now = self.now()
        if self.goal_handle is not None and self.goal_handle.is_cancel_requested:
            self.run(self.core.cancel(now))
        self.check_clock(now)
        if self.follow is not None and self.follow_xy is not None:   # progress on detours
            self.core.on_path_progress(now, distance_along_path(self.follow_xy,
                                                                self.core.robot_xy))
        self.send_waiting_calls()
        self.run(self.core.tick(now))
        self.publish_status(now)

    def check_clock(self, now):
        """Fail the run when ROS time stops advancing (simulator gone) for too long."""
        last, since = self.clock_watch
        if last != now:
            self.clock_watch = (now, time.monotonic())
        elif self.core.active and time.monotonic() - since > self.p.clock_stall_timeout_s:
            self.run(self.core.fail(now, f'ROS time stalled for {self.p.clock_stall_timeout_s:g} '
                                         's of wall time (is /clock published?)'))

    def publish_status(self, now):
        core, prog, cov = self.core, self.core.progress, self.coverage
        msg = ExplorationStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.p.map_frame
        state = core.phase.state
        msg.state, msg.state_name, msg.message = int(state), state.name, core.message
        msg.strategy = core.strategy
        msg.iteration = prog.iteration
        msg.max_iterations = core.max_iterations
        msg.coverage_pct, msg.aoi_cells = cov.pct, cov.aoi_cells
        msg.unknown_cells = cov.unknown_cells
        msg.distance_m = float(prog.distance_m)
        msg.scans_integrated = int(self.scans_integrated)
        msg.goal = Point(x=float(prog.goal_xy[0]), y=float(prog.goal_xy[1]))
        msg.goals_blacklisted, msg.goals_failed = prog.goals_blacklisted, prog.goals_failed
        self.status_pub.publish(msg)
        if self.goal_handle is not None and core.active:
            fb = Explore.Feedback(iteration=msg.iteration, state=msg.state,
                                  state_name=msg.state_name, coverage_pct=msg.coverage_pct,
                                  distance_m=msg.distance_m, goal=msg.goal)
            self.goal_handle.publish_feedback(fb)

    # ---- commands from the core ---------------------------------------------------------------

    def run(self, cmds):
        for cmd in cmds:
            getattr(self, 'do_' + type(cmd).__name__)(cmd)

    def do_SelectGoal(self, cmd: SelectGoal):  # noqa: N802 (named after the command type)
        req = SelectGoalSrv.Request(robot=Point(x=cmd.robot_xy[0], y=cmd.robot_xy[1]),
                                    home=Point(x=cmd.home_xy[0], y=cmd.home_xy[1]),
                                    strategy=cmd.strategy, clear_blacklist=cmd.clear_blacklist)
        if cmd.aoi is not None:
            req.use_aoi = True
            req.aoi_x_min, req.aoi_x_max, req.aoi_y_min, req.aoi_y_max = map(float, cmd.aoi)
        req.failed_goals = [Point(x=float(x), y=float(y)) for x, y in cmd.failed_goals]
        if cmd.failed_goals:        # why a goal was given up: one line, like each iteration
            self.get_logger().info(self.core.message)

        def done(res):
            f = res.frontiers
            self.goal_frontier = ((f.frontiers[f.selected].best_cell.x,
                                   f.frontiers[f.selected].best_cell.y)
                                  if res.success and not res.go_home
                                  and 0 <= f.selected < len(f.frontiers) else None)
            self.run(self.core.on_goal_selected(self.now(), cmd.request_id, res.success,
                                                res.go_home, (res.goal.x, res.goal.y),
                                                res.weight, res.message))
        self.call(self.select_client, req, cmd.request_id, done)

    def do_PlanPath(self, cmd: PlanPath):  # noqa: N802
        stamp = self.get_clock().now().to_msg()
        req = PlanPathSrv.Request(start=pose_stamped(cmd.start_xy, self.p.map_frame, stamp),
                                  goal=pose_stamped(cmd.goal_xy, self.p.map_frame, stamp),
                                  goal_tolerance_m=float(cmd.tolerance_m),
                                  escape=bool(cmd.escape))
        if cmd.escape:
            self.get_logger().info(self.core.message)

        def done(res):
            self.run(self.core.on_path_planned(self.now(), cmd.request_id, res.success,
                                               res.path, res.length_m, res.message))
        self.call(self.plan_client, req, cmd.request_id, done)

    def do_SaveMap(self, cmd: SaveMap):  # noqa: N802
        def done(res):
            self.run(self.core.on_map_saved(self.now(), cmd.request_id, res.success,
                                            res.yaml_path, res.message))
        occ, free = self.p.save_thresholds
        request = SaveMapSrv.Request(path=cmd.path, occupied_thresh=occ, free_thresh=free)
        self.call(self.save_client, request, cmd.request_id, done, wait=False)

    def call(self, client, request, request_id, on_response, wait=True):
        """Call a service; failures are reported to the core (its timeout covers no answer).

        A service not available (its node frozen, restarting, or DDS lost it for a while) is
        called once it is back, within the core's request timeout, which then counts as an
        unanswered call; wait=False fails at once instead (the map save at the end).
        """
        if not client.service_is_ready():
            if wait:
                self.waiting_calls.append((client, request, request_id, on_response))
                return
            self.run(self.core.on_request_failed(self.now(), request_id,
                                                 f'{client.srv_name} not available'))
            return
        self.send_call(client, request, request_id, on_response)

    def send_waiting_calls(self):
        """Send the calls whose service came back; forget those the core stopped awaiting."""
        waiting, self.waiting_calls = self.waiting_calls, []
        for item in waiting:
            client, request, request_id, on_response = item
            if not self.core.req.awaits(request_id):
                continue
            if client.service_is_ready():
                self.send_call(*item)
            else:
                self.waiting_calls.append(item)

    def send_call(self, client, request, request_id, on_response):

        def done(future):
            try:
                response = future.result()
            except Exception as exc:  # noqa: BLE001 (any transport error is a failed call)
                self.run(self.core.on_request_failed(self.now(), request_id, repr(exc)))
                return
            on_response(response)
        client.call_async(request).add_done_callback(done)

    def do_FollowPath(self, cmd: FollowPath):  # noqa: N802
        rid = cmd.request_id
        if not self.follow_client.server_is_ready():
            self.run(self.core.on_follow_result(self.now(), rid, FollowCode.REJECTED,
                                                'follow_path action server not available'))
            return
        self.follow = [rid, None]
        self.follow_xy = None
        if isinstance(cmd.path, RelocaliseMove):      # the core's own move (re-localising)
            cmd = FollowPath(rid, path_to_msg(cmd.path.points_xy, self.p.map_frame,
                                              self.get_clock().now().to_msg(),
                                              cmd.path.final_yaw), cmd.goal_xy)
        if cmd.path.poses and cmd.path.header.frame_id == self.p.map_frame:
            self.follow_xy = truncate_polyline(
                [(ps.pose.position.x, ps.pose.position.y) for ps in cmd.path.poses],
                cmd.max_length_m)
        if self.follow_xy is not None and self.last_scan is not None:
            ranges, angles, mount = self.last_scan      # never send a path it obstructs
            held = scan_commands(self.core, self.follow_xy, ranges, angles, self.grid,
                                 self.now(), mount)
            if held:
                self.get_logger().info(self.core.message)
                self.run(held)
                return
        goal = FollowPathAction.Goal(path=self.path_for_base(cmd.path, cmd.max_length_m),
                                     max_speed_mps=self.p.max_speed_mps)

        def feedback(fb):
            following = fb.feedback.path_state == BaseStatus.PATH_FOLLOWING
            self.core.on_follow_feedback(self.now(), rid, following)
        self.follow_client.send_goal_async(goal, feedback_callback=feedback).add_done_callback(
            lambda future: self.on_follow_accepted(rid, future))

    def path_for_base(self, path, max_length_m=0.0):
        """Return the first max_length_m of the planned path, in odom when map→odom is known."""
        if not path.poses:
            return path
        xy = [(ps.pose.position.x, ps.pose.position.y) for ps in path.poses]
        cut = truncate_polyline(xy, max_length_m)
        final_yaw = yaw_of(path.poses[-1].pose.orientation) if len(cut) == len(xy) else None
        frame = path.header.frame_id
        if self.p.path_frame == 'odom' and frame == self.p.map_frame:
            moved = self.frames.map_to_odom_points(cut)
            if moved is not None:           # else the base driver transforms it
                cut, frame = moved, self.p.odom_frame
                if final_yaw is not None:
                    final_yaw -= self.frames.map_to_odom[2]
        if frame == path.header.frame_id and len(cut) == len(xy):
            return path
        return path_to_msg(cut, frame, path.header.stamp, final_yaw)

    def on_follow_accepted(self, rid, future):
        try:
            handle = future.result()
        except Exception as exc:  # noqa: BLE001
            handle, reason = None, repr(exc)
        else:
            reason = 'goal rejected by the base driver'
        if handle is None or not handle.accepted:
            self.run(self.core.on_follow_result(self.now(), rid, FollowCode.REJECTED, reason))
            return
        if self.follow is None or self.follow[0] != rid:    # cancelled while being sent
            handle.cancel_goal_async()
            return
        self.follow[1] = handle
        handle.get_result_async().add_done_callback(lambda f: self.on_follow_done(rid, f))

    def on_follow_done(self, rid, future):
        try:
            result = future.result().result
            code, message = result.result_code, result.message
        except Exception as exc:  # noqa: BLE001
            code, message = FollowCode.LINK_LOST, repr(exc)
        if self.follow is not None and self.follow[0] == rid:
            self.follow = None
        self.run(self.core.on_follow_result(self.now(), rid, code, message))

    def do_CancelFollow(self, _cmd: CancelFollow):  # noqa: N802
        if self.follow is not None and self.follow[1] is not None:
            self.follow[1].cancel_goal_async()
        self.follow = None

    def do_GoalDispatched(self, cmd: GoalDispatched):  # noqa: N802
        self.goal_pub.publish(pose_stamped(cmd.goal_xy, self.p.map_frame,
                                           self.get_clock().now().to_msg()))
        what = 'home' if cmd.home else f'goal ({cmd.goal_xy[0]:.2f}, {cmd.goal_xy[1]:.2f})'
        self.get_logger().info(
            f'iteration {cmd.iteration}/{self.core.max_iterations}: {what} weight '
            f'{cmd.weight:.2f}, coverage {self.coverage.pct:.2f} %, distance '
            f'{self.core.progress.distance_m:.2f} m')

    def do_Finished(self, cmd: Finished):  # noqa: N802
        text = (f'exploration {cmd.state.name}: {cmd.message}; coverage '
                f'{self.coverage.pct:.2f} %, {self.core.progress.iteration} iterations, '
                f'{self.core.progress.distance_m:.2f} m, {self.scans_integrated} scans'
                + (f', map {cmd.map_yaml_path}' if cmd.map_yaml_path else ''))
        # rclpy binds one severity to each call site: two sites, not one site with two levels.
        if cmd.state == State.DONE:
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)
        self.last_result = cmd
        if self.finished_future is not None and not self.finished_future.done():
            self.finished_future.set_result(cmd)

    def shutdown(self, deliver_s=2.0):
        """On the way out (node runner): stop the base, end an active Explore goal as ABORTED.

        Without this a client waits forever for the result of a goal whose server is gone.
        The map is not saved here (SLAM may be going down too); the result says so. The
        executor is spun (at most deliver_s) so the result reaches the client.
        """
        if self.goal_handle is None and not self.core.active:
            return
        why = 'explorer shut down during the exploration'
        cmds = self.core.fail(self.now(), why) if self.core.running else []
        self.run([c for c in cmds if not isinstance(c, (SaveMap, Finished))])
        if self.finished_future is not None and not self.finished_future.done():
            self.finished_future.set_result(Finished(State.FAILED, self.core.message
                                                     if cmds else why))
        self.get_logger().warning(f'{why}: base stopped, Explore goal aborted')
        executor = self.executor
        if executor is None or not self.context.ok():
            return
        end = time.monotonic() + deliver_s
        while self.goal_handle is not None and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(5):                      # the result response goes out in a callback
            executor.spin_once(timeout_sec=0.02)


def _make_node():
    """Build the node; SIGINT/SIGTERM then end the runner's spin loop with the context live.

    rclpy's own handler shuts the context down first, after which the node can no longer
    send the Explore result; with StopSignals the runner calls shutdown() on a live context,
    and no callback is cut short halfway (a base goal whose handle was never kept).
    """
    node = ExplorerNode()
    StopSignals.install()
    return node


main = main_for(_make_node, 'explorer')

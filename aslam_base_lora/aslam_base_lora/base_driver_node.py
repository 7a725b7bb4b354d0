"""Node `base_driver`: the mecanum base over an authenticated LoRa serial link.

Thin ROS wiring around aslam_lora_protocol's HostLink: paths from the follow_path action (or
/plan) are moved from map to odom with the latest map->odom, thinned and sent to the base, which
follows them on board; /cmd_vel becomes budget-paced VELOCITY frames; every ODOM telemetry frame
becomes /odom and /tf odom->base_link stamped with the base's measurement time. Serial IO and
the link run from a steady (wall) timer with the node clock (sim time in simulation) as `now`.
"""

from collections import deque
import math
import termios

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped, Twist
from nav_msgs.msg import Odometry, Path
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rclpy.time import Time
import serial

from aslam_common import se2
from aslam_common.ros.conversions import yaw_of
from aslam_common.ros.params import NodeParameters
from aslam_common.ros.qos import LATCHED_QOS, TF_QOS
from aslam_common.ros.runner import main_for
from aslam_lora_protocol import messages as m
from aslam_lora_protocol.duty_cycle import DutyCycleBudget
from aslam_lora_protocol.host_link import TERMINAL_STATES, HostLink
from aslam_lora_protocol.kinematics import limit_twist
from aslam_lora_protocol.odometry import interpolate_pose
from aslam_msgs.action import FollowPath
from aslam_msgs.msg import BaseStatus

from . import conversions as conv
from .config import FRAME_PARAMETERS, BaseDriverConfig
from .core.path_refresh import drift_m, mean_pose, points_ahead, to_odom
from .core.path_simplify import simplify_path

REOPEN_PERIOD_S = 1.0       # first wait before opening the serial port again, doubled ...
REOPEN_PERIOD_MAX_S = 8.0   # ... up to this (a cable may be plugged in later)
R = FollowPath.Result


def result_code(path):
    """Map a finished PathTransfer to a FollowPath result code and message."""
    if path.state == m.PATH_DONE:
        return R.SUCCEEDED, 'path done'
    if path.state == m.PATH_BLOCKED:
        why = {m.REASON_COLLISION: 'bumper hit', m.REASON_STALL: 'no progress'}
        return R.BLOCKED, f'blocked ({why.get(path.reason, "base report")})'
    if path.state == m.PATH_FAILED:
        if path.reason == m.REASON_REJECTED:
            return R.REJECTED, 'the base rejected the path'
        return R.DELIVERY_FAILED, 'path delivery failed after all retries'
    if path.reason == m.REASON_LINK_LOST:
        return R.LINK_LOST, 'the base abandoned the path after losing the link'
    why = {m.REASON_PREEMPTED: 'preempted by cmd_vel', m.REASON_STOPPED: 'stopped'}
    return R.CANCELLED, why.get(path.reason, 'cancelled')


class _Goal:
    """The follow_path goal (or /plan path) being executed.

    path is the PathTransfer on its way or being followed. A map-frame path keeps its
    waypoints in map (map_points) and the map->odom they were sent with, so that the rest of
    it can be sent again when SLAM moves map->odom (path_refresh); offset is the index in
    map_points of the current transfer's first waypoint.
    """

    def __init__(self, handle, path, timeout_s, map_points=None, sent_map_odom=None):
        self.handle, self.path, self.timeout_s = handle, path, timeout_s
        self.future = Future()
        self.cancel_sent = False
        self.silent_since = None
        self.last_feedback = None
        self.map_points, self.sent_map_odom = map_points, sent_map_odom
        self.offset = 0
        self.refreshes = 0
        self.refreshed_s = -math.inf
        self.started_s = None           # when the first transfer was delivered


class BaseDriverNode(Node):
    """FollowPath action server, /odom publisher and /cmd_vel sink for the LoRa base."""

    def __init__(self):
        super().__init__('base_driver')
        self.params = NodeParameters(self, BaseDriverConfig, on_change=self._on_params)
        cfg = self.cfg = self.params[BaseDriverConfig]
        key = cfg.key()                     # ParameterError names key_file, never the key
        if cfg.insecure_no_key and not cfg.key_file:
            self.get_logger().warning('insecure_no_key: the link uses a PUBLIC test key')
        self.port = cfg.port.strip()
        self.band = cfg.band()
        self.geometry = cfg.geometry()
        self.link_cfg = cfg.link_config()
        self.map_frame, self.odom_frame, self.base_frame = (
            cfg.frame_id(name) for name in FRAME_PARAMETERS)
        self.max_wheel_radps = cfg.max_wheel_radps or None
        budget = DutyCycleBudget(self.band, cfg.duty_window())
        self.link = HostLink(key, cfg.radio(), budget, self.link_cfg)
        self.serial = None
        self._next_open_wall = 0.0
        self._reopen_wait_s = REOPEN_PERIOD_S
        self._port_error = ''
        self._port_down_since = None        # steady seconds; set by the first failed open
        self.goal = None
        self.map_odom = None                # (x, y, yaw), source, host time
        self.map_odom_recent = deque()      # (host time, (x, y, yaw)) of the last few seconds
        self._identity_warned = False
        self._throttle_warned_s = -math.inf
        self.odom_history = deque(maxlen=64)

        self.odom_pub = self.create_publisher(Odometry, 'odom', 10)
        self.tf_pub = None
        if cfg.publish_tf and conv.TFMessage is not None:
            self.tf_pub = self.create_publisher(conv.TFMessage, '/tf', TF_QOS)
        elif cfg.publish_tf:
            self.get_logger().warning('tf2_msgs is not installed: no odom->base_link on /tf')
        self.status_pub = self.create_publisher(BaseStatus, 'base/status', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        if conv.TFMessage is not None:
            self.create_subscription(conv.TFMessage, '/tf', self.on_tf, TF_QOS)
        self.create_subscription(PoseWithCovarianceStamped, 'slam/pose', self.on_slam_pose, 10)
        self.create_subscription(Twist, 'cmd_vel', self.on_cmd_vel, 10)
        if cfg.follow_plan_topic:
            self.create_subscription(Path, 'plan', self.on_plan, LATCHED_QOS)
        self.server = ActionServer(self, FollowPath, 'follow_path', execute_callback=self.execute,
                                   goal_callback=lambda _: GoalResponse.ACCEPT,
                                   cancel_callback=lambda _: CancelResponse.ACCEPT)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._steady = steady
        self._clock_wait_logged = False
        self.create_timer(cfg.poll_period, self.on_poll, clock=steady)
        self.create_timer(cfg.status_period, self.on_status, clock=steady)
        share = self.link.frame_toa(0) / self.link_cfg.keepalive_period_s / self.band.duty_limit
        if share > 0.5:
            self.get_logger().warning(
                f'keepalives every {self.link_cfg.keepalive_period_s:.2f} s use {share:.0%} of '
                f'the {self.band.label} budget while the base moves: expect deadman pauses on '
                f'long runs (raise command_timeout/keepalive_period, or bw_khz, or lower sf)')
        self.get_logger().info(
            f'base_driver on {self.port}: {self.link.radio.describe()}, {self.band.region} '
            f'{self.band.label}, max_packet {self.link_cfg.max_packet} B, '
            f'VELOCITY at most every {self.link.velocity_interval_s:.2f} s')

    def _on_params(self, configs, names):
        """Apply a runtime change (only path_simplify_tolerance_m is not read-only)."""
        self.cfg = configs[BaseDriverConfig]

    # -- time ----------------------------------------------------------------------------------
    def now_s(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def stamp(self, t_s):
        return Time(nanoseconds=int(t_s * 1e9), clock_type=self.get_clock().clock_type).to_msg()

    # -- serial IO -----------------------------------------------------------------------------
    def _steady_s(self):
        return self._steady.now().nanoseconds * 1e-9

    def _open(self):
        wall = self._steady_s()
        if wall < self._next_open_wall:
            return
        try:
            self.serial = serial.serial_for_url(self.port, baudrate=self.cfg.baud, timeout=0,
                                                write_timeout=0.5)
            self.serial.reset_input_buffer()
            self.get_logger().info(f'opened {self.port}')
            self._reopen_wait_s, self._port_error, self._port_down_since = (
                REOPEN_PERIOD_S, '', None)
        except (serial.SerialException, OSError, ValueError) as exc:
            self._close()
            self._port_failed(f'cannot open serial port {self.port}: {exc}', wall)
            self.get_logger().error(f'{self._port_error} (retrying every '
                                    f'{self._reopen_wait_s:g} s)', throttle_duration_sec=10.0)
            self._next_open_wall = wall + self._reopen_wait_s
            self._reopen_wait_s = min(2.0 * self._reopen_wait_s, REOPEN_PERIOD_MAX_S)

    def _port_failed(self, reason, wall):
        """Record why the port is not usable (diagnostics ERROR) and since when."""
        self._port_error = reason
        if self._port_down_since is None:
            self._port_down_since = wall

    def on_poll(self):
        if self.serial is None:
            self._open()
        now = self.now_s()
        if now <= 0.0:
            # use_sim_time before the first /clock: ROS time reads 0 until it comes, and
            # then jumps to the sim's time. A session opened at 0 would see every age jump
            # by that much (on a loaded machine "no telemetry for 7.1 s: link down" right
            # after the first session), so the link waits for the clock.
            if not self._clock_wait_logged:
                self._clock_wait_logged = True
                self.get_logger().info('use_sim_time: waiting for /clock before opening '
                                       'the link')
            return
        try:
            if self.serial is not None:
                waiting = self.serial.in_waiting
                if waiting:
                    self.link.feed(self.serial.read(waiting), now)
            frames = self.link.poll(now)
            if self.serial is not None:
                for frame in frames:
                    self.serial.write(frame)
        except (serial.SerialException, OSError) as exc:
            self.get_logger().error(f'serial link {self.port} failed: {exc}; reopening')
            self._close()
            self._port_failed(f'serial port {self.port} failed: {exc}', self._steady_s())
        self._handle_events(now)
        self._check_goal(now)

    def _close(self):
        if self.serial is not None:
            try:
                self.serial.close()
            except (serial.SerialException, OSError):
                pass
        self.serial = None

    def _handle_events(self, now):
        log = self.get_logger()
        while self.link.events:
            ev = self.link.events.popleft()
            try:
                self._handle_event(ev, now)
            except Exception as exc:  # noqa: BLE001 - bad telemetry must not kill the driver
                log.error(f'cannot handle {ev[0]} event: {exc!r}', throttle_duration_sec=5.0)

    def _handle_event(self, ev, now):
        log = self.get_logger()
        kind = ev[0]
        if kind == 'odom':
            self._publish_odom(ev[1], ev[2])
        elif kind == 'session':
            log.info(f'session with the base: telemetry every '
                     f'{ev[1].telemetry_period_ms / 1000:.2f} s, deadman '
                     f'{ev[1].command_timeout_ms / 1000:.2f} s')
        elif kind == 'link_up':
            log.info('link up')
        elif kind == 'link_lost':
            log.warning(f'no telemetry for {self.link.rx_age_s(now):.1f} s: link down')
        elif kind == 'command' and not ev[3]:
            log.warning(f'{m.TYPE_NAMES.get(ev[1], ev[1])} {ev[2]} never acknowledged')

    def _publish_odom(self, odom, stamp_s):
        stamp = self.stamp(stamp_s)
        cfg = self.cfg
        self.odom_history.append((stamp_s, odom.pose))
        self.odom_pub.publish(conv.odometry_msg(odom, stamp, self.odom_frame, self.base_frame,
                                                cfg.pose_covariance_diagonal,
                                                cfg.twist_covariance_diagonal))
        if self.tf_pub is not None:
            self.tf_pub.publish(conv.tf_msg(odom, stamp, self.odom_frame, self.base_frame))

    def on_status(self):
        now = self.now_s()
        stamp = self.stamp(now)
        self.status_pub.publish(conv.status_msg(self.link, now, stamp))
        self.diag_pub.publish(conv.diagnostics_msg(self.link, self.port, now, stamp,
                                                   port_error=self._port_error))
        deadline = self.cfg.connect_deadline_s
        if deadline > 0.0 and self.serial is None and self._port_down_since is not None \
                and self._steady_s() - self._port_down_since > deadline:
            self.get_logger().fatal(f'{self._port_error} for {deadline:g} s '
                                    '(connect_deadline_s): exiting')
            raise SystemExit(1)

    # -- map -> odom ---------------------------------------------------------------------------
    def on_tf(self, msg):
        pose = conv.find_transform(msg, self.map_frame, self.odom_frame)
        if pose is not None:
            self._set_map_odom(pose, 'tf')

    def on_slam_pose(self, msg):
        """Derive map->odom from the SLAM pose and the odometry at its stamp (no /tf here)."""
        if self.map_odom is not None and self.map_odom[1] == 'tf' \
                and self.now_s() - self.map_odom[2] < 2.0:
            return
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        odom_pose = interpolate_pose(self.odom_history, t)
        if odom_pose is None:
            return
        p = msg.pose.pose
        map_base = (p.position.x, p.position.y, yaw_of(p.orientation))
        self._set_map_odom(se2.compose(map_base, se2.inverse(odom_pose)), 'slam/pose')

    def _set_map_odom(self, pose, source):
        now = self.now_s()
        self.map_odom = (pose, source, now)
        if self.cfg.path_refresh_m <= 0.0:
            return                          # the mean is only for path_refresh
        recent = self.map_odom_recent
        recent.append((now, pose))
        while recent and (now - recent[0][0] > self.cfg.path_refresh_smoothing_s
                          or now < recent[0][0]):    # sim time restarted
            recent.popleft()

    def path_in_odom(self, path_msg):
        """Return the path's points in the odom frame, or raise ValueError why not."""
        frame = path_msg.header.frame_id.lstrip('/') or self.odom_frame
        pts = conv.path_points(path_msg)
        if not pts:
            raise ValueError('empty path')
        if frame == self.odom_frame:
            return pts
        if frame != self.map_frame:
            raise ValueError(f'path frame {frame!r} is neither {self.map_frame!r} nor '
                             f'{self.odom_frame!r}')
        if self.map_odom is None:
            if not self.cfg.assume_identity_map_odom:
                raise ValueError('no map->odom transform seen yet')
            if not self._identity_warned:
                self._identity_warned = True
                self.get_logger().warning('no map->odom seen yet: assuming identity')
            return pts
        return conv.transform_points(pts, se2.inverse(self.map_odom[0]))

    # -- paths and goals -----------------------------------------------------------------------
    def start_path(self, path_msg, speed_mps, handle=None):
        """Send a path to the base; return the new _Goal (raises ValueError if impossible)."""
        pts = simplify_path(self.path_in_odom(path_msg), self.cfg.path_simplify_tolerance_m)
        now = self.now_s()
        if self.goal is not None:
            self._finish(self.goal, R.CANCELLED, 'preempted by a new path')
        transfer = self.link.send_path([tuple(p) for p in pts], speed_mps, now)
        length = float(sum(math.dist(a, b) for a, b in zip(pts, pts[1:])))
        timeout = self.cfg.path_timeout_s or 3.0 * length / transfer.speed_mps + 30.0
        map_points = sent = None
        frame = path_msg.header.frame_id.lstrip('/') or self.odom_frame
        if frame == self.map_frame and self.map_odom is not None:
            sent = self.map_odom[0]
            map_points = conv.transform_points([tuple(p) for p in pts], sent)
        self.goal = _Goal(handle, transfer, timeout, map_points, sent)
        self.get_logger().info(f'path {transfer.path_id}: {len(pts)} waypoints '
                               f'({len(path_msg.poses)} given), {length:.1f} m, '
                               f'{len(transfer.chunks)} chunk(s)')
        return self.goal

    async def execute(self, handle):
        req = handle.request
        try:
            goal = self.start_path(req.path, req.max_speed_mps, handle)
        except ValueError as exc:
            handle.abort()
            return R(result_code=R.REJECTED, message=str(exc), path_id=0)
        return await goal.future

    def on_plan(self, msg):
        try:
            self.start_path(msg, 0.0)
        except ValueError as exc:
            self.get_logger().warning(f'/plan not followed: {exc}')

    def _finish(self, goal, code, message):
        if goal.future.done():
            return
        result = R(result_code=code, message=message, path_id=goal.path.path_id)
        h = goal.handle
        if h is not None and h.is_active:
            if code == R.SUCCEEDED:
                h.succeed()
            elif code == R.CANCELLED and h.is_cancel_requested:
                h.canceled()
            else:
                h.abort()
        goal.future.set_result(result)
        if self.goal is goal:
            self.goal = None
        # rclpy binds one severity to each call site: two sites, not one site with two levels.
        if code == R.SUCCEEDED:
            self.get_logger().info(f'path {goal.path.path_id}: {message}')
        else:
            self.get_logger().warning(f'path {goal.path.path_id}: {message}')

    def _check_goal(self, now):
        goal = self.goal
        if goal is None:
            return
        p = goal.path
        if goal.handle is not None and goal.handle.is_cancel_requested and not goal.cancel_sent:
            goal.cancel_sent = True
            self.link.cancel_path(now)
            if p.state == m.PATH_SENDING:
                p.state = m.PATH_CANCELLED      # the CANCEL still goes out for partial chunks
        if p.state in TERMINAL_STATES:
            self._finish(goal, *result_code(p))
            return
        self._refresh_path(goal, now)
        p = goal.path
        goal.silent_since = None if self.link.link_up else (goal.silent_since or now)
        lost_after = max(10.0, 3.0 * self.link_cfg.link_timeout_s)
        if goal.silent_since is not None and now - goal.silent_since > lost_after:
            self.link.cancel_path(now)
            self._finish(goal, R.LINK_LOST, f'no telemetry for {lost_after:.0f} s')
            return
        if goal.started_s is None and p.delivered_s is not None:
            goal.started_s = p.delivered_s
        started = goal.started_s if goal.started_s is not None else p.started_s
        if now - started > goal.timeout_s:
            self.link.cancel_path(now)
            self._finish(goal, R.TIMEOUT, f'not done after {goal.timeout_s:.0f} s')
            return
        fb = (p.path_id, p.state, p.waypoint_index, len(p.acked))
        if goal.handle is not None and fb != goal.last_feedback:
            goal.last_feedback = fb
            # waypoints count over the whole path, also after a refresh sent its rest again
            goal.handle.publish_feedback(FollowPath.Feedback(
                path_id=p.path_id, path_state=p.state,
                waypoint_index=goal.offset + p.waypoint_index,
                waypoint_count=goal.offset + p.waypoint_count, chunks_acked=len(p.acked),
                chunks_total=len(p.chunks)))

    def _refresh_path(self, goal, now):
        """Send the rest of a map-frame path again when map->odom has moved it (slip drift)."""
        p = goal.path
        if (goal.map_points is None or self.cfg.path_refresh_m <= 0.0
                or p.state != m.PATH_FOLLOWING or goal.cancel_sent
                or now - goal.refreshed_s < self.cfg.path_refresh_period_s):
            return
        start = goal.offset + p.waypoint_index
        rest = goal.map_points[start:]
        if not rest:
            return
        if not self.odom_history or not self.map_odom_recent:
            return
        current = mean_pose(self.map_odom_recent)
        robot = se2.compose(current, self.odom_history[-1][1])[:2]
        ahead = points_ahead(robot, rest, self.cfg.path_refresh_horizon_m)
        moved = drift_m(ahead, goal.sent_map_odom, current)
        if moved <= self.cfg.path_refresh_m:
            return
        pts = [tuple(q) for q in to_odom(rest, current)]
        transfer = self.link.send_path(pts, p.speed_mps, now)
        goal.path, goal.offset, goal.sent_map_odom = transfer, start, current
        goal.refreshed_s, goal.refreshes = now, goal.refreshes + 1
        self.get_logger().info(
            f'path {p.path_id}: map->odom moved the next {self.cfg.path_refresh_horizon_m:.1f} m '
            f'of it by {moved:.2f} m: its {len(rest)} waypoint(s) left sent again as path '
            f'{transfer.path_id} (refresh {goal.refreshes})')

    # -- manual driving ------------------------------------------------------------------------
    def on_cmd_vel(self, msg):
        cfg = self.cfg
        vx, vy, wz = limit_twist(msg.linear.x, msg.linear.y, msg.angular.z, self.geometry,
                                 cfg.max_vx_mps, cfg.max_vy_mps, cfg.max_wz_radps,
                                 self.max_wheel_radps)
        now = self.now_s()
        if not self.link.set_velocity(vx, vy, wz, now) and now - self._throttle_warned_s > 5.0:
            self._throttle_warned_s = now
            self.get_logger().warning(
                f'cmd_vel throttled: the {self.band.label} budget allows one VELOCITY frame every '
                f'{self.link.velocity_interval_s:.2f} s')

    def shutdown(self):
        """Best effort on shutdown: one STOP frame if the budget allows it (node runner)."""
        if self.serial is None or not self.link.endpoint.has_session:
            return
        self.link.stop(self.now_s())
        try:
            for frame in self.link.poll(self.now_s()):
                self.serial.write(frame)
            self.serial.flush()
        except (serial.SerialException, OSError, termios.error) as exc:
            # the port went away first (USB unplugged, the emulator's pty closed): tcdrain()
            # raises termios.error, which is no OSError
            self.get_logger().warning(f'STOP on shutdown not sent: {exc}')
        self._close()


main = main_for(BaseDriverNode, 'base_driver')


if __name__ == '__main__':
    main()

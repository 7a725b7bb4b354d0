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
from aslam_lora_protocol.host_link import HostLink
from aslam_lora_protocol.kinematics import limit_twist
from aslam_lora_protocol.odometry import interpolate_pose
from aslam_msgs.action import FollowPath
from aslam_msgs.msg import BaseStatus

from . import conversions as conv
from .config import FRAME_PARAMETERS, BaseDriverConfig
from .core.follow import FollowGoal, check_goal, follow_timeout_s
from .core.path_simplify import simplify_path

REOPEN_PERIOD_S = 1.0       # first wait before opening the serial port again, doubled ...
REOPEN_PERIOD_MAX_S = 8.0   # ... up to this (a cable may be plugged in later)
R = FollowPath.Result


class _Goal(FollowGoal):
    """A FollowGoal with its action handle (None for a /plan path) and result future."""

    def __init__(self, handle, path, timeout_s, map_points=None, sent_map_odom=None):
        super().__init__(path, timeout_s, map_points, sent_map_odom)
        self.handle = handle
        self.future = Future()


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
        timeout = follow_timeout_s(self.cfg.path_timeout_s, length, transfer.speed_mps)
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
        cancel = goal.handle is not None and goal.handle.is_cancel_requested
        check = check_goal(goal, self.link, self.cfg, now, cancel, self.map_odom_recent,
                           self.odom_history)
        if check.refreshed is not None:
            old_id, moved, left, new_id = check.refreshed
            self.get_logger().info(
                f'path {old_id}: map->odom moved the next {self.cfg.path_refresh_horizon_m:.1f} '
                f'm of it by {moved:.2f} m: its {left} waypoint(s) left sent again as path '
                f'{new_id} (refresh {goal.refreshes})')
        if check.finish is not None:
            self._finish(goal, *check.finish)
            return
        if check.feedback is not None and goal.handle is not None:
            path_id, state, index, count, acked, total = check.feedback
            goal.handle.publish_feedback(FollowPath.Feedback(
                path_id=path_id, path_state=state, waypoint_index=index,
                waypoint_count=count, chunks_acked=acked, chunks_total=total))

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

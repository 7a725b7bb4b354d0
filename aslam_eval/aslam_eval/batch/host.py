"""The base driver's host side in a batch run: follow_path goals on the HostLink, /odom events.

What aslam_base_lora.base_driver_node does between the explorer's FollowPath goal and the
link, without ROS: the path (odom frame, as the explorer sends it with path_frame odom, or map
frame moved with the latest map->odom) is thinned with core.path_simplify, sent with
HostLink.send_path, watched every poll (cancel, finish with core.follow.result_code, link
silence, timeout from core.follow.follow_timeout_s) and, with path_refresh_m > 0, its rest
sent again when map->odom moved it (core.path_refresh). ODOM events become odometry samples
(stamp = the base's measurement time) for the SLAM and the explorer.
"""

from collections import deque
import math

from aslam_base_lora.core import follow as fc
from aslam_base_lora.core.path_refresh import drift_m, mean_pose, points_ahead, to_odom
from aslam_base_lora.core.path_simplify import simplify_path
from aslam_common import se2
from aslam_lora_protocol import messages as m
from aslam_lora_protocol.host_link import TERMINAL_STATES


class _Goal:
    """One follow_path goal: its transfer, the caller's callbacks, refresh bookkeeping."""

    def __init__(self, path, timeout_s, on_result, on_feedback, map_points, sent_map_odom):
        self.path, self.timeout_s = path, timeout_s
        self.on_result, self.on_feedback = on_result, on_feedback
        self.cancel_requested = self.cancel_sent = False
        self.silent_since = None
        self.last_feedback = None
        self.map_points, self.sent_map_odom = map_points, sent_map_odom
        self.offset = 0
        self.refreshes = 0
        self.refreshed_s = -math.inf
        self.started_s = None
        self.done = False


class BaseDriverHost:
    """follow_path server and /odom source on a HostLink (see the module docstring)."""

    def __init__(self, link, cfg, on_odom):
        self.link, self.cfg, self.on_odom = link, cfg, on_odom
        self.goal = None
        self.map_odom = None                # (x, y, yaw), host time
        self.map_odom_recent = deque()
        self.odom_history = deque(maxlen=64)
        self.log = []                       # (time, text) of what the node would log

    # -- map -> odom (the node's on_tf) --------------------------------------------------------
    def set_map_odom(self, pose, now):
        self.map_odom = (tuple(pose), now)
        if self.cfg.path_refresh_m <= 0.0:
            return
        recent = self.map_odom_recent
        recent.append((now, tuple(pose)))
        while recent and now - recent[0][0] > self.cfg.path_refresh_smoothing_s:
            recent.popleft()

    # -- goals ---------------------------------------------------------------------------------
    def start_path(self, points, frame_is_map, speed_mps, now, on_result, on_feedback=None):
        """Send a path ((N, 2) points); return the _Goal, or raise ValueError if impossible."""
        pts = [tuple(p) for p in points]
        if not pts:
            raise ValueError('empty path')
        if frame_is_map and self.map_odom is not None:
            pts = [tuple(q) for q in to_odom(pts, self.map_odom[0])]
        pts = simplify_path(pts, self.cfg.path_simplify_tolerance_m)
        if self.goal is not None:
            self._finish(self.goal, fc.CANCELLED, 'preempted by a new path')
        transfer = self.link.send_path([tuple(p) for p in pts], speed_mps, now)
        length = float(sum(math.dist(a, b) for a, b in zip(pts, pts[1:])))
        timeout = fc.follow_timeout_s(self.cfg.path_timeout_s, length, transfer.speed_mps)
        map_points = sent = None
        if frame_is_map and self.map_odom is not None:
            sent = self.map_odom[0]
            map_points = [tuple(q) for q in to_odom([tuple(p) for p in pts],
                                                    se2.inverse(sent))]
        self.goal = _Goal(transfer, timeout, on_result, on_feedback, map_points, sent)
        return self.goal

    def cancel(self, goal):
        if goal is not None and not goal.done:
            goal.cancel_requested = True

    def _finish(self, goal, code, message):
        if goal.done:
            return
        goal.done = True
        if self.goal is goal:
            self.goal = None
        self.log.append((None, f'path {goal.path.path_id}: {message}'))
        goal.on_result(code, message)

    # -- the poll timer ------------------------------------------------------------------------
    def poll(self, now):
        """Handle the link's events and the goal (after WorldSide.step_link at now)."""
        link = self.link
        while link.events:
            ev = link.events.popleft()
            if ev[0] == 'odom':
                self.odom_history.append((ev[2], ev[1].pose))
                self.on_odom(ev[2], ev[1].pose, ev[1].twist)
        self._check_goal(now)

    def _check_goal(self, now):
        goal = self.goal
        if goal is None:
            return
        p = goal.path
        if goal.cancel_requested and not goal.cancel_sent:
            goal.cancel_sent = True
            self.link.cancel_path(now)
            if p.state == m.PATH_SENDING:
                p.state = m.PATH_CANCELLED
        if p.state in TERMINAL_STATES:
            self._finish(goal, *fc.result_code(p))
            return
        self._refresh_path(goal, now)
        p = goal.path
        goal.silent_since = None if self.link.link_up else (goal.silent_since or now)
        lost_after = max(10.0, 3.0 * self.link.cfg.link_timeout_s)
        if goal.silent_since is not None and now - goal.silent_since > lost_after:
            self.link.cancel_path(now)
            self._finish(goal, fc.LINK_LOST, f'no telemetry for {lost_after:.0f} s')
            return
        if goal.started_s is None and p.delivered_s is not None:
            goal.started_s = p.delivered_s
        started = goal.started_s if goal.started_s is not None else p.started_s
        if now - started > goal.timeout_s:
            self.link.cancel_path(now)
            self._finish(goal, fc.TIMEOUT, f'not done after {goal.timeout_s:.0f} s')
            return
        fb = (p.path_id, p.state, p.waypoint_index, len(p.acked))
        if goal.on_feedback is not None and fb != goal.last_feedback:
            goal.last_feedback = fb
            goal.on_feedback(now, p.state == m.PATH_FOLLOWING)

    def _refresh_path(self, goal, now):
        p = goal.path
        if (goal.map_points is None or self.cfg.path_refresh_m <= 0.0
                or p.state != m.PATH_FOLLOWING or goal.cancel_sent
                or now - goal.refreshed_s < self.cfg.path_refresh_period_s):
            return
        start = goal.offset + p.waypoint_index
        rest = goal.map_points[start:]
        if not rest or not self.odom_history or not self.map_odom_recent:
            return
        current = mean_pose(self.map_odom_recent)
        robot = se2.compose(current, self.odom_history[-1][1])[:2]
        ahead = points_ahead(robot, rest, self.cfg.path_refresh_horizon_m)
        if drift_m(ahead, goal.sent_map_odom, current) <= self.cfg.path_refresh_m:
            return
        pts = [tuple(q) for q in to_odom(rest, current)]
        goal.path = self.link.send_path(pts, p.speed_mps, now)
        goal.offset, goal.sent_map_odom = start, current
        goal.refreshed_s, goal.refreshes = now, goal.refreshes + 1

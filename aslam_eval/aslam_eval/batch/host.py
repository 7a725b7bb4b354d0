"""The base driver's host side in a batch run: follow_path goals on the HostLink, /odom events.

What aslam_base_lora.base_driver_node does between the explorer's FollowPath goal and the
link, without ROS: the path (odom frame, as the explorer sends it with path_frame odom, or map
frame moved with the latest map->odom) is thinned with core.path_simplify, sent with
HostLink.send_path and watched every poll with core.follow.check_goal (cancel, result code,
path_refresh, link silence, timeout, feedback), as the node's _check_goal does. ODOM events
become odometry samples (stamp = the base's measurement time) for the SLAM and the explorer.
"""

from collections import deque
import math

from aslam_base_lora.core import follow
from aslam_base_lora.core.path_refresh import to_odom
from aslam_base_lora.core.path_simplify import simplify_path
from aslam_common import se2
from aslam_lora_protocol import messages as m


class _Goal(follow.FollowGoal):
    """A FollowGoal with the caller's callbacks in place of the action handle."""

    def __init__(self, path, timeout_s, on_result, on_feedback, map_points, sent_map_odom):
        super().__init__(path, timeout_s, map_points, sent_map_odom)
        self.on_result, self.on_feedback = on_result, on_feedback
        self.cancel_requested = False
        self.done = False


class BaseDriverHost:
    """follow_path server and /odom source on a HostLink (see the module docstring)."""

    def __init__(self, link, cfg, on_odom):
        self.link, self.cfg, self.on_odom = link, cfg, on_odom
        self.goal = None
        self.map_odom = None                # (x, y, yaw), host time
        self.map_odom_recent = deque()
        self.odom_history = deque(maxlen=64)

    def set_map_odom(self, pose, now):
        """Take map->odom from /tf (the node's on_tf / _set_map_odom)."""
        self.map_odom = (tuple(pose), now)
        if self.cfg.path_refresh_m <= 0.0:
            return
        recent = self.map_odom_recent
        recent.append((now, tuple(pose)))
        while recent and now - recent[0][0] > self.cfg.path_refresh_smoothing_s:
            recent.popleft()

    def start_path(self, points, frame_is_map, speed_mps, now, on_result, on_feedback=None):
        """Send a path ((N, 2) points); return the goal, or raise ValueError if impossible."""
        pts = [tuple(p) for p in points]
        if not pts:
            raise ValueError('empty path')
        if frame_is_map and self.map_odom is not None:
            pts = [tuple(q) for q in to_odom(pts, self.map_odom[0])]
        pts = simplify_path(pts, self.cfg.path_simplify_tolerance_m)
        if self.goal is not None:
            self._finish(self.goal, follow.CANCELLED, 'preempted by a new path')
        transfer = self.link.send_path([tuple(p) for p in pts], speed_mps, now)
        length = float(sum(math.dist(a, b) for a, b in zip(pts, pts[1:])))
        timeout = follow.follow_timeout_s(self.cfg.path_timeout_s, length, transfer.speed_mps)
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
        goal.on_result(code, message)

    def poll(self, now):
        """Handle the link's events and the goal (after WorldSide.step_link at now)."""
        link = self.link
        while link.events:
            ev = link.events.popleft()
            if ev[0] == 'odom':
                self.odom_history.append((ev[2], ev[1].pose))
                self.on_odom(ev[2], ev[1].pose, ev[1].twist)
        goal = self.goal
        if goal is None:
            return
        check = follow.check_goal(goal, link, self.cfg, now, goal.cancel_requested,
                                  self.map_odom_recent, self.odom_history)
        if check.finish is not None:
            self._finish(goal, *check.finish)
        elif check.feedback is not None and goal.on_feedback is not None:
            goal.on_feedback(now, check.feedback[1] == m.PATH_FOLLOWING)

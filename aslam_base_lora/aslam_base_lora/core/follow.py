"""One follow_path goal on the host side: watch its transfer, refresh it, end it (no rclpy).

The base_driver node and the batch runner (aslam_eval.batch) share this: ``FollowGoal``
holds a goal's bookkeeping, ``check_goal`` runs once per link poll and says whether the goal
ends (result code and message), which feedback changed, and whether the rest of a map-frame
path was sent again (path_refresh). ``result_code`` maps a finished PathTransfer to
aslam_msgs/FollowPath's result constants (the values below).
"""

from dataclasses import dataclass
import math

from aslam_common import se2
from aslam_lora_protocol import messages as m
from aslam_lora_protocol.host_link import TERMINAL_STATES

from .path_refresh import drift_m, mean_pose, points_ahead, to_odom

SUCCEEDED, BLOCKED, CANCELLED, LINK_LOST, DELIVERY_FAILED, TIMEOUT, REJECTED = range(7)
# A cancel is how the explorer stops the base (a person on the path): a CANCEL lost on the
# half-duplex channel (it met the base's own telemetry) would wait for the link's ack timeout
# to be sent again, ~0.4 s more of driving. Unacknowledged after CANCEL_REPEAT_S, one more
# copy goes out at once (a short frame, ~46 ms at SF7/125 kHz). Not sooner: the base's ACK
# takes ~0.1 s to come back, and a copy sent then meets it on air and both are lost.
CANCEL_REPEAT_S = 0.15
CANCEL_COPIES = 2


def result_code(path):
    """Map a finished PathTransfer to a FollowPath result code and message."""
    if path.state == m.PATH_DONE:
        return SUCCEEDED, 'path done'
    if path.state == m.PATH_BLOCKED:
        why = {m.REASON_COLLISION: 'bumper hit', m.REASON_STALL: 'no progress'}
        return BLOCKED, f'blocked ({why.get(path.reason, "base report")})'
    if path.state == m.PATH_FAILED:
        if path.reason == m.REASON_REJECTED:
            return REJECTED, 'the base rejected the path'
        return DELIVERY_FAILED, 'path delivery failed after all retries'
    if path.reason == m.REASON_LINK_LOST:
        return LINK_LOST, 'the base abandoned the path after losing the link'
    why = {m.REASON_PREEMPTED: 'preempted by cmd_vel', m.REASON_STOPPED: 'stopped'}
    return CANCELLED, why.get(path.reason, 'cancelled')


def follow_timeout_s(path_timeout_s, length_m, speed_mps):
    """Return how long a goal may take: path_timeout_s, or 3 × length / speed + 30 s if 0."""
    return path_timeout_s or 3.0 * length_m / speed_mps + 30.0


class FollowGoal:
    """The follow_path goal (or /plan path) being executed.

    path is the PathTransfer on its way or being followed. A map-frame path keeps its
    waypoints in map (map_points) and the map->odom they were sent with, so that the rest of
    it can be sent again when SLAM moves map->odom (path_refresh); offset is the index in
    map_points of the current transfer's first waypoint.
    """

    def __init__(self, path, timeout_s, map_points=None, sent_map_odom=None):
        self.path, self.timeout_s = path, timeout_s
        self.cancel_sent = False
        self.cancel_sent_s = None       # when the (first) CANCEL was queued
        self.cancels = 0                # CANCEL frames queued for it
        self.silent_since = None
        self.last_feedback = None
        self.map_points, self.sent_map_odom = map_points, sent_map_odom
        self.offset = 0
        self.refreshes = 0
        self.refreshed_s = -math.inf
        self.started_s = None           # when the first transfer was delivered


@dataclass
class Check:
    """What one check_goal found; every field None = nothing to do."""

    finish: tuple = None        # (result code, message): the goal ends
    feedback: tuple = None      # (path_id, path_state, waypoint_index, waypoint_count,
                                #  chunks_acked, chunks_total) when it changed
    refreshed: tuple = None     # (old path id, drift m, waypoints sent again, new path id)


def check_goal(goal, link, cfg, now, cancel_requested, map_odom_recent, odom_history):
    """Advance a FollowGoal at now: cancel, finish, refresh, link silence, timeout, feedback.

    cfg has the base_driver's path_refresh_* settings; map_odom_recent holds (t, map->odom)
    of the last seconds, odom_history (t, odom pose) of the latest telemetry.
    """
    p = goal.path
    if cancel_requested and not goal.cancel_sent:
        goal.cancel_sent, goal.cancel_sent_s, goal.cancels = True, now, 1
        link.cancel_path(now)
        if p.state == m.PATH_SENDING:
            p.state = m.PATH_CANCELLED      # the CANCEL still goes out for partial chunks
    elif (goal.cancel_sent and goal.cancels < CANCEL_COPIES and p.state not in TERMINAL_STATES
          and now - goal.cancel_sent_s >= CANCEL_REPEAT_S * goal.cancels):
        goal.cancels += 1
        link.cancel_path(now)               # not acknowledged yet: one more copy at once
    if p.state in TERMINAL_STATES:
        return Check(finish=result_code(p))
    out = Check(refreshed=refresh_path(goal, link, cfg, now, map_odom_recent, odom_history))
    p = goal.path
    goal.silent_since = None if link.link_up else (goal.silent_since or now)
    lost_after = max(10.0, 3.0 * link.cfg.link_timeout_s)
    if goal.silent_since is not None and now - goal.silent_since > lost_after:
        link.cancel_path(now)
        out.finish = (LINK_LOST, f'no telemetry for {lost_after:.0f} s')
        return out
    if goal.started_s is None and p.delivered_s is not None:
        goal.started_s = p.delivered_s
    started = goal.started_s if goal.started_s is not None else p.started_s
    if now - started > goal.timeout_s:
        link.cancel_path(now)
        out.finish = (TIMEOUT, f'not done after {goal.timeout_s:.0f} s')
        return out
    fb = (p.path_id, p.state, p.waypoint_index, len(p.acked))
    if fb != goal.last_feedback:
        goal.last_feedback = fb
        # waypoints count over the whole path, also after a refresh sent its rest again
        out.feedback = (p.path_id, p.state, goal.offset + p.waypoint_index,
                        goal.offset + p.waypoint_count, len(p.acked), len(p.chunks))
    return out


def refresh_path(goal, link, cfg, now, map_odom_recent, odom_history):
    """Send the rest of a map-frame path again when map->odom has moved it (slip drift).

    Returns (old path id, drift m, waypoints sent again, new path id), or None.
    """
    p = goal.path
    if (goal.map_points is None or cfg.path_refresh_m <= 0.0
            or p.state != m.PATH_FOLLOWING or goal.cancel_sent
            or now - goal.refreshed_s < cfg.path_refresh_period_s):
        return None
    start = goal.offset + p.waypoint_index
    rest = goal.map_points[start:]
    if not rest or not odom_history or not map_odom_recent:
        return None
    current = mean_pose(map_odom_recent)
    robot = se2.compose(current, odom_history[-1][1])[:2]
    ahead = points_ahead(robot, rest, cfg.path_refresh_horizon_m)
    moved = drift_m(ahead, goal.sent_map_odom, current)
    if moved <= cfg.path_refresh_m:
        return None
    pts = [tuple(q) for q in to_odom(rest, current)]
    transfer = link.send_path(pts, p.speed_mps, now)
    goal.path, goal.offset, goal.sent_map_odom = transfer, start, current
    goal.refreshed_s, goal.refreshes = now, goal.refreshes + 1
    return p.path_id, moved, len(rest), transfer.path_id

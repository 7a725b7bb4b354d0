"""SLAM says it is lost: stop, wait, turn in place, go back to the last well-localised pose.

Fed by the SLAM's localisation state (/slam/status: OK / DEGRADED / LOST, aslam_slam
core/health.py). While lost the SLAM keeps the map unchanged and tracks the robot with
odometry; the explorer must not drive on to new places (the next goal would be chosen and
reached on a pose nobody trusts). The steps, each after the previous one ended:

1. ``wait``: the base is stopped for ``relocalise_wait_s`` (a person passing, a burst of
   garbage lines: the SLAM often recovers by itself);
2. ``turn``: a FollowPath to the same spot with the heading turned by
   ``relocalise_turn_rad`` (new views of the walls the map has);
3. ``back``: a FollowPath straight back to the last pose where the SLAM was OK, if it is
   within ``relocalise_back_max_m`` (the robot just came from there, and there the scans
   matched the map);
4. ``hold``: stopped until the SLAM says OK or ``relocalise_limit_s`` runs out.

The explorer resumes (selects the next goal, or goes on home) as soon as the SLAM says OK.
"""

import math

from aslam_explorer.core.types import RelocaliseMove

STEPS = ('wait', 'turn', 'back', 'hold')


class SlamTrust:
    """The SLAM's last reported state, and where the robot last was when it was OK."""

    def __init__(self):
        self.state = 'OK'
        self.reason = ''
        self.since = None             # when the current state was first reported
        self.last_good = None         # (x, y) map pose while OK
        self.fed = False              # a caller that never feeds the state: always OK

    def update(self, now, state, reason=''):
        self.fed = True
        if state != self.state or self.since is None:
            self.since = now
        self.state, self.reason = state, reason

    def on_pose(self, xy):
        if self.state == 'OK':
            self.last_good = tuple(xy)

    def lost(self, now, degraded_pause_s):
        """Return True when the SLAM is LOST, or DEGRADED for at least degraded_pause_s."""
        if self.state == 'LOST':
            return True
        return (self.state == 'DEGRADED' and degraded_pause_s > 0.0
                and self.since is not None and now - self.since >= degraded_pause_s)

    def describe(self):
        return f'SLAM {self.state}' + (f' ({self.reason})' if self.reason else '')


class Relocalisation:
    """One pause to re-localise: which step, since when, the move in flight."""

    def __init__(self, now, config):
        self.config = config
        self.started = now
        self.step = 'wait'
        self.step_since = now
        self.follow_id = None

    def message(self, trust, now):
        left = self.config.relocalise_limit_s - (now - self.started)
        what = {'wait': 'waiting', 'turn': 'turning in place',
                'back': 'going back to the last well-localised pose',
                'hold': 'holding still'}[self.step]
        return (f'paused: {trust.describe()}; base stopped, re-localising: {what}; giving up '
                f'in {max(left, 0.0):.0f} s')

    def next_move(self, now, robot_xy, robot_yaw, last_good, new_id):
        """Advance past finished steps; return a FollowPath-able (id, RelocaliseMove, goal)."""
        c = self.config
        while True:
            if self.step == 'wait':
                if now - self.step_since < c.relocalise_wait_s:
                    return None
                self._go('turn', now)
                if c.relocalise_turn_rad > 0.0 and robot_xy is not None \
                        and robot_yaw is not None:
                    yaw = math.atan2(math.sin(robot_yaw + c.relocalise_turn_rad),
                                     math.cos(robot_yaw + c.relocalise_turn_rad))
                    return self._move(new_id, (tuple(robot_xy),), yaw, robot_xy)
                continue
            if self.step == 'turn':
                if self.follow_id is not None:
                    return None
                self._go('back', now)
                if (c.relocalise_back_max_m > 0.0 and robot_xy is not None
                        and last_good is not None
                        and 0.1 < math.dist(robot_xy, last_good) <= c.relocalise_back_max_m):
                    return self._move(new_id, (tuple(robot_xy), tuple(last_good)), None,
                                      last_good)
                continue
            if self.step == 'back':
                if self.follow_id is not None:
                    return None
                self._go('hold', now)
            return None

    def _go(self, step, now):
        self.step, self.step_since = step, now

    def _move(self, new_id, points, yaw, goal):
        self.follow_id = new_id()
        return self.follow_id, RelocaliseMove(points, yaw), tuple(goal)

    def on_follow_result(self, request_id):
        """Return True if the result was for the move in flight (the step is over)."""
        if request_id is None or request_id != self.follow_id:
            return False
        self.follow_id = None
        return True

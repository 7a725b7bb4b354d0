"""The active-SLAM exploration loop (ARCHITECTURE §1, paper Fig. 6) as a state machine.

select goal → plan A* path → base follows it → arrival (odometry within tolerance, the base's
report, or a timeout) → select again, until max_iterations or no goal is left → return to the
start pose → DONE. No ROS here: the node feeds timestamps (ROS time, float seconds) and the
answers of services and actions in, and executes the command objects every method returns.

Faults handled, so one bad goal or a silent sensor never wedges the loop: unreachable goals are
blacklisted through SelectGoal.failed_goals and the next goal is chosen; a blocked base or no
progress blacklists the goal too; a silent input (LiDAR, odometry, SLAM pose, map→odom, /map
while the robot travels, base status) pauses the loop (the base is stopped), the status names
it and its age, and the loop resumes when it is back or fails naming it after
``silence_limit_s``; services that do not
answer are retried, then the run fails naming the service; frontiers left only in blacklisted
goals get the blacklist cleared (a bounded number of times) before giving up on them; a goal
reached before (or left once its frontier was seen) and selected again is refused (flip-flop on
unobservable frontiers); long paths go to the base segment by segment, each planned from the
fresh SLAM pose; when no path home is left, home is planned once more with the robot radius
alone (PlanPath.escape) before failing.

State: one :class:`Phase` (which also names the published ExplorationStatus state), the goal
attempt and the home run (``attempts.py``), and ``req``, what is awaited (``requests.py``:
the service call, the FollowPath goal, a delayed step). Every phase change goes through
:meth:`Explorer._enter`; ``types.TRANSITIONS`` lists the changes there are (the tests check
it). The file is long (~700 lines) on purpose: it is one state machine, and every
transition reads in one place. Its leaves live beside it: types (phases, config, commands),
monitors (silence, progress), requests, attempts.
"""

import math

from aslam_explorer.core.attempts import GoalAttempt, Hold, HomeRun
from aslam_explorer.core.monitors import SENSOR_NAMES, GoalMonitor, SensorWatchdog
from aslam_explorer.core.relocalise import Relocalisation, SlamTrust
from aslam_explorer.core.requests import Requests
from aslam_explorer.core.scan_guard import RecentObstacles
from aslam_explorer.core.types import (
    GOAL_FAULT_CODES,
    TERMINAL_STATES,
    CancelFollow,
    ExplorerConfig,
    Finished,
    FollowCode,
    FollowPath,
    GoalDispatched,
    GoalRecord,
    Phase,
    PlanPath,
    Progress,
    SaveMap,
    SelectGoal,
    State,
)

SERVICE_NAMES = {'select': 'frontier goal selection (/frontier/select_goal)',
                 'plan': 'planner (/planner/plan_path)',
                 'replan': 'planner (/planner/plan_path)',
                 'home_plan': 'planner (/planner/plan_path)',
                 'save': 'map saving (/slam/save_map)'}
MAX_ODOM_STEP_M = 2.0   # larger odometry jumps are resets, not travel
DRIVING = (Phase.MOVING, Phase.RETURNING_HOME)
END_PHASES = {State.DONE: Phase.DONE, State.ABORTED: Phase.ABORTED, State.FAILED: Phase.FAILED}


def _dist(a, b):
    return math.hypot(a[0] - b[0], a[1] - b[1])


class Explorer:
    """One exploration at a time; every public method returns a list of commands to run."""

    def __init__(self, config=None):
        self.config = (config or ExplorerConfig()).validate()
        c = self.config
        self.phase = Phase.IDLE
        self.message = 'idle'
        self.progress = Progress()
        self.robot_xy = None
        self.robot_yaw = None                     # map frame, when the pose source gives it
        self.home_xy = None
        silences = {'scan': c.scan_silence_s, 'odom': c.odom_silence_s,
                    'pose': c.pose_silence_s, 'map': c.map_silence_s,
                    'map_to_odom': c.map_to_odom_silence_s, 'base': c.base_silence_s}
        self.watchdog = SensorWatchdog({k: v for k, v in silences.items() if v > 0})
        self.req = Requests()
        self.recent_obstacles = RecentObstacles(keep_s=c.guard_memory_s)
        # the run's goal (Explore action or autostart), set again by start()
        self.aoi = None
        self.max_iterations = c.max_iterations
        self.strategy = c.strategy
        self.save_map_path = ''
        # what the loop is in the middle of
        self.goal = GoalAttempt()                 # the goal (or path home) being driven to
        self.home = HomeRun()
        self.started_at = None
        self.paused_since = None
        self.settle_from = None                   # SETTLING: select once a map newer arrived
        self.failed_unsent = []                   # goals failed since the last SelectGoal
        self.consecutive_failures = 0             # goals failed in a row
        self.base_failures = 0                    # base faults (link, delivery) in a row
        self.service_failures = 0                 # unanswered calls in a row
        self.clears_used = 0                      # blacklist clears since the last success
        self._last_odom_xy = None
        self.slam = SlamTrust()                   # /slam/status (optional input)
        self.relocalising = None                  # Relocalisation while SLAM is lost
        self._odometer_m = 0.0                    # odometry travel, run or not
        self._odometer_at_map = 0.0               # ... when the last /map came

    # ---- lifecycle ----------------------------------------------------------------------------

    @property
    def state(self):
        """The published ExplorationStatus state of the current phase."""
        return self.phase.state

    @property
    def running(self):
        """True from start() until the run's end (DONE, ABORTED or FAILED) was decided."""
        return self.phase != Phase.IDLE and not self.phase.terminal

    @property
    def active(self):
        """True from start() until Finished was emitted (the map saved after the end)."""
        return self.running or (self.phase.terminal and self.req.kind == 'save')

    @property
    def terminal(self):
        return self.state in TERMINAL_STATES

    def _enter(self, phase, message=None):
        """Change phase (the one place that does); message, when given, says why."""
        self.phase = phase
        if message is not None:
            self.message = message

    def start(self, now, aoi=None, max_iterations=0, strategy='', save_map_path='',
              home_xy=None):
        """Begin an exploration; home defaults to the robot's pose when it begins."""
        if self.active:
            return []
        self.progress = Progress()
        self.aoi = tuple(aoi) if aoi is not None else None
        self.max_iterations = int(max_iterations) or self.config.max_iterations
        self.strategy = strategy or self.config.strategy
        self.save_map_path = save_map_path
        self.home_xy = tuple(home_xy) if home_xy is not None else None
        self.req = Requests()
        self.recent_obstacles.clear()
        self.goal = GoalAttempt()
        self.home = HomeRun()
        self.started_at = now
        self.paused_since = now
        self.settle_from = None
        self.failed_unsent = []
        self.consecutive_failures = 0
        self.base_failures = 0
        self.service_failures = 0
        self.clears_used = 0
        self._last_odom_xy = None
        self.relocalising = None
        self._enter(Phase.STARTING, 'waiting for the first scan, odometry, map and pose')
        return self.tick(now)

    def cancel(self, now):
        """Stop the robot and end the exploration as ABORTED."""
        if not self.running:
            return []
        return self._finish(now, State.ABORTED, 'cancelled')

    def fail(self, now, message):
        """End the exploration as FAILED for a reason found outside the core."""
        if not self.running:
            return []
        return self._finish(now, State.FAILED, message)

    def reconfigure(self, now, config, changed=()):
        """Take a config changed while running (parameters set at runtime); return commands.

        The fields the node lets change (config.py: runtime) are read at each use here:
        ``startup_timeout_s``, ``silence_limit_s`` at the next check, ``return_home`` when the
        run decides to end. (Not so the sensor silences, kept by the watchdog, or what a goal's
        monitor took at dispatch: those stay read-only.) ``strategy`` and ``max_iterations``
        (named in ``changed``) also replace the running exploration's own values, those of its
        Explore goal included: the next SelectGoal asks for the new strategy, and a cap at or
        below the goals dispatched so far sends the robot home at once unless a goal is being
        driven to (that one is finished first, as at the normal cap).
        """
        self.config = config.validate()
        if 'strategy' in changed:
            self.strategy = config.strategy
        if 'max_iterations' in changed:
            self.max_iterations = config.max_iterations
            if (self.phase in (Phase.SETTLING, Phase.SELECTING, Phase.PLANNING)
                    and self.progress.iteration >= self.max_iterations):
                self.req.drop()
                return self._go_home(now, f'max_iterations ({self.max_iterations}) reached')
        return []

    # ---- inputs -------------------------------------------------------------------------------

    def on_scan(self, now):
        self.watchdog.mark('scan', now)

    def on_map(self, now):
        self.watchdog.mark('map', now)
        self._odometer_at_map = self._odometer_m

    def on_map_to_odom(self, now):
        """Note SLAM's map→odom correction (/tf); optional: watched once fed."""
        self.watchdog.mark('map_to_odom', now)

    def on_base_status(self, now):
        """Note the base driver's status (/base/status); optional: watched once fed."""
        self.watchdog.mark('base', now)

    def on_pose(self, now, map_xy, yaw=None):
        """Latest robot position in the map frame (and heading, for the scan guard)."""
        self.watchdog.mark('pose', now)
        self.robot_xy = (float(map_xy[0]), float(map_xy[1]))
        if yaw is not None:
            self.robot_yaw = float(yaw)
        self.slam.on_pose(self.robot_xy)

    @property
    def robot_pose(self):
        """Return the robot (x, y, yaw) in the map frame, or None until both are known."""
        if self.robot_xy is None or self.robot_yaw is None:
            return None
        return (*self.robot_xy, self.robot_yaw)

    def on_slam_status(self, now, state, reason=''):
        """Note the SLAM's localisation state (OK / DEGRADED / LOST); optional input.

        LOST (or DEGRADED for slam_degraded_pause_s) pauses the loop to re-localise
        (core/relocalise.py); OK again resumes it. A caller that never feeds it: always OK.
        """
        self.slam.update(now, str(state), str(reason))

    def on_odom(self, now, odom_xy):
        """Wheel odometry position (odom frame); accumulates the distance travelled."""
        self.watchdog.mark('odom', now)
        xy = (float(odom_xy[0]), float(odom_xy[1]))
        if self._last_odom_xy is not None:
            step = _dist(xy, self._last_odom_xy)
            if step <= MAX_ODOM_STEP_M:
                self._odometer_m += step
                if self.running:
                    self.progress.distance_m += step
        self._last_odom_xy = xy

    # ---- answers ------------------------------------------------------------------------------

    def on_goal_selected(self, now, request_id, success, go_home, goal_xy, weight=0.0,
                         message=''):
        """Answer of SelectGoal."""
        if not self.req.take('select', request_id):
            return []
        self.service_failures = 0
        if not success:
            return self._retry_select(now, f'goal selection failed: {message}')
        self.failed_unsent = []
        if go_home:
            clears_left = self.clears_used < self.config.max_blacklist_clears
            if self.progress.goals_blacklisted and clears_left:
                self.clears_used += 1
                self.progress.goals_blacklisted = 0
                self.message = 'only blacklisted goals left: clearing the blacklist'
                return [self._request_select(now, clear=True)]
            reason = message or 'no frontier left'
            return self._go_home(now, f'{reason} after {self.progress.iteration} iterations')
        goal = (float(goal_xy[0]), float(goal_xy[1]))
        self.goal = GoalAttempt(goal, float(weight))
        if self._near(goal, self.config.arrival_tolerance_m):
            return self._goal_failed(now, 'goal at the robot: nothing new to see there')
        revisit = self._reached_near(goal)
        if revisit is not None:
            how = ('reached before' if revisit.reached else
                   f'its frontier seen {revisit.seen_from_m:.2f} m from it before')
            return self._goal_failed(now, f'{how} (iteration {revisit.iteration}) and still a '
                                          'frontier: not observable from there')
        self._enter(Phase.PLANNING, f'planning to ({goal[0]:.2f}, {goal[1]:.2f})')
        return [self._request_plan(now, 'plan', goal)]

    def on_path_planned(self, now, request_id, success, path=None, length_m=0.0, message=''):
        """Answer of PlanPath; path is passed back to the node untouched."""
        kind = self.req.kind
        if kind not in ('plan', 'home_plan', 'replan') or not self.req.take(kind, request_id):
            return []
        self.service_failures = 0
        if not success and self.home.exact and (kind == 'home_plan' or (
                kind == 'replan' and self.phase == Phase.RETURNING_HOME)):
            # the start pose itself is not reachable (a wall seen later inflates over it):
            # ask again at once, now letting the planner end the path within the tolerance
            self.home.exact = False
            return [self._request_plan(now, kind, self.home_xy, self._home_tolerance())]
        if kind == 'replan':
            return self._continued(now, success, path, length_m, message)
        if kind == 'home_plan':
            if not success:
                self.home.last_error = f'no path home: {message}'
                return self._later(now, self._plan_home, self.config.home_retry_s)
            if self._as_close_as_planned(length_m):
                d = _dist(self.robot_xy, self.home_xy)
                return self._finish(now, State.DONE, f'{self.home.reason}; back home ({d:.2f} m '
                                    'from the start pose: as close as the map allows)')
            self.goal = GoalAttempt(self.home_xy, 0.0, home=True)
            cmd = self._dispatch(now, path, length_m)
            self.message = f'{self.home.reason}: returning home ({length_m:.1f} m path)'
            return [GoalDispatched(self.progress.iteration, self.home_xy, 0.0, True), cmd]
        if not success:
            return self._goal_failed(now, f'no path: {message}')
        self.progress.iteration += 1
        cmd = self._dispatch(now, path, length_m)
        self._enter(Phase.MOVING,
                    f'moving to goal {self.progress.iteration} ({length_m:.1f} m path)')
        return [GoalDispatched(self.progress.iteration, self.goal.goal_xy, self.goal.weight,
                               False), cmd]

    def on_path_blocked(self, now, where_xy):
        """Re-plan: the latest map puts a lethal cell at where_xy on the rest of the path.

        Only while the base follows a path, at most max_replans_per_goal times per goal; the
        base is stopped and the same goal planned again from the fresh pose ('replan', as for
        the next segment): no path means the goal failed (blacklisted, select again).
        """
        if not self.config.replan_on_blocked:
            return []
        return self._replan(now, f'path blocked at ({where_xy[0]:.2f}, {where_xy[1]:.2f}) in '
                                 'the new map', 'blocked')

    def on_path_deviation(self, now, deviation_m):
        """Re-plan: the SLAM pose is deviation_m off the path the base follows.

        The base follows the path in odom; wheel slip takes it off the planned path, and only
        SLAM sees that. Capped like on_path_blocked, with a budget of its own (a long drive
        drifts off more than once); replan_deviation_m = 0 turns it off.
        """
        c = self.config
        if c.replan_deviation_m <= 0.0 or deviation_m <= c.replan_deviation_m:
            return []
        return self._replan(now, f'{deviation_m:.2f} m off the path (odometry drift)', 'drift')

    def _replan(self, now, why, kind):
        c = self.config
        if (not self._following() or self.goal.replans[kind] >= c.max_replans_per_goal):
            return []
        self.goal.replans[kind] += 1
        self.progress.replans += 1
        home = self.phase == Phase.RETURNING_HOME
        target = self.home_xy if home else self.goal.goal_xy
        self.message = (f'{why}: re-plan {self.goal.replans[kind]}/{c.max_replans_per_goal} to '
                        f'{"home" if home else "the goal"} ({target[0]:.2f}, {target[1]:.2f}) '
                        f'from ({self.robot_xy[0]:.2f}, {self.robot_xy[1]:.2f})')
        if home:
            return self._cancel_follow() + [self._home_plan_request(now, 'replan')]
        return self._cancel_follow() + [self._request_plan(now, 'replan', target)]

    @property
    def guarding(self):
        """True while scans should be checked against the path: it is followed, or held."""
        return self.config.scan_guard and (self._following() or self._holding())

    def on_path_obstructed(self, now, where_xy, ahead_m):
        """Stop the base: a live scan return lies in the corridor of the path just ahead.

        A return the /map does not explain (watch.scan_commands: a person stepping onto the
        path, seen long before SLAM maps it, if ever) stops the base at once (CancelFollow:
        one CANCEL frame) and holds the goal: the robot waits until the corridor is clear for
        guard_clear_s, then a path from the fresh pose goes out (on_path_clear); still
        obstructed after guard_wait_s, it is re-planned anyway (budget 'obstructed').
        """
        c = self.config
        if not c.scan_guard:
            return []
        where = (float(where_xy[0]), float(where_xy[1]))
        if self._following():
            self.goal.hold = Hold(now, where)
            self.progress.obstructions += 1
            self.message = (f'obstacle {ahead_m:.2f} m ahead on the path at ({where[0]:.2f}, '
                            f'{where[1]:.2f}) in the scan: base stopped, waiting for it to '
                            'clear')
            return self._cancel_follow()
        if self._holding():
            self.goal.hold.clear_since = None
            self.goal.hold.where = where
        return []

    def on_path_clear(self, now):
        """Note a scan with the corridor ahead clear; once clear for guard_clear_s, go on."""
        if not self._holding():
            return []
        hold = self.goal.hold
        if hold.clear_since is None:
            hold.clear_since = now
        if now - hold.clear_since < self.config.guard_clear_s:
            return []
        return self._end_hold(now, f'path clear again after {now - hold.since:.1f} s stopped')

    def _holding(self):
        """Return True while stopped for an obstruction with nothing else under way."""
        return (self.goal.hold is not None and self.phase in DRIVING
                and self.req.follow_id is None and self.req.call is None
                and self.req.wake is None)

    def _end_hold(self, now, why, cleared=True):
        """Plan from the fresh pose to the held target (or give up on it); return commands."""
        c = self.config
        if self.goal.monitor is not None:
            self.goal.monitor.held(now - self.goal.hold.since)
        self.goal.hold = None
        home = self.phase == Phase.RETURNING_HOME
        if not cleared:
            if self.goal.replans['obstructed'] >= c.max_replans_per_goal:
                if home:
                    # people about are no reason to give up on home: a few rounds of
                    # waiting do not spend the path attempts (the map's faults)
                    self.home.last_error = why
                    if self.home.waits < c.max_home_attempts:
                        self.home.waits += 1
                        self.home.attempts -= 1
                    return self._later(now, self._plan_home, c.home_retry_s)
                return self._goal_failed(now, why)
            self.goal.replans['obstructed'] += 1
        self.message = f'{why}: planning again from ({self.robot_xy[0]:.2f}, ' \
                       f'{self.robot_xy[1]:.2f})'
        if home:
            return [self._home_plan_request(now, 'replan')]
        return [self._request_plan(now, 'replan', self.goal.goal_xy)]

    def on_path_progress(self, now, along_m):
        """How far along the path being followed the robot is [m] (progress on a detour)."""
        if self.goal.monitor is not None and self._following():
            self.goal.monitor.advanced(now, self.req.follow_id, along_m)
        return []

    def on_frontier_seen(self, now):
        """Stop and select the next goal: the map has seen the goal's frontier, robot near.

        The goal was a place to look from; once the map holds what it was chosen for and the
        robot is within seen_stop_m of it, the last stretch there (and back out of a side
        pocket) is path for nothing. Not farther away: a frontier seen from afar may still
        hide what only the goal sees, and leaving early there sends the robot back and forth.
        """
        c = self.config
        if (c.seen_stop_m <= 0.0 or self.phase != Phase.MOVING or not self._following()
                or not self._near(self.goal.goal_xy, c.seen_stop_m)):
            return []
        goal = self.goal.goal_xy
        d = _dist(self.robot_xy, goal)
        self.progress.goals_seen_early += 1
        # a success, but not "reached"; the revisit guard refuses this goal if it is selected
        # again (within revisit_radius_m): the robot came within seen_stop_m and its frontier
        # was mapped, so a frontier still there is one those cells cannot map (a pocket seen
        # through a gap; a shelf's inside); driving back to it is path for nothing
        self.progress.goals[-1].seen_from_m = d
        cmds = self._cancel_follow() + self._arrived(now, False, success=True)
        if self.state == State.SELECTING:
            self.message = (f'goal {self.progress.iteration} ({goal[0]:.2f}, {goal[1]:.2f}): '
                            f'its frontier is mapped {d:.2f} m before arrival: selecting the '
                            'next goal')
        return cmds

    def on_follow_feedback(self, now, request_id, following):
        """FollowPath feedback; the progress clock starts when the base starts following."""
        if request_id == self.req.follow_id and following and self.goal.monitor is not None:
            self.goal.monitor.started_following(now)

    def on_follow_result(self, now, request_id, code, message=''):
        """Take the FollowPath result (FollowCode), or REJECTED when the goal was not accepted."""
        if request_id != self.req.follow_id or not self.running:
            return []
        self.req.follow_id = None
        if self.relocalising is not None:
            self.relocalising.on_follow_result(request_id)   # that step is over
            return self._relocalise(now)
        code = FollowCode(code)
        c = self.config
        if self.phase == Phase.RETURNING_HOME:
            if code == FollowCode.SUCCEEDED and self._near(self.home_xy, c.home_tolerance_m):
                return self._finish(now, State.DONE, f'{self.home.reason}; back home')
            if code == FollowCode.SUCCEEDED and self.goal.segmented:
                return [self._home_plan_request(now, 'replan')]
            self.home.last_error = f'base: {code.name} {message}'.strip()
            return self._later(now, self._plan_home, c.home_retry_s)
        goal = self.goal.goal_xy
        if code == FollowCode.SUCCEEDED:
            if self.goal.segmented and not self._near(goal, c.arrival_tolerance_m):
                return [self._request_plan(now, 'replan', goal)]
            return self._arrived(now, True)
        if code in GOAL_FAULT_CODES:
            near_m = c.arrival_tolerance_m + c.goal_tolerance_m
            if self._near(goal, near_m):       # stopped just short: as good as there
                self.message = f'base {code.name} {near_m:.2f} m from the goal: taken as reached'
                return self._arrived(now, True)
            return self._goal_failed(now, f'base reported {code.name}: {message}')
        self.base_failures += 1
        self.consecutive_failures += 1
        if self.base_failures >= c.max_consecutive_failures:
            return self._finish(now, State.FAILED,
                                f'base failed {self.base_failures} times: {code.name} {message}')
        if self.progress.iteration >= self.max_iterations:
            return self._go_home(now, f'max_iterations ({self.max_iterations}) reached')
        self._enter(Phase.SELECTING, f'base {code.name}: {message}; selecting again')
        return self._later(now, self._select_after_settle)

    def on_map_saved(self, now, request_id, success, yaml_path='', message=''):
        if not self.req.take('save', request_id):
            return []
        if not success:
            return self._emit_finished(f'{self.message}; map not saved: {message}', '')
        return self._emit_finished(self.message, yaml_path)

    def on_request_failed(self, now, request_id, message):
        """Report that the node could not call a service (not available, exception)."""
        if not self.req.awaits(request_id):
            return []
        return self._service_failed(now, message)

    # ---- the clock ----------------------------------------------------------------------------

    def tick(self, now):
        """Check timeouts, silences and arrival; call at a few Hz."""
        if not self.active:
            return []
        limit = (self.config.save_timeout_s if self.req.kind == 'save'
                 else self.config.request_timeout_s)
        if self.req.overdue(now, limit):
            return self._service_failed(now, f'no answer within {limit:g} s')
        if not self.running:
            return []
        cmds = self._check_slam(now)
        if cmds is not None:
            return cmds
        cmds = self._check_sensors(now)
        if cmds is not None:
            return cmds
        step = self.req.due(now)
        if step is not None:
            return step(now)
        if self.phase == Phase.SETTLING:
            last_map = self.watchdog.seen['map']
            settled = last_map is not None and (
                last_map >= self.settle_from + self.config.map_settle_s)
            if settled or now >= self.settle_from + self.config.map_wait_s:
                return [self._request_select(now)]
        if self._following():
            return self._check_motion(now)
        if self._holding() and now - self.goal.hold.since >= self.config.guard_wait_s:
            held_s = now - self.goal.hold.since
            return self._end_hold(now, f'path still obstructed after {held_s:.1f} s stopped',
                                  cleared=False)
        return []

    def _check_sensors(self, now):
        """Pause on silence, fail after the limit, resume when all are back; None = all fine."""
        c = self.config
        if self.phase == Phase.STARTING:
            missing = self.watchdog.missing()
            if not missing:
                if self.home_xy is None:
                    self.home_xy = self.robot_xy
                return self._select_after_settle(now)
            if now - self.started_at > c.startup_timeout_s:
                names = ', '.join(SENSOR_NAMES[k] for k in missing)
                return self._finish(now, State.FAILED,
                                    f'no {names} within {c.startup_timeout_s:g} s of the start')
            return []
        # /map comes only when it changed: its silence counts once the robot travelled
        travelled_m = self._odometer_m - self._odometer_at_map
        silent = self.watchdog.silent(
            now, skip=('map',) if travelled_m < c.map_silence_travel_m else ())
        if self.phase == Phase.PAUSED:
            if not silent:
                back = f'inputs back after {now - self.paused_since:.1f} s paused: resuming'
                self.message = back
                if self.home.active:
                    return self._resume_going_home(now)
                if self.progress.iteration >= self.max_iterations:
                    return self._go_home(now, f'max_iterations ({self.max_iterations}) reached')
                cmds = self._select_after_settle(now)
                self.message = back + '; selecting the next goal'
                return cmds
            if now - self.paused_since > c.silence_limit_s:
                return self._finish(now, State.FAILED, f'{self.watchdog.describe(silent, now)}: '
                                    f'gave up after {c.silence_limit_s:g} s paused')
            self.message = (f'paused: {self.watchdog.describe(silent, now)}; base stopped, '
                            f'giving up after {c.silence_limit_s:g} s paused')
            return []
        if not silent:
            return None
        cmds = self._cancel_follow()
        self.req.drop()
        self.paused_since = now
        self._enter(Phase.PAUSED, f'paused: {self.watchdog.describe(silent, now)}; base '
                                  f'stopped, giving up after {c.silence_limit_s:g} s paused')
        return cmds

    def _check_slam(self, now):
        """Pause to re-localise while the SLAM is lost; resume on OK; None = not lost."""
        c = self.config
        if self.phase == Phase.STARTING or not self.slam.fed:
            return None
        lost = self.slam.lost(now, c.slam_degraded_pause_s)
        if self.relocalising is None:
            if not lost or self.phase == Phase.PAUSED:
                return None
            cmds = self._cancel_follow()
            self.req.drop()
            self.paused_since = now
            self.relocalising = Relocalisation(now, c)
            self._enter(Phase.PAUSED, self.relocalising.message(self.slam, now))
            return cmds
        if self.slam.state == 'OK':
            took = now - self.relocalising.started
            cmds = self._cancel_follow()
            self.relocalising = None
            back = f'SLAM re-localised after {took:.1f} s: resuming'
            self.message = back
            if self.home.active:
                return cmds + self._resume_going_home(now)
            if self.progress.iteration >= self.max_iterations:
                return cmds + self._go_home(now, f'max_iterations ({self.max_iterations}) '
                                            'reached')
            cmds += self._select_after_settle(now)
            self.message = back + '; selecting the next goal'
            return cmds
        if now - self.relocalising.started > c.relocalise_limit_s:
            why = (f'{self.slam.describe()}: not re-localised within '
                   f'{c.relocalise_limit_s:g} s')
            self.relocalising = None
            return self._finish(now, State.FAILED, why)
        return self._relocalise(now)

    def _relocalise(self, now):
        """Run the next re-localisation step (wait, turn, back, hold)."""
        r = self.relocalising
        move = r.next_move(now, self.robot_xy, self.robot_yaw, self.slam.last_good,
                           self.req.new_id)
        self.message = r.message(self.slam, now)
        if move is None:
            return []
        rid, path, goal = move
        self.req.follow_id = rid
        return [FollowPath(rid, path, goal)]

    def _check_motion(self, now):
        verdict, d = self.goal.monitor.update(now, self.robot_xy)
        if verdict is None:
            return []
        cmds = self._cancel_follow()
        home = self.phase == Phase.RETURNING_HOME
        if verdict == 'arrived':
            if home:
                return cmds + self._finish(now, State.DONE, f'{self.home.reason}; back home')
            return cmds + self._arrived(now, True)
        if verdict == 'stuck':
            why = f'no progress for {self.config.progress_timeout_s:g} s ({d:.2f} m left)'
            if home:
                self.home.last_error = why
                return cmds + self._plan_home(now)
            return cmds + self._goal_failed(now, why)
        if home:
            self.home.last_error = 'arrival timeout'
            return cmds + self._plan_home(now)
        self.message = f'arrival timeout ({d:.2f} m left)'
        return cmds + self._arrived(now, False)

    # ---- steps --------------------------------------------------------------------------------

    def _select_after_settle(self, now):
        """Select the next goal once a map newer than now + map_settle_s arrived (bounded)."""
        message = 'selecting the next goal' if self.state != State.SELECTING else None
        self.settle_from = now
        self._enter(Phase.SETTLING, message)
        return []

    def _request_select(self, now, clear=False):
        self._enter(Phase.SELECTING)
        return SelectGoal(self.req.send('select', now), self.robot_xy, self.home_xy,
                          self.strategy, self.aoi, tuple(self.failed_unsent), clear)

    def _retry_select(self, now, why):
        self.service_failures += 1
        if self.service_failures > self.config.request_retries:
            return self._finish(now, State.FAILED, why)
        self.message = why + '; retrying'
        return self._later(now, lambda t: [self._request_select(t)])

    def _request_plan(self, now, kind, goal, tolerance_m=None):
        tolerance_m = self.config.goal_tolerance_m if tolerance_m is None else tolerance_m
        return PlanPath(self.req.send(kind, now), self.robot_xy, goal, tolerance_m,
                        self.home.escape)

    def _dispatch(self, now, path, length_m):
        """Send the first path to the current attempt's target and start watching progress."""
        attempt = self.goal
        attempt.dispatched_at = now
        attempt.path_length_m = length_m
        attempt.monitor = GoalMonitor(now, self.robot_xy, attempt.goal_xy, length_m, self.config)
        attempt.replans = dict.fromkeys(attempt.replans, 0)
        self.progress.goal_xy = attempt.goal_xy
        if not attempt.home:
            self.progress.goals.append(GoalRecord(self.progress.iteration, *attempt.goal_xy,
                                                  attempt.weight))
        return self._follow(path, length_m)

    def _follow(self, path, length_m):
        """Send (the first segment_m of) a path; long paths go out segment by segment."""
        self.req.follow_id = rid = self.req.new_id()
        self.goal.hold = None
        segment_m = self.config.segment_m
        self.goal.segmented = (segment_m > 0
                               and length_m > segment_m + self.config.arrival_tolerance_m)
        return FollowPath(rid, path, self.goal.goal_xy,
                          segment_m if self.goal.segmented else 0.0)

    def _continued(self, now, success, path, length_m, message):
        """Send the next segment toward the same goal (no new iteration)."""
        if not success:
            if self.phase == Phase.RETURNING_HOME:
                self.home.last_error = f'no path home: {message}'
                return self._later(now, self._plan_home, self.config.home_retry_s)
            return self._goal_failed(now, f'no path for the next segment: {message}')
        return [self._follow(path, length_m)]

    def _arrived(self, now, reached, success=None):
        """Select next; reached marks the goal so, success (default: reached) resets failures."""
        self.message = (f'goal {self.progress.iteration} reached: selecting the next goal'
                        if reached else self.message + ': selecting the next goal')
        if reached:
            self.progress.goals[-1].reached = True
        if reached if success is None else success:
            self.consecutive_failures = 0
            self.base_failures = 0
            self.clears_used = 0
        if self.progress.iteration >= self.max_iterations:
            return self._go_home(now, f'max_iterations ({self.max_iterations}) reached')
        return self._select_after_settle(now)

    def _goal_failed(self, now, why):
        goal = self.goal.goal_xy
        self.failed_unsent.append(goal)
        self.progress.goals_failed += 1
        self.progress.goals_blacklisted += 1
        self.consecutive_failures += 1
        if self.consecutive_failures >= self.config.max_consecutive_failures:
            return self._go_home(now, f'{self.consecutive_failures} goals failed in a row '
                                      f'(last: {why})')
        if self.progress.iteration >= self.max_iterations:
            return self._go_home(now, f'max_iterations ({self.max_iterations}) reached')
        self.settle_from = now - self.config.map_wait_s   # the map did not change: no wait
        self._enter(Phase.SETTLING,
                    f'goal ({goal[0]:.2f}, {goal[1]:.2f}) failed: {why}; selecting again')
        return []

    def _go_home(self, now, why):
        if not self.config.return_home:
            self.home.reason = why
            return self._finish(now, State.DONE, f'{why}; home return disabled')
        self.home = HomeRun(active=True, reason=why)
        return self._resume_going_home(now)

    def _resume_going_home(self, now):
        self._enter(Phase.RETURNING_HOME, f'{self.home.reason}: returning home')
        return self._plan_home(now)

    def _plan_home(self, now):
        self._enter(Phase.RETURNING_HOME)
        c, home = self.config, self.home
        if self._near(self.home_xy, c.home_tolerance_m):
            return self._finish(now, State.DONE, f'{home.reason}; back home')
        home.attempts += 1
        if home.attempts > c.max_home_attempts and not home.escape:
            # The robot got here, so there is a way out: an entrance the safety margin closes
            # once its walls are mapped a cell longer. Try it with the robot radius alone.
            home.escape = True
            home.attempts = c.max_home_attempts
            self.message = (f'{home.reason}: no path home with the inflation margin '
                            f'({home.last_error}): planning with the robot radius only')
        elif home.attempts > c.max_home_attempts:
            return self._finish(now, State.FAILED,
                                f'home unreachable after {c.max_home_attempts} '
                                'attempts and one with the robot radius only: '
                                f'{home.last_error}')
        return [self._home_plan_request(now, 'home_plan')]

    def _home_plan_request(self, now, kind):
        """Plan to the start pose itself (tolerance 0), so goal centring does not move it.

        Only when that fails (the start pose became lethal) is the plan asked again with the
        home tolerance; otherwise the robot would stop up to tolerance + arrival tolerance
        from its start.
        """
        self.home.exact = True
        return self._request_plan(now, kind, self.home_xy, 0.0)

    def _home_tolerance(self):
        return max(self.config.goal_tolerance_m, self.config.home_tolerance_m)

    def _as_close_as_planned(self, length_m):
        """Return True when the path home is shorter than the arrival tolerance, robot near.

        The start pose may have become lethal in the map (inflation of a wall seen later), so
        the planner ends the path up to the tolerance away; a robot already there cannot get
        closer, and planning the same empty path again would only fail the run.
        """
        c = self.config
        return length_m <= c.arrival_tolerance_m and self._near(
            self.home_xy, self._home_tolerance() + c.arrival_tolerance_m)

    def _finish(self, now, state, message):
        """End the run as state (DONE, ABORTED, FAILED); Finished follows the map save."""
        cmds = self._cancel_follow()
        self.req.drop()
        self._enter(END_PHASES[state], message)
        if self.save_map_path:
            return cmds + [SaveMap(self.req.send('save', now), self.save_map_path)]
        return cmds + self._emit_finished(message, '')

    def _emit_finished(self, message, yaml_path):
        self.req.call = None
        return [Finished(self.state, message, yaml_path)]

    # ---- helpers ------------------------------------------------------------------------------

    def _following(self):
        """Return True while the base follows a path of the current attempt."""
        return self.req.follow_id is not None and self.phase in DRIVING

    def _service_failed(self, now, message):
        kind = self.req.kind
        self.req.call = None
        if kind == 'save':
            return self._emit_finished(f'{self.message}; map not saved: {message}', '')
        self.service_failures += 1
        why = f'{SERVICE_NAMES[kind]}: {message}'
        if self.service_failures > self.config.request_retries:
            return self._finish(now, State.FAILED, f'{why} (after {self.service_failures} tries)')
        self.message = why + '; retrying'
        if kind == 'select':
            return self._later(now, lambda t: [self._request_select(t)])
        if kind == 'home_plan':
            self.home.attempts -= 1      # not the path's fault: do not spend an attempt
            return self._later(now, self._plan_home, self.config.home_retry_s)
        if kind == 'replan' and self.phase == Phase.RETURNING_HOME:
            tolerance_m = self._home_tolerance()
            return self._later(now, lambda t: [self._request_plan(t, kind, self.home_xy,
                                                                  tolerance_m)])
        goal = self.goal.goal_xy
        return self._later(now, lambda t: [self._request_plan(t, kind, goal)])

    def _later(self, now, fn, delay_s=None):
        self.req.later(now + (self.config.retry_delay_s if delay_s is None else delay_s), fn)
        return []

    def _cancel_follow(self):
        if self.req.follow_id is None:
            return []
        self.req.follow_id = None
        return [CancelFollow()]

    def _near(self, xy, tolerance_m):
        return (self.robot_xy is not None and xy is not None
                and _dist(self.robot_xy, xy) <= tolerance_m)

    def _reached_near(self, goal):
        """Return the record of a goal reached or seen within revisit_radius_m of goal, or None."""
        radius_m = self.config.revisit_radius_m
        for record in self.progress.goals:
            if ((record.reached or record.seen_from_m >= 0.0)
                    and _dist((record.x, record.y), goal) <= radius_m):
                return record
        return None

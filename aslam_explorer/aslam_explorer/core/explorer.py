"""The active-SLAM exploration loop (ARCHITECTURE §1, paper Fig. 6) as a state machine.

select goal → plan A* path → base follows it → arrival (odometry within tolerance, the base's
report, or a timeout) → select again, until max_iterations or no goal is left → return to the
start pose → DONE. No ROS here: the node feeds timestamps (ROS time, float seconds) and the
answers of services and actions in, and executes the command objects every method returns.

Faults handled, so one bad goal or a silent sensor never wedges the loop: unreachable goals are
blacklisted through SelectGoal.failed_goals and the next goal is chosen; a blocked base or no
progress blacklists the goal too; silent LiDAR / odometry / map pauses the loop (the base is
stopped) and fails it with a clear message after ``silence_limit_s``; services that do not
answer are retried, then the run fails naming the service; frontiers left only in blacklisted
goals get the blacklist cleared (a bounded number of times) before giving up on them; a goal
reached before (or left once its frontier was seen) and selected again is refused (flip-flop on
unobservable frontiers); long paths
go to the base segment by segment, each planned from the fresh SLAM pose; when no path home is
left, home is planned once more with the robot radius alone (PlanPath.escape) before failing.

The file is long (~600 lines) on purpose: it is one state machine, and every transition reads
in one place. Its leaves live beside it: explorer_types (states, config, commands),
explorer_monitors (silence, progress), explorer_requests (ids of what is awaited).
"""

import math

from aslam_explorer.core.monitors import SENSOR_NAMES, GoalMonitor, SensorWatchdog
from aslam_explorer.core.requests import Requests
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


def _dist(a, b):
    return math.hypot(a[0] - b[0], a[1] - b[1])


class Explorer:
    """One exploration at a time; every public method returns a list of commands to run."""

    def __init__(self, config=None):
        self.config = (config or ExplorerConfig()).validate()
        self.state = State.IDLE
        self.message = 'idle'
        self.progress = Progress()
        self.robot_xy = None
        self.home_xy = None
        c = self.config
        silences = {'scan': c.scan_silence_s, 'odom': c.odom_silence_s,
                    'pose': c.pose_silence_s, 'map': c.map_silence_s}
        self.watchdog = SensorWatchdog({k: v for k, v in silences.items() if v > 0})
        self._last_odom_xy = None
        self.req = Requests()
        self._final = None            # (state, message) while the map is being saved
        self._done = True

    # ---- lifecycle ----------------------------------------------------------------------------

    @property
    def active(self):
        """True from start() until Finished was emitted."""
        return not self._done

    def start(self, now, aoi=None, max_iterations=0, strategy='', save_map_path='',
              home_xy=None):
        """Begin an exploration; home defaults to the robot's pose when it begins."""
        if self.active:
            return []
        self._done = False
        self.progress = Progress()
        self.aoi = tuple(aoi) if aoi is not None else None
        self.max_iterations = int(max_iterations) or self.config.max_iterations
        self.strategy = strategy or self.config.strategy
        self.save_map_path = save_map_path
        self.home_xy = tuple(home_xy) if home_xy is not None else None
        self._started_at = now
        self._failed_unsent = []
        self._consecutive_failures = 0
        self._base_failures = 0
        self._service_failures = 0
        self._clears_used = 0
        self._home_reason = ''
        self._home_attempts = 0
        self._home_exact = False
        self._escape = False          # planning home with the robot radius only (last resort)
        self.req = Requests()
        self._final = None
        self._goal = None
        self._monitor = None
        self._segmented = False
        self._replans = {'blocked': 0, 'drift': 0}      # re-plans of the current goal
        self._phase = 'startup'
        self.state = State.PAUSED
        self.message = 'waiting for the first scan, odometry, map and pose'
        self._paused_since = now
        self._last_odom_xy = None
        return self.tick(now)

    def cancel(self, now):
        """Stop the robot and end the exploration as ABORTED."""
        if not self.active or self._final is not None:
            return []
        return self._finish(now, State.ABORTED, 'cancelled')

    def fail(self, now, message):
        """End the exploration as FAILED for a reason found outside the core."""
        if not self.active or self._final is not None:
            return []
        return self._finish(now, State.FAILED, message)

    # ---- inputs -------------------------------------------------------------------------------

    def on_scan(self, now):
        self.watchdog.mark('scan', now)

    def on_map(self, now):
        self.watchdog.mark('map', now)

    def on_pose(self, now, map_xy):
        """Latest robot position in the map frame."""
        self.watchdog.mark('pose', now)
        self.robot_xy = (float(map_xy[0]), float(map_xy[1]))

    def on_odom(self, now, odom_xy):
        """Wheel odometry position (odom frame); accumulates the distance travelled."""
        self.watchdog.mark('odom', now)
        xy = (float(odom_xy[0]), float(odom_xy[1]))
        if self.active and self._final is None and self._last_odom_xy is not None:
            step = _dist(xy, self._last_odom_xy)
            if step <= MAX_ODOM_STEP_M:
                self.progress.distance_m += step
        self._last_odom_xy = xy

    # ---- answers ------------------------------------------------------------------------------

    def on_goal_selected(self, now, request_id, success, go_home, goal_xy, weight=0.0,
                         message=''):
        """Answer of SelectGoal."""
        if not self.req.take('select', request_id):
            return []
        self._service_failures = 0
        if not success:
            return self._retry_select(now, f'goal selection failed: {message}')
        self._failed_unsent = []
        if go_home:
            clears_left = self._clears_used < self.config.max_blacklist_clears
            if self.progress.goals_blacklisted and clears_left:
                self._clears_used += 1
                self.progress.goals_blacklisted = 0
                self.message = 'only blacklisted goals left: clearing the blacklist'
                return [self._request_select(now, clear=True)]
            reason = message or 'no frontier left'
            return self._go_home(now, f'{reason} after {self.progress.iteration} iterations')
        goal = (float(goal_xy[0]), float(goal_xy[1]))
        self._goal = (goal, float(weight))
        if self._near(goal, self.config.arrival_tolerance_m):
            return self._goal_failed(now, 'goal at the robot: nothing new to see there')
        revisit = self._reached_near(goal)
        if revisit is not None:
            how = ('reached before' if revisit.reached else
                   f'its frontier seen {revisit.seen_from_m:.2f} m from it before')
            return self._goal_failed(now, f'{how} (iteration {revisit.iteration}) and still a '
                                          'frontier: not observable from there')
        self.state = State.PLANNING
        self.message = f'planning to ({goal[0]:.2f}, {goal[1]:.2f})'
        return [self._request_plan(now, 'plan', goal)]

    def on_path_planned(self, now, request_id, success, path=None, length_m=0.0, message=''):
        """Answer of PlanPath; path is passed back to the node untouched."""
        kind = self.req.kind
        if kind not in ('plan', 'home_plan', 'replan') or not self.req.take(kind, request_id):
            return []
        self._service_failures = 0
        if not success and self._home_exact and (kind == 'home_plan' or (
                kind == 'replan' and self.state == State.RETURNING_HOME)):
            # the start pose itself is not reachable (a wall seen later inflates over it):
            # ask again at once, now letting the planner end the path within the tolerance
            self._home_exact = False
            return [self._request_plan(now, kind, self.home_xy, self._home_tolerance())]
        if kind == 'replan':
            return self._continued(now, success, path, length_m, message)
        if kind == 'home_plan':
            if not success:
                self._home_last_error = f'no path home: {message}'
                return self._later(now, self._plan_home, self.config.home_retry_s)
            if self._as_close_as_planned(length_m):
                d = _dist(self.robot_xy, self.home_xy)
                return self._finish(now, State.DONE, f'{self._home_reason}; back home ({d:.2f} m '
                                    'from the start pose: as close as the map allows)')
            cmd = self._dispatch(now, path, length_m, self.home_xy, 0.0, home=True)
            self.message = f'{self._home_reason}: returning home ({length_m:.1f} m path)'
            return [GoalDispatched(self.progress.iteration, self.home_xy, 0.0, True), cmd]
        if not success:
            return self._goal_failed(now, f'no path: {message}')
        self.progress.iteration += 1
        goal, weight = self._goal
        cmd = self._dispatch(now, path, length_m, goal, weight, home=False)
        self.state = State.MOVING
        self.message = f'moving to goal {self.progress.iteration} ({length_m:.1f} m path)'
        return [GoalDispatched(self.progress.iteration, goal, weight, False), cmd]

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
        if (self._final is not None or self.req.follow_id is None
                or self._phase not in ('move', 'home_move')
                or self._replans[kind] >= c.max_replans_per_goal):
            return []
        self._replans[kind] += 1
        self.progress.replans += 1
        home = self._phase == 'home_move'
        target = self.home_xy if home else self._goal[0]
        self.message = (f'{why}: re-plan {self._replans[kind]}/{c.max_replans_per_goal} to '
                        f'{"home" if home else "the goal"} ({target[0]:.2f}, {target[1]:.2f}) '
                        f'from ({self.robot_xy[0]:.2f}, {self.robot_xy[1]:.2f})')
        if home:
            return self._cancel_follow() + [self._home_plan_request(now, 'replan')]
        return self._cancel_follow() + [self._request_plan(now, 'replan', target)]

    def on_path_progress(self, now, along_m):
        """How far along the path being followed the robot is [m] (progress on a detour)."""
        if (self._monitor is not None and self.req.follow_id is not None
                and self._phase in ('move', 'home_move')):
            self._monitor.advanced(now, self.req.follow_id, along_m)
        return []

    def on_frontier_seen(self, now):
        """Stop and select the next goal: the map has seen the goal's frontier, robot near.

        The goal was a place to look from; once the map holds what it was chosen for and the
        robot is within seen_stop_m of it, the last stretch there (and back out of a side
        pocket) is path for nothing. Not farther away: a frontier seen from afar may still
        hide what only the goal sees, and leaving early there sends the robot back and forth.
        """
        c = self.config
        if (c.seen_stop_m <= 0.0 or self._final is not None or self._phase != 'move'
                or self.req.follow_id is None or not self._near(self._goal[0], c.seen_stop_m)):
            return []
        goal = self._goal[0]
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
        if request_id == self.req.follow_id and following and self._monitor is not None:
            self._monitor.started_following(now)

    def on_follow_result(self, now, request_id, code, message=''):
        """Take the FollowPath result (FollowCode), or REJECTED when the goal was not accepted."""
        if request_id != self.req.follow_id or self._final is not None:
            return []
        self.req.follow_id = None
        code = FollowCode(code)
        if self._phase == 'home_move':
            if code == FollowCode.SUCCEEDED and self._near(self.home_xy,
                                                           self.config.home_tolerance_m):
                return self._finish(now, State.DONE, f'{self._home_reason}; back home')
            if code == FollowCode.SUCCEEDED and self._segmented:
                return [self._home_plan_request(now, 'replan')]
            self._home_last_error = f'base: {code.name} {message}'.strip()
            return self._later(now, self._plan_home, self.config.home_retry_s)
        if code == FollowCode.SUCCEEDED:
            if self._segmented and not self._near(self._goal[0],
                                                  self.config.arrival_tolerance_m):
                return [self._request_plan(now, 'replan', self._goal[0])]
            return self._arrived(now, True)
        if code in GOAL_FAULT_CODES:
            near_m = self.config.arrival_tolerance_m + self.config.goal_tolerance_m
            if self._near(self._goal[0], near_m):       # stopped just short: as good as there
                self.message = f'base {code.name} {near_m:.2f} m from the goal: taken as reached'
                return self._arrived(now, True)
            return self._goal_failed(now, f'base reported {code.name}: {message}')
        self._base_failures += 1
        self._consecutive_failures += 1
        if self._base_failures >= self.config.max_consecutive_failures:
            return self._finish(now, State.FAILED,
                                f'base failed {self._base_failures} times: {code.name} {message}')
        if self.progress.iteration >= self.max_iterations:
            return self._go_home(now, f'max_iterations ({self.max_iterations}) reached')
        self.state = State.SELECTING
        self.message = f'base {code.name}: {message}; selecting again'
        return self._later(now, self._select_after_settle)

    def on_map_saved(self, now, request_id, success, yaml_path='', message=''):
        if not self.req.take('save', request_id):
            return []
        state, text = self._final
        if not success:
            return self._emit_finished(state, f'{text}; map not saved: {message}', '')
        return self._emit_finished(state, text, yaml_path)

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
        if self._final is not None:
            return []
        cmds = self._check_sensors(now)
        if cmds is not None:
            return cmds
        step = self.req.due(now)
        if step is not None:
            return step(now)
        if self._phase == 'settle':
            last_map = self.watchdog.seen['map']
            settled = last_map is not None and (
                last_map >= self._settle_from + self.config.map_settle_s)
            if settled or now >= self._settle_from + self.config.map_wait_s:
                return [self._request_select(now)]
        if self._phase in ('move', 'home_move'):
            return self._check_motion(now)
        return []

    def _check_sensors(self, now):
        """Pause on silence, fail after the limit, resume when all are back; None = all fine."""
        c = self.config
        if self._phase == 'startup':
            missing = self.watchdog.missing()
            if not missing:
                if self.home_xy is None:
                    self.home_xy = self.robot_xy
                return self._select_after_settle(now)
            if now - self._started_at > c.startup_timeout_s:
                names = ', '.join(SENSOR_NAMES[k] for k in missing)
                return self._finish(now, State.FAILED,
                                    f'no {names} within {c.startup_timeout_s:g} s of the start')
            return []
        silent = self.watchdog.silent(now)
        if self._phase == 'paused':
            if not silent:
                self.message = 'sensors back: resuming'
                if self._resume_home:
                    return self._resume_going_home(now)
                if self.progress.iteration >= self.max_iterations:
                    return self._go_home(now, f'max_iterations ({self.max_iterations}) reached')
                return self._select_after_settle(now)
            if now - self._paused_since > c.silence_limit_s:
                return self._finish(now, State.FAILED, f'{self.watchdog.describe(silent, now)}: '
                                    f'gave up after {c.silence_limit_s:g} s paused')
            return []
        if not silent:
            return None
        cmds = self._cancel_follow()
        self._resume_home = self.state == State.RETURNING_HOME
        self.req.drop()
        self._phase = 'paused'
        self._paused_since = now
        self.state = State.PAUSED
        self.message = 'paused: ' + self.watchdog.describe(silent, now)
        return cmds

    def _check_motion(self, now):
        verdict, d = self._monitor.update(now, self.robot_xy)
        if verdict is None:
            return []
        cmds = self._cancel_follow()
        if verdict == 'arrived':
            if self._phase == 'home_move':
                return cmds + self._finish(now, State.DONE, f'{self._home_reason}; back home')
            return cmds + self._arrived(now, True)
        if verdict == 'stuck':
            why = f'no progress for {self.config.progress_timeout_s:g} s ({d:.2f} m left)'
            if self._phase == 'home_move':
                self._home_last_error = why
                return cmds + self._plan_home(now)
            return cmds + self._goal_failed(now, why)
        if self._phase == 'home_move':
            self._home_last_error = 'arrival timeout'
            return cmds + self._plan_home(now)
        self.message = f'arrival timeout ({d:.2f} m left)'
        return cmds + self._arrived(now, False)

    # ---- steps --------------------------------------------------------------------------------

    def _select_after_settle(self, now):
        """Select the next goal once a map newer than now + map_settle_s arrived (bounded)."""
        if self.state != State.SELECTING:
            self.message = 'selecting the next goal'
        self.state = State.SELECTING
        self._phase = 'settle'
        self._settle_from = now
        return []

    def _request_select(self, now, clear=False):
        self.state = State.SELECTING
        self._phase = 'select'
        return SelectGoal(self.req.send('select', now), self.robot_xy, self.home_xy,
                          self.strategy, self.aoi, tuple(self._failed_unsent), clear)

    def _retry_select(self, now, why):
        self._service_failures += 1
        if self._service_failures > self.config.request_retries:
            return self._finish(now, State.FAILED, why)
        self.message = why + '; retrying'
        return self._later(now, lambda t: [self._request_select(t)])

    def _request_plan(self, now, kind, goal, tolerance_m=None):
        self._phase = kind
        tolerance_m = self.config.goal_tolerance_m if tolerance_m is None else tolerance_m
        return PlanPath(self.req.send(kind, now), self.robot_xy, goal, tolerance_m,
                        self._escape)

    def _dispatch(self, now, path, length_m, goal, weight, home):
        self._monitor = GoalMonitor(now, self.robot_xy, goal, length_m, self.config)
        self._replans = {'blocked': 0, 'drift': 0}
        self.progress.goal_xy = goal
        if not home:
            self.progress.goals.append(GoalRecord(self.progress.iteration, goal[0], goal[1],
                                                  weight))
        return self._follow(path, length_m, goal, home)

    def _follow(self, path, length_m, goal, home):
        """Send (the first segment_m of) a path; long paths go out segment by segment."""
        self._phase = 'home_move' if home else 'move'
        self.req.follow_id = rid = self.req.new_id()
        segment_m = self.config.segment_m
        self._segmented = segment_m > 0 and length_m > segment_m + self.config.arrival_tolerance_m
        return FollowPath(rid, path, goal, segment_m if self._segmented else 0.0)

    def _continued(self, now, success, path, length_m, message):
        """Send the next segment toward the same goal (no new iteration)."""
        home = self.state == State.RETURNING_HOME
        if not success:
            if home:
                self._home_last_error = f'no path home: {message}'
                return self._later(now, self._plan_home, self.config.home_retry_s)
            return self._goal_failed(now, f'no path for the next segment: {message}')
        target = self.home_xy if home else self._goal[0]
        return [self._follow(path, length_m, target, home)]

    def _arrived(self, now, reached, success=None):
        """Select next; reached marks the goal so, success (default: reached) resets failures."""
        self.message = (f'goal {self.progress.iteration} reached: selecting the next goal'
                        if reached else self.message + ': selecting the next goal')
        if reached:
            self.progress.goals[-1].reached = True
        if reached if success is None else success:
            self._consecutive_failures = 0
            self._base_failures = 0
            self._clears_used = 0
        if self.progress.iteration >= self.max_iterations:
            return self._go_home(now, f'max_iterations ({self.max_iterations}) reached')
        return self._select_after_settle(now)

    def _goal_failed(self, now, why):
        goal = self._goal[0]
        self._failed_unsent.append(goal)
        self.progress.goals_failed += 1
        self.progress.goals_blacklisted += 1
        self._consecutive_failures += 1
        if self._consecutive_failures >= self.config.max_consecutive_failures:
            return self._go_home(now, f'{self._consecutive_failures} goals failed in a row '
                                      f'(last: {why})')
        if self.progress.iteration >= self.max_iterations and self._phase == 'move':
            return self._go_home(now, f'max_iterations ({self.max_iterations}) reached')
        self.state = State.SELECTING
        self.message = f'goal ({goal[0]:.2f}, {goal[1]:.2f}) failed: {why}; selecting again'
        self._phase = 'settle'
        self._settle_from = now - self.config.map_wait_s   # the map did not change: no wait
        return []

    def _go_home(self, now, why):
        self._home_reason = why
        if not self.config.return_home:
            return self._finish(now, State.DONE, f'{why}; home return disabled')
        self._home_attempts = 0
        self._home_last_error = ''
        self._home_exact = False
        self._escape = False
        return self._resume_going_home(now)

    def _resume_going_home(self, now):
        self.state = State.RETURNING_HOME
        self.message = f'{self._home_reason}: returning home'
        return self._plan_home(now)

    def _plan_home(self, now):
        self.state = State.RETURNING_HOME
        if self._near(self.home_xy, self.config.home_tolerance_m):
            return self._finish(now, State.DONE, f'{self._home_reason}; back home')
        self._home_attempts += 1
        if self._home_attempts > self.config.max_home_attempts and not self._escape:
            # The robot got here, so there is a way out: an entrance the safety margin closes
            # once its walls are mapped a cell longer. Try it with the robot radius alone.
            self._escape = True
            self._home_attempts = self.config.max_home_attempts
            self.message = (f'{self._home_reason}: no path home with the inflation margin '
                            f'({self._home_last_error}): planning with the robot radius only')
        elif self._home_attempts > self.config.max_home_attempts:
            return self._finish(now, State.FAILED,
                                f'home unreachable after {self.config.max_home_attempts} '
                                'attempts and one with the robot radius only: '
                                f'{self._home_last_error}')
        return [self._home_plan_request(now, 'home_plan')]

    def _home_plan_request(self, now, kind):
        """Plan to the start pose itself (tolerance 0), so goal centring does not move it.

        Only when that fails (the start pose became lethal) is the plan asked again with the
        home tolerance; otherwise the robot would stop up to tolerance + arrival tolerance
        from its start.
        """
        self._home_exact = True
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
        cmds = self._cancel_follow()
        self.req.drop()
        self.state = state
        self.message = message
        self._phase = 'finishing'
        self._final = (state, message)
        if self.save_map_path:
            return cmds + [SaveMap(self.req.send('save', now), self.save_map_path)]
        return cmds + self._emit_finished(state, message, '')

    def _emit_finished(self, state, message, yaml_path):
        self._done = True
        self._phase = 'finished'
        return [Finished(state, message, yaml_path)]

    # ---- helpers ------------------------------------------------------------------------------

    def _service_failed(self, now, message):
        kind = self.req.kind
        self.req.call = None
        if kind == 'save':
            state, text = self._final
            return self._emit_finished(state, f'{text}; map not saved: {message}', '')
        self._service_failures += 1
        why = f'{SERVICE_NAMES[kind]}: {message}'
        if self._service_failures > self.config.request_retries:
            return self._finish(now, State.FAILED, f'{why} (after {self._service_failures} tries)')
        self.message = why + '; retrying'
        if kind == 'select':
            return self._later(now, lambda t: [self._request_select(t)])
        if kind == 'home_plan':
            self._home_attempts -= 1      # not the path's fault: do not spend an attempt
            return self._later(now, self._plan_home, self.config.home_retry_s)
        if kind == 'replan' and self.state == State.RETURNING_HOME:
            tolerance_m = self._home_tolerance()
            return self._later(now, lambda t: [self._request_plan(t, kind, self.home_xy,
                                                                  tolerance_m)])
        goal = self._goal[0]
        return self._later(now, lambda t: [self._request_plan(t, kind, goal)])

    def _later(self, now, fn, delay_s=None):
        self._phase = 'wait'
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

    @property
    def terminal(self):
        return self.state in TERMINAL_STATES

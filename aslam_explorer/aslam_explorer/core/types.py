"""Plain types of the exploration loop: phases, configuration, commands out, results in.

The explorer core (``explorer.py``) never talks to ROS. It receives timestamps and results as
method calls and answers with the command objects below, which the node turns into service
calls, action goals and publications. State numbers equal aslam_msgs/ExplorationStatus.
"""

from dataclasses import dataclass, field
import enum
import math

from aslam_common.params import check_fields, param, require


class State(enum.IntEnum):
    """Exploration states, numbered as the constants of aslam_msgs/ExplorationStatus."""

    IDLE = 0
    SELECTING = 1
    PLANNING = 2
    MOVING = 3
    PAUSED = 4
    RETURNING_HOME = 5
    DONE = 6
    ABORTED = 7
    FAILED = 8


TERMINAL_STATES = frozenset({State.DONE, State.ABORTED, State.FAILED})


class Phase(enum.Enum):
    """Where the exploration loop is; ``state`` is what /exploration/status publishes for it."""

    IDLE = 'idle'                         # no exploration started yet
    STARTING = 'starting'                 # waiting for the first scan, odometry, map and pose
    SETTLING = 'settling'                 # waiting for a map newer than the stop, then select
    SELECTING = 'selecting'               # SelectGoal asked (or its retry pending)
    PLANNING = 'planning'                 # PlanPath to the selected goal asked (or its retry)
    MOVING = 'moving'                     # the base drives to the goal; or its next piece is
                                          # planned (segments, re-plans)
    PAUSED = 'paused'                     # a sensor is silent: the base stopped, waiting
    RETURNING_HOME = 'returning_home'     # planning and driving back to the start pose
    DONE = 'done'                         # the run's end; Finished follows the map save
    ABORTED = 'aborted'
    FAILED = 'failed'

    @property
    def state(self):
        """The ExplorationStatus state published in this phase."""
        return PUBLISHED_STATE[self]

    @property
    def terminal(self):
        return self.state in TERMINAL_STATES


_GIVE_UP = frozenset({Phase.ABORTED, Phase.FAILED})   # cancel; a limit or a service given up
# The phases each phase can go to (every change goes through Explorer._enter). Any running
# phase can end ABORTED or FAILED; a run that ended (or none) can start again.
TRANSITIONS = {
    Phase.IDLE: {Phase.STARTING},
    Phase.STARTING: {Phase.SETTLING} | _GIVE_UP,
    Phase.SETTLING: {Phase.SELECTING, Phase.PAUSED, Phase.RETURNING_HOME, Phase.DONE}
    | _GIVE_UP,
    Phase.SELECTING: {Phase.SELECTING, Phase.PLANNING, Phase.SETTLING, Phase.PAUSED,
                      Phase.RETURNING_HOME, Phase.DONE} | _GIVE_UP,
    Phase.PLANNING: {Phase.MOVING, Phase.SETTLING, Phase.PAUSED, Phase.RETURNING_HOME,
                     Phase.DONE} | _GIVE_UP,
    Phase.MOVING: {Phase.SETTLING, Phase.SELECTING, Phase.PAUSED, Phase.RETURNING_HOME,
                   Phase.DONE} | _GIVE_UP,
    Phase.PAUSED: {Phase.SETTLING, Phase.RETURNING_HOME, Phase.DONE} | _GIVE_UP,
    Phase.RETURNING_HOME: {Phase.RETURNING_HOME, Phase.PAUSED, Phase.DONE} | _GIVE_UP,
    Phase.DONE: {Phase.STARTING},
    Phase.ABORTED: {Phase.STARTING},
    Phase.FAILED: {Phase.STARTING},
}


PUBLISHED_STATE = {
    Phase.IDLE: State.IDLE, Phase.STARTING: State.PAUSED, Phase.SETTLING: State.SELECTING,
    Phase.SELECTING: State.SELECTING, Phase.PLANNING: State.PLANNING,
    Phase.MOVING: State.MOVING, Phase.PAUSED: State.PAUSED,
    Phase.RETURNING_HOME: State.RETURNING_HOME, Phase.DONE: State.DONE,
    Phase.ABORTED: State.ABORTED, Phase.FAILED: State.FAILED,
}


class FollowCode(enum.IntEnum):
    """Result codes of the base's FollowPath action (aslam_msgs/FollowPath result)."""

    SUCCEEDED = 0
    BLOCKED = 1
    CANCELLED = 2
    LINK_LOST = 3
    DELIVERY_FAILED = 4
    TIMEOUT = 5
    REJECTED = 6


# The base could not get there: the goal itself is the problem, so it is blacklisted.
GOAL_FAULT_CODES = frozenset({FollowCode.BLOCKED, FollowCode.TIMEOUT})


STRATEGIES = ('paper', 'nearest', 'explore_lite', 'info_gain', 'aslam')   # aslam_frontier's
@dataclass(frozen=True)
class ExplorerConfig:
    """Tuning of the loop; times are ROS time (simulated seconds in simulation)."""

    max_iterations: int = param(
        50, "goals dispatched before returning home (the paper's k); a change applies to the "
        'running exploration too', low=1, runtime=True)
    strategy: str = param(
        'paper', 'goal-selection strategy passed to the frontier node; a change applies to the '
        'next SelectGoal of the running exploration too', choices=STRATEGIES, runtime=True)
    arrival_tolerance_m: float = param(
        0.3, 'robot pose (SLAM) this close to the goal counts as arrived', unit='m', gt=0.0)
    goal_tolerance_m: float = param(
        0.25, 'the planner may end the path this close to the goal', unit='m', low=0.0)
    nominal_speed_mps: float = param(
        0.25, 'expected base speed, sets the per-goal arrival timeout', unit='m/s', gt=0.0)
    arrival_timeout_factor: float = param(
        3.0, 'arrival timeout = factor * path length / nominal speed', gt=0.0)
    arrival_timeout_min_s: float = param(
        20.0, 'lower bound of the arrival timeout', unit='s', low=0.0)
    arrival_timeout_max_s: float = param(
        300.0, 'upper bound of the arrival timeout', unit='s', low=0.0)
    progress_timeout_s: float = param(
        30.0, 'no approach to the goal and no advance along the path for this long: goal '
        'blacklisted', unit='s', gt=0.0)
    progress_min_m: float = param(
        0.1, 'approach to the goal, or advance along the path, that counts as progress',
        unit='m', low=0.0)
    scan_silence_s: float = param(3.0, 'no /scan for this long: pause', unit='s', gt=0.0)
    odom_silence_s: float = param(
        10.0, 'no /odom for this long: pause (LoRa telemetry is ~1-2 Hz)', unit='s', gt=0.0)
    pose_silence_s: float = param(
        5.0, 'no robot pose (slam/pose or /tf map→odom with /odom) for this long: pause',
        unit='s', gt=0.0)
    map_to_odom_silence_s: float = param(
        4.0, 'no map→odom on /tf for this long: pause (SLAM stopped correcting; the pose from '
        '/odom and the last map→odom would go stale); watched once seen; 0 = off', unit='s',
        low=0.0)
    map_silence_s: float = param(
        10.0, 'no /map for this long while the robot travelled map_silence_travel_m since the '
        'last one: pause (SLAM publishes /map only when it changed, so a still robot is not '
        'silence); 0 = off', unit='s', low=0.0)
    map_silence_travel_m: float = param(
        1.0, 'odometry travel since the last /map that makes its silence count (>= 2 map '
        'updates of the SLAM)', unit='m', low=0.0)
    base_silence_s: float = param(
        20.0, 'no /base/status for this long: pause (base driver gone); watched once seen; '
        '0 = off', unit='s', low=0.0)
    silence_limit_s: float = param(
        60.0, 'paused for this long: the exploration fails; a change applies to a pause under '
        'way', unit='s', low=0.0, runtime=True, gt=0.0)
    slam_degraded_pause_s: float = param(
        10.0, 'SLAM DEGRADED (/slam/status) this long counts as lost: pause and re-localise '
        '(0 = only LOST pauses)', unit='s', low=0.0)
    relocalise_wait_s: float = param(
        3.0, 'SLAM lost: the base stopped, wait this long before moving to re-localise',
        unit='s', low=0.0)
    relocalise_turn_rad: float = param(
        1.0, 'then turn in place by this much (a FollowPath to the same spot with a new '
        'heading; 0 = no turn)', unit='rad', low=0.0)
    relocalise_back_max_m: float = param(
        3.0, 'then drive back to the last well-localised pose if it is this close (0 = never)',
        unit='m', low=0.0)
    relocalise_limit_s: float = param(
        60.0, 'not re-localised after this long: the exploration fails', unit='s', gt=0.0)
    startup_timeout_s: float = param(
        60.0, 'first scan, odometry, map and pose must arrive within this; a change applies to '
        'a start under way', unit='s', low=0.0, runtime=True, gt=0.0)
    request_timeout_s: float = param(
        15.0, 'answer time allowed to a service call', unit='s', gt=0.0)
    request_retries: int = param(
        3, 'retries of a service that does not answer before failing', low=0)
    retry_delay_s: float = param(
        1.0, 'pause before asking again after a failure', unit='s', low=0.0)
    max_consecutive_failures: int = param(
        8, 'goals failing in a row before the robot goes home', low=1)
    max_blacklist_clears: int = param(
        2, 'times the blacklist is cleared when only blacklisted goals remain', low=0)
    max_home_attempts: int = param(3, 'path attempts to the start pose before failing', low=1)
    home_tolerance_m: float = param(
        0.35, 'this close to the start pose counts as home', unit='m', gt=0.0)
    home_retry_s: float = param(
        5.0, 'wait between attempts to plan home, so the map can settle', unit='s', low=0.0)
    revisit_radius_m: float = param(
        0.25, 'a new goal this close to a goal reached before (or left once its frontier was '
        'seen) is refused (it is still a frontier, so not observable from there); 0 = off',
        unit='m', low=0.0)
    segment_m: float = param(
        6.0, 'paths longer than this go to the base in pieces of this length, each planned '
        'from the fresh SLAM pose, so odometry drift stays small; 0 = off', unit='m', low=0.0)
    return_home: bool = param(
        True, 'drive back to the start pose when exploration ends; a change applies when the '
        'running exploration next decides to end', runtime=True)
    map_settle_s: float = param(
        1.0, 'after arrival, wait for a map this much newer before selecting (>= the slam map '
        "period: the view from the stop, not the drive's last keyframe)", unit='s', low=0.0)
    map_wait_s: float = param(
        3.0, 'never wait longer than this for that map', unit='s', low=0.0)
    save_timeout_s: float = param(
        30.0, 'answer time allowed to slam/save_map', unit='s', gt=0.0)
    replan_on_blocked: bool = param(
        True, 'while moving, re-plan to the same goal when the latest /map puts a lethal cell '
        '(robot radius + inflation margin) on the rest of the path; no path: the goal counts '
        'as unreachable')
    max_replans_per_goal: int = param(
        5, 'cap of those re-plans per goal (each new path costs LoRa airtime)', low=0)
    replan_check_period_s: float = param(
        1.0, 'check the rest of the path against /map at most this often', unit='s', low=0.0)
    replan_deviation_m: float = param(
        0.12, 'while moving, re-plan to the same goal when the SLAM pose is this far off the '
        'path the base follows in odom (slip drift; a budget of max_replans_per_goal of its '
        'own); 0 = off', unit='m', low=0.0)
    seen_stop_m: float = param(
        1.5, 'this close to a goal whose frontier the latest /map has seen (at most 5 frontier '
        'cells left within 1 m of its candidate cell), stop and select the next goal instead '
        'of driving the last stretch there and back; 0 = off', unit='m', low=0.0)
    scan_guard: bool = param(
        True, 'while moving, check every scan against the corridor of the path just ahead: a '
        'return there that the /map does not explain (a person stepping in) stops the base at '
        'once (one CANCEL frame); it goes on with a new path once the corridor is clear')
    guard_lookahead_m: float = param(
        1.0, 'length of that corridor along the path from the robot', unit='m', gt=0.0)
    guard_margin_m: float = param(
        0.2, 'corridor half-width = robot_radius_m + this (a person walking in at 1 m/s '
        'during the reaction time)', unit='m', low=0.0)
    guard_near_m: float = param(
        0.5, 'also stop for something that moved in (a return on a free map cell) this close '
        'to the robot (robot_radius_m + this from its centre) anywhere ahead of it, not only '
        'on the path: someone walking at the robot from the side at 1 m/s is there before it '
        'stops from nearer', unit='m', low=0.0)
    guard_explained_m: float = param(
        0.1, 'a return this close to an occupied /map cell is a mapped wall (the planner keeps '
        'the path off it), not an obstruction', unit='m', low=0.0)
    guard_min_returns: int = param(
        3, 'returns in the corridor that make an obstruction (fewer: noise)', low=1)
    guard_clear_s: float = param(
        0.5, 'corridor clear in every scan for this long: re-plan from the fresh pose and go on',
        unit='s', low=0.0)
    guard_wait_s: float = param(
        5.0, 'still obstructed after this long stopped: re-plan anyway (the map may hold the '
        'obstacle by then; a budget of max_replans_per_goal of its own, then the goal fails)',
        unit='s', gt=0.0)
    guard_memory_s: float = param(
        10.0, 'cells where returns obstructed the path are not explained by the /map for this '
        'long after (a person standing still is mapped within seconds, yet still a person)',
        unit='s', low=0.0)
    robot_radius_m: float = param(
        0.25, 'robot radius of the blocked-path check (lethal = radius + margin, as the '
        "planner's; set from the robot YAML)", unit='m', low=0.0)
    inflation_margin_m: float = param(
        0.04, "inflation margin of the blocked-path check (as the planner's; set from the "
        'robot YAML)', unit='m', low=0.0)

    def validate(self):
        """Raise ParameterError naming the first parameter that is out of range; return self.

        The ranges of every field are checked here too, so a config built in code (tests,
        the harness) is held to the same rules as one built from ROS parameters.
        """
        check_fields(self)
        require(self.arrival_timeout_max_s >= self.arrival_timeout_min_s,
                'arrival_timeout_max_s', 'must be >= arrival_timeout_min_s')
        return self


# ---- commands: what the core asks the node to do -------------------------------------------

@dataclass(frozen=True)
class SelectGoal:
    """Call the frontier node's SelectGoal service."""

    request_id: int
    robot_xy: tuple
    home_xy: tuple
    strategy: str
    aoi: tuple | None                     # (x_min, x_max, y_min, y_max) or None = node default
    failed_goals: tuple = ()              # goals to blacklist before selecting
    clear_blacklist: bool = False


@dataclass(frozen=True)
class PlanPath:
    """Call the planner's PlanPath service from the robot's pose to goal_xy."""

    request_id: int
    start_xy: tuple
    goal_xy: tuple
    tolerance_m: float
    escape: bool = False          # lethal = robot radius only: the last way home


@dataclass(frozen=True)
class FollowPath:
    """Send a FollowPath goal to the base; path is the planner's answer, opaque to the core."""

    request_id: int
    path: object
    goal_xy: tuple
    max_length_m: float = 0.0             # send only this much of the path (0 = all of it)


@dataclass(frozen=True)
class RelocaliseMove:
    """A FollowPath path made by the core (re-localising): map-frame points, final heading."""

    points_xy: tuple
    final_yaw: float = None


@dataclass(frozen=True)
class CancelFollow:
    """Cancel the FollowPath goal in flight, if any (the base stops)."""


@dataclass(frozen=True)
class SaveMap:
    """Call SLAM's SaveMap service with this output prefix."""

    request_id: int
    path: str


@dataclass(frozen=True)
class GoalDispatched:
    """A new goal went to the base: publish /goal_pose and log the iteration line."""

    iteration: int
    goal_xy: tuple
    weight: float
    home: bool


@dataclass(frozen=True)
class Finished:
    """Exploration ended: complete the Explore action with this result."""

    state: State
    message: str
    map_yaml_path: str = ''


# ---- status snapshot -----------------------------------------------------------------------

@dataclass
class GoalRecord:
    """One dispatched goal, for reports."""

    iteration: int
    x: float
    y: float
    weight: float
    reached: bool = False
    home: bool = False
    seen_from_m: float = -1.0            # left this close once its frontier was seen (-1: not)


@dataclass
class Progress:
    """Counters the node publishes on /exploration/status and in the action feedback."""

    iteration: int = 0
    distance_m: float = 0.0
    goal_xy: tuple = (math.nan, math.nan)
    goals_blacklisted: int = 0            # goals sent to the frontier blacklist since a clear
    goals_failed: int = 0                 # goals abandoned so far
    replans: int = 0                      # re-plans because the map blocked the path
    obstructions: int = 0                 # stops for a scan return in the path's corridor
    goals_seen_early: int = 0             # goals left near the end once their frontier was seen
    goals: list = field(default_factory=list)

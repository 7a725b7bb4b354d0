"""Plain types of the exploration loop: states, configuration, commands out, results in.

The explorer core (``explorer.py``) never talks to ROS. It receives timestamps and results as
method calls and answers with the command objects below, which the node turns into service
calls, action goals and publications. State numbers equal aslam_msgs/ExplorationStatus.
"""

from dataclasses import dataclass, field, fields
import enum
import math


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


@dataclass(frozen=True)
class ExplorerConfig:
    """Tuning of the loop; times are ROS time (simulated seconds in simulation)."""

    max_iterations: int = 50              # paper's k: goals dispatched before going home
    strategy: str = 'paper'
    arrival_tolerance_m: float = 0.3      # odometry this close to the goal = arrived
    goal_tolerance_m: float = 0.25        # planner may end this close to the goal
    nominal_speed_mps: float = 0.25       # expected base speed, for the arrival timeout
    arrival_timeout_factor: float = 3.0   # allowed time = factor * path length / speed ...
    arrival_timeout_min_s: float = 20.0   # ... but at least this ...
    arrival_timeout_max_s: float = 300.0  # ... and at most this
    progress_timeout_s: float = 30.0      # no approach / advance along the path = stuck
    progress_min_m: float = 0.1           # approach or advance that counts as progress
    scan_silence_s: float = 3.0           # no /scan for this long: pause
    odom_silence_s: float = 10.0          # no /odom for this long: pause (LoRa telemetry ~1 Hz)
    pose_silence_s: float = 5.0           # no robot pose (SLAM) for this long: pause
    map_silence_s: float = 0.0            # no /map for this long: pause (0 = off: SLAM
                                          # publishes /map only when it changed)
    silence_limit_s: float = 60.0         # paused for this long: fail
    startup_timeout_s: float = 60.0       # first scan/odom/map/pose must arrive within this
    request_timeout_s: float = 15.0       # a service call or action goal answer
    request_retries: int = 3              # retries of a service that fails to answer
    retry_delay_s: float = 1.0            # pause before re-asking after a failure
    max_consecutive_failures: int = 8     # goals failing in a row before giving up on them
    max_blacklist_clears: int = 2         # re-select with a cleared blacklist before going home
    max_home_attempts: int = 3
    home_tolerance_m: float = 0.35        # this close to the start pose = home
    home_retry_s: float = 5.0             # wait between attempts home (the map may settle)
    revisit_radius_m: float = 0.25        # a new goal this close to a reached or seen one: no
    segment_m: float = 6.0                # longer paths go to the base in pieces this long,
                                          # re-planned with a fresh pose (odometry drift)
    return_home: bool = True
    map_settle_s: float = 1.0             # after arrival, wait for a map this much newer (>= the
                                          # slam map period: not one of the drive's keyframes,
                                          # but the view from the stop) ...
    map_wait_s: float = 3.0               # ... but never longer than this
    save_timeout_s: float = 30.0
    replan_on_blocked: bool = True        # re-plan while moving when the map blocks the path
    max_replans_per_goal: int = 5         # cap of those re-plans per goal (LoRa airtime)
    replan_check_period_s: float = 1.0    # check the path against /map at most this often
    replan_deviation_m: float = 0.12      # SLAM pose this far off the path followed (slip
                                          # drift the base follows blind): re-plan (0 = off)
    seen_stop_m: float = 1.5              # this close to a goal whose frontier the map has
                                          # seen: stop and select the next one (0 = off)
    robot_radius_m: float = 0.25          # as the planner's: lethal = radius + margin
    inflation_margin_m: float = 0.04

    def validate(self):
        """Raise ValueError naming the first parameter that is out of range."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or f.name == 'strategy':
                continue
            if not math.isfinite(value) or value < 0:
                raise ValueError(f'parameter {f.name} must be a finite number >= 0, got {value}')
        positive = ('max_iterations', 'arrival_tolerance_m', 'nominal_speed_mps',
                    'arrival_timeout_factor', 'progress_timeout_s', 'scan_silence_s',
                    'odom_silence_s', 'pose_silence_s', 'silence_limit_s', 'startup_timeout_s',
                    'request_timeout_s', 'max_consecutive_failures', 'max_home_attempts',
                    'save_timeout_s', 'home_tolerance_m')
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f'parameter {name} must be > 0, got {getattr(self, name)}')
        if self.arrival_timeout_max_s < self.arrival_timeout_min_s:
            raise ValueError('parameter arrival_timeout_max_s must be >= arrival_timeout_min_s')
        if not self.strategy:
            raise ValueError('parameter strategy must not be empty')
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
    goals_seen_early: int = 0             # goals left near the end once their frontier was seen
    goals: list = field(default_factory=list)

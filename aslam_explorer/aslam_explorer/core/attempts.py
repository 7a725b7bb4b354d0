"""What the exploration loop is in the middle of: the goal being driven to, the run home.

Plain mutable records, one per goal attempt and one per home run; the state machine
(``explorer.py``) creates them and they hold no logic beyond counting re-plans.
"""

from dataclasses import dataclass, field
import math

REPLAN_KINDS = ('blocked', 'drift', 'obstructed')


@dataclass
class GoalAttempt:
    """One target from its selection until it is reached, left or given up.

    For a selected goal: its position and weight from SelectGoal; from dispatch on, the path
    length, the dispatch time, the progress monitor and the re-plans spent on it. During the
    home run each path home is an attempt of its own toward the start pose (``home``).
    """

    goal_xy: tuple = None
    weight: float = 0.0
    home: bool = False
    dispatched_at: float = math.nan       # when its first path went to the base
    path_length_m: float = 0.0            # of the path dispatched first
    monitor: object = None                # monitors.GoalMonitor once dispatched
    segmented: bool = False               # the piece in flight is not the whole path
    replans: dict = field(default_factory=lambda: dict.fromkeys(REPLAN_KINDS, 0))
    hold: object = None                   # Hold while stopped for something in the scan


@dataclass
class Hold:
    """The base stopped because a live scan return lay in the corridor of the path ahead.

    ``since``: when it was stopped; ``clear_since``: since when every scan found the corridor
    clear (None while obstructed); ``where``: the last return found there (map frame).
    """

    since: float
    where: tuple
    clear_since: float = None


@dataclass
class HomeRun:
    """The drive back to the start pose: why, how many path attempts, the last error.

    ``exact``: the path asked last goes to the start pose itself (tolerance 0); only when that
    fails is it asked again within the home tolerance. ``escape``: the attempts with the
    inflation margin are spent; home is planned with the robot radius alone (the last try).
    ``waits``: times the scan guard's re-plans home were spent (people in the way); the first
    max_home_attempts of them do not count as path attempts.
    """

    active: bool = False
    reason: str = ''
    attempts: int = 0
    last_error: str = ''
    exact: bool = False
    escape: bool = False
    waits: int = 0                # rounds of waiting out an obstructed path home

"""State records of the host link: its configuration, a path in transit, a pending command."""

from collections import deque
from dataclasses import dataclass, field

from . import messages as m

TERMINAL_STATES = (m.PATH_DONE, m.PATH_BLOCKED, m.PATH_CANCELLED, m.PATH_FAILED)


@dataclass
class LinkConfig:
    """Host link settings (times in seconds, speeds in m/s and rad/s)."""

    max_packet: int = 58
    telemetry_period_s: float = 1.0
    command_timeout_s: float = 1.0
    keepalive_period_s: float = 0.45
    link_timeout_s: float = 3.0
    ack_timeout_s: float = 0.0          # 0: from the time on air of the reply
    turnaround_s: float = 0.05          # base firmware latency before it answers
    max_retries: int = 12
    backoff: float = 1.5
    backoff_cap: float = 8.0
    jitter: float = 0.2
    hello_retry_s: float = 1.0
    tx_queue_s: float = 0.25            # how far ahead frames may be queued in the module
    velocity_share: float = 0.5         # share of the duty-cycle budget for VELOCITY frames
    velocity_hold_s: float = 0.5        # a VELOCITY stays valid this long after the next slot
    max_speed_mps: float = 0.5
    max_wz_radps: float = 1.0
    goal_tolerance_m: float = 0.05
    wheel_every: int = 0

    def __post_init__(self):
        if not 40 <= self.max_packet <= 255:
            raise ValueError(f'max_packet must be 40..255, got {self.max_packet}')
        if not 0 < self.keepalive_period_s < self.command_timeout_s:
            raise ValueError('keepalive_period must be > 0 and < command_timeout')


@dataclass
class PathTransfer:
    """One path on its way to the base and then being followed."""

    path_id: int
    chunks: list
    speed_mps: float
    state: int = m.PATH_SENDING
    reason: int = m.REASON_NONE
    acked: set = field(default_factory=set)
    burst: deque = field(default_factory=deque)
    deadline_s: float | None = None
    tries: int = 0
    copies: int = 1
    waypoint_index: int = 0
    started_s: float = 0.0
    delivered_s: float | None = None

    @property
    def waypoint_count(self):
        return self.chunks[0].total_waypoints

    @property
    def missing(self):
        return [i for i in range(len(self.chunks)) if i not in self.acked]


@dataclass
class PendingCommand:
    msg: object
    due_s: float
    tries: int = 0
    waiting: bool = False

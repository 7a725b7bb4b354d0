"""How a finished path transfer ends a follow_path goal: result code and message (no rclpy).

The codes are aslam_msgs/FollowPath's result constants; the base_driver node and the batch
runner (aslam_eval.batch) both map a finished PathTransfer with ``result_code``.
"""

from aslam_lora_protocol import messages as m

SUCCEEDED, BLOCKED, CANCELLED, LINK_LOST, DELIVERY_FAILED, TIMEOUT, REJECTED = range(7)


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

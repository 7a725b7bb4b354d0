"""core.follow: a cancelled goal's CANCEL goes out once more when it is not acknowledged soon."""

from types import SimpleNamespace

from aslam_base_lora.core import follow
from aslam_lora_protocol import messages as m


class FakeLink:
    """The HostLink surface check_goal uses; counts the CANCELs queued."""

    def __init__(self):
        self.cancels = []
        self.link_up = True
        self.cfg = SimpleNamespace(link_timeout_s=3.0)

    def cancel_path(self, now):
        self.cancels.append(now)


def goal():
    path = SimpleNamespace(state=m.PATH_FOLLOWING, path_id=7, waypoint_index=0,
                           waypoint_count=5, acked={0}, chunks=[0], delivered_s=0.0,
                           started_s=0.0, speed_mps=0.3)
    return follow.FollowGoal(path, timeout_s=100.0)


CFG = SimpleNamespace(path_refresh_m=0.0)


def test_an_unacknowledged_cancel_is_sent_once_more_then_left_to_the_link():
    g, link = goal(), FakeLink()
    follow.check_goal(g, link, CFG, 1.0, True, [], [])
    assert link.cancels == [1.0]
    follow.check_goal(g, link, CFG, 1.0 + 0.5 * follow.CANCEL_REPEAT_S, True, [], [])
    assert link.cancels == [1.0]
    t = 1.0 + follow.CANCEL_REPEAT_S + 1e-9
    follow.check_goal(g, link, CFG, t, True, [], [])
    assert link.cancels == [1.0, t] and follow.CANCEL_COPIES == 2
    for k in range(2, 10):                           # no more: the link's retries take over
        follow.check_goal(g, link, CFG, 1.0 + k * follow.CANCEL_REPEAT_S, True, [], [])
    assert len(link.cancels) == follow.CANCEL_COPIES


def test_an_acknowledged_cancel_is_not_repeated():
    g, link = goal(), FakeLink()
    follow.check_goal(g, link, CFG, 1.0, True, [], [])
    g.path.state, g.path.reason = m.PATH_CANCELLED, m.REASON_CANCELLED   # the ACK came
    check = follow.check_goal(g, link, CFG, 1.5, True, [], [])
    assert link.cancels == [1.0] and check.finish[0] == follow.CANCELLED

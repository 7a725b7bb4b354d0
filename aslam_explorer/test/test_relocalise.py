"""SLAM says LOST: the base stops, the status says why, the robot re-localises, resumes on OK.

Issue 21 (honest uncertainty): mapping on a bad pose is the failure to avoid, so the explorer
must not drive on to new goals while the SLAM (aslam_slam core/health.py) does not trust its
pose: stop, wait, turn in place, go back to the last well-localised pose.
"""

import math

from aslam_explorer.core.relocalise import Relocalisation
from aslam_explorer.core.types import ExplorerConfig, RelocaliseMove, State
from aslam_explorer.harness import Harness


def _lost_while_moving(**overrides):
    h = Harness(goals=[(8.0, 0.0)], speed_mps=0.5, arrival_timeout_max_s=500.0, **overrides)
    h.slam = ('OK', '')
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING and h.robot[0] > 2.0)
    good_xy = tuple(h.robot)
    h.slam = ('LOST', 'inconsistent')
    h.run(until=lambda h: h.ex.state == State.PAUSED)
    # the last pose fed while the SLAM said OK (the step the state changed)
    assert math.dist(h.ex.slam.last_good, good_xy) <= 0.5 * h.dt + 1e-9
    return h, h.ex.slam.last_good


def test_lost_stops_the_base_and_says_why_then_turns_and_goes_back():
    h, good_xy = _lost_while_moving(relocalise_wait_s=2.0, relocalise_turn_rad=1.0)
    assert h.cancels == 1 and h.follow is None
    assert 'SLAM LOST (inconsistent)' in h.ex.message and 'base stopped' in h.ex.message
    assert 're-localising: waiting' in h.ex.message
    paused_at, follows, dispatched = h.t, len(h.follows), len(h.dispatched)
    # the robot drifted 1 m on (odometry-tracked) before the SLAM noticed
    h.robot[0] += 1.0
    h.run(until=lambda h: len(h.follows) > follows)
    assert 2.0 <= h.t - paused_at <= 2.0 + 3 * h.dt
    turn = h.follows[-1]
    assert isinstance(turn.path, RelocaliseMove) and turn.path.final_yaw is not None
    assert turn.goal_xy == tuple(h.robot)               # in place, a new heading
    h.run(until=lambda h: len(h.follows) > follows + 1)
    back = h.follows[-1]
    assert back.goal_xy == good_xy and back.path.points_xy[-1] == good_xy
    assert 'going back to the last well-localised pose' in h.ex.message
    h.run(until=lambda h: h.follow is None and 'holding still' in h.ex.message)
    assert math.dist(h.robot, good_xy) < 1e-6
    assert len(h.dispatched) == dispatched and not h.selects[1:]   # no goal while lost
    # SLAM OK again: exploring resumes (the interrupted goal is selected again)
    h.slam = ('OK', '')
    h.run(until=lambda h: len(h.selects) > 1)
    assert 'SLAM re-localised after' in h.ex.message
    assert h.run().state == State.DONE
    assert all(not s.failed_goals for s in h.selects)


def test_not_relocalised_within_the_limit_fails_with_a_clear_status():
    h, _ = _lost_while_moving(relocalise_limit_s=15.0)
    result = h.run()
    assert result.state == State.FAILED
    assert 'SLAM LOST (inconsistent): not re-localised within 15 s' in result.message
    assert h.follow is None


def test_degraded_long_enough_pauses_too_and_short_degraded_does_not():
    h = Harness(goals=[(8.0, 0.0)], speed_mps=0.5, slam_degraded_pause_s=4.0,
                arrival_timeout_max_s=500.0)
    h.slam = ('OK', '')
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING)
    h.slam = ('DEGRADED', 'ambiguous')
    t0 = h.t
    h.run(until=lambda h: h.t > t0 + 3.0)
    assert h.ex.state == State.MOVING
    h.run(until=lambda h: h.ex.state == State.PAUSED)
    assert 3.9 <= h.t - t0 <= 4.0 + 2 * h.dt
    assert 'SLAM DEGRADED (ambiguous)' in h.ex.message
    h.slam = ('OK', '')
    assert h.run().state == State.DONE


def test_callers_that_never_feed_the_slam_state_are_not_paused():
    h = Harness(goals=[(3.0, 0.0)])
    h.start()
    assert h.run().state == State.DONE
    assert not h.ex.slam.fed and h.ex.relocalising is None


def test_relocalisation_skips_moves_it_cannot_make():
    c = ExplorerConfig(relocalise_wait_s=1.0, relocalise_turn_rad=0.0,
                       relocalise_back_max_m=2.0)
    r = Relocalisation(0.0, c)
    ids = iter(range(1, 10))
    assert r.next_move(0.5, (0.0, 0.0), 0.0, (5.0, 0.0), lambda: next(ids)) is None
    # no turn configured, last good pose too far: straight to holding still
    assert r.next_move(1.0, (0.0, 0.0), 0.0, (5.0, 0.0), lambda: next(ids)) is None
    assert r.step == 'hold'

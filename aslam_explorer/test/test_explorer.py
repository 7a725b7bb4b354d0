"""The exploration state machine without ROS: the normal loop and every fault it must survive."""

import dataclasses
import math

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from aslam_explorer.core.explorer import Explorer
from aslam_explorer.core.types import TRANSITIONS, ExplorerConfig, FollowCode, State
from aslam_explorer.harness import Harness


@pytest.fixture(autouse=True, scope='module')
def only_listed_transitions():
    """Every phase change made in these tests is one of core/types.py's TRANSITIONS."""
    enter = Explorer._enter

    def checked(self, phase, message=None):
        assert phase in TRANSITIONS[self.phase], f'{self.phase.name} -> {phase.name}'
        enter(self, phase, message)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Explorer, '_enter', checked)
        yield


def test_normal_loop_visits_goals_then_returns_home_and_is_done():
    h = Harness(goals=[(2.0, 0.0), (2.0, 2.0)])
    h.start()
    result = h.run()
    assert result.state == State.DONE
    assert 'no frontier left' in result.message and 'back home' in result.message
    assert h.ex.progress.iteration == 2
    assert [(g.x, g.y, g.reached) for g in h.ex.progress.goals] == [
        (2.0, 0.0, True), (2.0, 2.0, True)]
    assert math.dist(h.robot, (0.0, 0.0)) <= h.ex.config.arrival_tolerance_m
    # 2 m + 2 m out, about sqrt(8) m back (arrival within tolerance ends each leg early)
    assert 5.0 < h.ex.progress.distance_m < 2 + 2 + math.sqrt(8) + 1e-6
    assert [d.home for d in h.dispatched] == [False, False, True]
    assert h.selects[0].robot_xy == (0.0, 0.0) and h.selects[0].home_xy == (0.0, 0.0)
    assert all(not s.failed_goals for s in h.selects)


def test_state_numbers_equal_the_exploration_status_constants():
    from aslam_msgs.msg import ExplorationStatus
    for state in State:
        assert getattr(ExplorationStatus, state.name) == state.value


def test_follow_codes_equal_the_action_constants():
    from aslam_msgs.action import FollowPath
    for code in FollowCode:
        assert getattr(FollowPath.Result, code.name) == code.value


def test_unreachable_goal_is_blacklisted_and_the_next_one_is_taken():
    h = Harness(goals=[(5.0, 5.0), (2.0, 0.0)])
    h.plan_policy = lambda cmd: ((False, 0.0, 'goal in an obstacle') if cmd.goal_xy == (5.0, 5.0)
                                 else (True, math.dist(cmd.start_xy, cmd.goal_xy), ''))
    h.start()
    result = h.run()
    assert result.state == State.DONE
    assert h.selects[1].failed_goals == ((5.0, 5.0),)
    assert h.selects[2].failed_goals == ()      # sent once; the frontier node keeps it
    assert h.ex.progress.iteration == 1 and h.ex.progress.goals_failed == 1
    assert h.ex.progress.goals[0].x == 2.0


def test_blocked_base_blacklists_the_goal_and_exploration_goes_on():
    h = Harness(goals=[(2.0, 0.0), (0.0, 2.0)])
    h.base = 'blocked'
    h.start()
    h.run(until=lambda h: len(h.selects) == 2)
    assert h.selects[1].failed_goals == ((2.0, 0.0),)
    assert h.ex.state == State.SELECTING
    h.base = 'follow'
    assert h.run().state == State.DONE
    assert [g.reached for g in h.ex.progress.goals] == [False, True]


def test_no_progress_times_out_cancels_the_base_and_blacklists():
    h = Harness(goals=[(2.0, 0.0)], progress_timeout_s=5.0)
    h.base = 'stuck'
    h.start()
    h.run(until=lambda h: len(h.selects) == 2)
    assert h.cancels == 1
    assert h.selects[1].failed_goals == ((2.0, 0.0),)
    assert 5.0 < h.t < 7.5
    assert 'no progress' in h.ex.message or h.ex.state == State.SELECTING


def test_advance_along_a_detour_is_progress_and_its_end_is_not():
    """A path around a shelf leads away from the goal: the robot is not stuck while it advances.

    The base here drives nowhere near the goal (the straight-line distance never shrinks); the
    node reports the robot's advance along the followed path instead.
    """
    h = Harness(goals=[(2.0, 0.0)], progress_timeout_s=5.0)
    h.base = 'stuck'
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING)
    t0, along = h.t, 0.0
    while h.t < t0 + 12.0:                          # 12 s of advance at 0.2 m/s
        along += 0.02
        h.ex.on_path_progress(h.t, along)
        h.step()
    assert h.ex.state == State.MOVING and len(h.selects) == 1 and h.cancels == 0
    h.run(until=lambda h: len(h.selects) == 2)      # the advance stops: stuck after 5 s
    assert 4.0 < h.t - (t0 + 12.0) < 7.5           # advance counts in 0.1 m steps
    assert h.selects[1].failed_goals == ((2.0, 0.0),)
    # a new path (request id) starts the advance over: its first report is no progress
    h2 = Harness(goals=[(2.0, 0.0)], progress_timeout_s=5.0)
    h2.base = 'stuck'
    h2.start()
    h2.run(until=lambda h: h.ex.state == State.MOVING)
    h2.ex.on_path_progress(h2.t, 50.0)
    h2.run(until=lambda h: len(h.selects) == 2)
    assert h2.selects[1].failed_goals == ((2.0, 0.0),) and h2.t < 7.5


def test_distance_along_path_is_the_arc_length_to_the_nearest_point():
    from aslam_explorer.core.blocked import distance_along_path
    path = [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)]
    assert distance_along_path(path, (2.0, 0.3)) == pytest.approx(2.0)
    assert distance_along_path(path, (4.5, 1.0)) == pytest.approx(5.0)   # second leg
    assert distance_along_path(path, (-3.0, -4.0)) == pytest.approx(0.0)
    assert distance_along_path(path, (9.0, 9.0)) == pytest.approx(7.0)   # past the end
    assert distance_along_path([(1.0, 1.0)], (1.0, 2.0)) == 0.0
    assert distance_along_path([], (0.0, 0.0)) == 0.0


def test_arrival_timeout_moves_on_without_blacklisting():
    h = Harness(goals=[(4.0, 0.0), (0.0, 1.0)], arrival_timeout_min_s=10.0,
                arrival_timeout_max_s=10.0, progress_timeout_s=100.0)
    h.base = 'slow'
    h.start()
    h.run(until=lambda h: len(h.selects) == 2)
    assert 10.0 < h.t < 12.0
    assert h.cancels == 1 and h.selects[1].failed_goals == ()
    assert h.ex.progress.goals[0].reached is False


def test_lidar_silence_pauses_stops_the_base_and_resumes():
    h = Harness(goals=[(4.0, 0.0)])
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING)
    h.sensors['scan'] = False
    h.run(until=lambda h: h.ex.state == State.PAUSED)
    assert 'LiDAR (/scan) silent' in h.ex.message
    assert h.cancels == 1 and h.follow is None
    paused_at = h.t
    h.run(until=lambda h: h.t > paused_at + 10)
    assert h.ex.state == State.PAUSED
    h.sensors['scan'] = True
    assert h.run().state == State.DONE
    # the interrupted goal was selected again (it is still a frontier), not blacklisted
    assert all(not s.failed_goals for s in h.selects)


@pytest.mark.parametrize('sensor, name', [('scan', 'LiDAR (/scan)'), ('odom', 'odometry (/odom)'),
                                          ('pose', 'SLAM pose'), ('map', 'map (/map)')])
def test_silence_beyond_the_limit_fails_with_a_clear_message(sensor, name):
    h = Harness(goals=[(40.0, 0.0)], silence_limit_s=20.0, scan_silence_s=3.0,
                odom_silence_s=3.0, map_silence_s=3.0, arrival_timeout_max_s=500.0)
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING)
    h.sensors[sensor] = False
    result = h.run()
    assert result.state == State.FAILED
    assert name in result.message and 'gave up after 20 s' in result.message


def test_no_sensor_at_start_fails_after_the_startup_timeout():
    h = Harness(startup_timeout_s=10.0)
    h.sensors['scan'] = False
    h.start()
    assert h.ex.state == State.PAUSED
    result = h.run()
    assert result.state == State.FAILED and 'LiDAR (/scan)' in result.message
    assert 10.0 < h.t < 11.0 and not h.selects


def test_max_iterations_ends_the_loop_and_returns_home():
    h = Harness(goals=[(1.0, 0.0), (1.0, 1.0), (2.0, 1.0), (3.0, 1.0)])
    h.start(max_iterations=2)
    result = h.run()
    assert result.state == State.DONE and 'max_iterations (2) reached' in result.message
    assert h.ex.progress.iteration == 2 and len(h.selects) == 2
    assert math.dist(h.robot, (0.0, 0.0)) <= h.ex.config.arrival_tolerance_m


def test_nothing_to_explore_at_home_is_done_at_once():
    h = Harness(goals=[])
    h.start()
    result = h.run()
    assert result.state == State.DONE and not h.follows and h.ex.progress.iteration == 0


def test_home_return_disabled_finishes_where_the_robot_is():
    h = Harness(goals=[(2.0, 0.0)], return_home=False)
    h.start()
    result = h.run()
    assert result.state == State.DONE and 'disabled' in result.message
    assert math.dist(h.robot, (2.0, 0.0)) < 0.5


def test_unreachable_home_fails_after_the_attempts():
    h = Harness(goals=[(2.0, 0.0)], max_home_attempts=3)
    h.plan_policy = lambda cmd: ((False, 0.0, 'start cell blocked') if cmd.goal_xy == (0.0, 0.0)
                                 else (True, 2.0, ''))
    h.start()
    result = h.run()
    assert result.state == State.FAILED
    assert 'home unreachable after 3 attempts' in result.message
    assert 'start cell blocked' in result.message and 'robot radius only' in result.message
    home = [p for p in h.plans if p.goal_xy == (0.0, 0.0)]
    assert len(home) == 8                       # exact, then tolerant; 3 times, then escape
    assert [p.escape for p in home] == [False] * 6 + [True] * 2


def test_cancel_stops_the_base_and_aborts():
    h = Harness(goals=[(4.0, 0.0)])
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING)
    h.execute(h.ex.cancel(h.t))
    assert h.cancels == 1 and h.finished[-1].state == State.ABORTED
    assert not h.ex.active and h.ex.cancel(h.t) == []


def test_a_silent_frontier_service_is_retried_then_fails_naming_it():
    h = Harness(request_timeout_s=2.0, request_retries=2, retry_delay_s=0.5)
    h.select_policy = lambda cmd: None
    h.start()
    result = h.run()
    assert result.state == State.FAILED
    assert '/frontier/select_goal' in result.message and '3 tries' in result.message
    assert len(h.selects) == 3


def test_planner_answering_late_is_ignored_and_the_plan_is_asked_again():
    h = Harness(goals=[(2.0, 0.0)], request_timeout_s=2.0)
    calls = []

    def plan(cmd):
        calls.append(cmd)
        return None if len(calls) == 1 else (True, 2.0, '')
    h.plan_policy = plan
    h.start()
    h.run(until=lambda h: len(h.plans) == 2)
    first = h.plans[0]
    # the late answer to the first request must not dispatch anything
    assert h.ex.on_path_planned(h.t, first.request_id, True, 'late', 2.0) == []
    assert h.run().state == State.DONE and h.ex.progress.iteration == 1


def test_only_blacklisted_goals_left_clears_the_blacklist_once_before_home():
    h = Harness(goals=[(3.0, 0.0)], max_blacklist_clears=1)
    h.plan_policy = lambda cmd: ((False, 0.0, 'narrow') if cmd.goal_xy == (3.0, 0.0)
                                 else (True, 1.0, ''))

    def select(cmd):
        if cmd.clear_blacklist:
            return True, False, (3.0, 0.0), 1.0, ''      # the cleared goal comes back
        return h.next_goal(cmd)
    h.select_policy = select
    h.start()
    result = h.run()
    assert result.state == State.DONE
    assert [s.clear_blacklist for s in h.selects] == [False, False, True, False]
    assert h.ex.progress.goals_failed == 2


def test_goals_failing_in_a_row_end_in_home_not_in_a_loop():
    h = Harness(goals=[(float(i), 3.0) for i in range(1, 30)], max_consecutive_failures=4)
    h.plan_policy = lambda cmd: ((True, 1.0, '') if cmd.goal_xy == (0.0, 0.0)
                                 else (False, 0.0, 'unknown space'))
    h.start()
    result = h.run()
    assert result.state == State.DONE and '4 goals failed in a row' in result.message
    assert len(h.selects) == 4


def test_goal_at_the_robot_is_not_dispatched():
    h = Harness(goals=[(0.1, 0.0), (2.0, 0.0)])
    h.start()
    assert h.run().state == State.DONE
    assert h.selects[1].failed_goals == ((0.1, 0.0),) and h.ex.progress.iteration == 1


def test_repeated_base_link_failures_fail_the_run():
    h = Harness(goals=[(2.0, float(i)) for i in range(20)], max_consecutive_failures=3)
    h.start()

    def link_lost(h):
        if h.follow is not None:
            rid = h.follow[0]
            h.follow = None
            h.execute(h.ex.on_follow_result(h.t, rid, FollowCode.LINK_LOST, 'no ack'))
        return False
    h.run(until=link_lost)
    assert h.finished[-1].state == State.FAILED and 'LINK_LOST' in h.finished[-1].message
    assert all(not s.failed_goals for s in h.selects)   # a link fault is not the goal's fault


def test_the_map_is_saved_before_the_result_and_its_path_reported():
    h = Harness(goals=[(1.0, 0.0)])
    h.start(save_map_path='/tmp/run/map')
    result = h.run()
    assert result.state == State.DONE and result.map_yaml_path == '/tmp/run/map.yaml'
    assert [s.path for s in h.saves] == ['/tmp/run/map']


def test_a_map_save_that_never_answers_still_finishes():
    h = Harness(goals=[], save_timeout_s=3.0)
    h.save_policy = lambda cmd: None
    h.start(save_map_path='/tmp/x')
    result = h.run()
    assert result.state == State.DONE and 'map not saved' in result.message
    assert result.map_yaml_path == ''


def test_start_while_active_is_refused_and_aoi_strategy_pass_through():
    h = Harness(goals=[(1.0, 0.0)])
    h.start(aoi=(0, 5, -1, 1), strategy='nearest')
    assert h.ex.start(h.t) == []
    h.run()
    assert h.selects[0].aoi == (0, 5, -1, 1) and h.selects[0].strategy == 'nearest'


@pytest.mark.parametrize('field, value', [('max_iterations', 0), ('arrival_tolerance_m', -1.0),
                                          ('scan_silence_s', float('nan')), ('strategy', '')])
def test_bad_configuration_names_the_parameter(field, value):
    with pytest.raises(ValueError, match=field):
        Explorer(ExplorerConfig(**{field: value}))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.sampled_from(['ok', 'plan_fail', 'no_answer', 'blocked', 'stuck', 'link',
                                 'scan_gap', 'odom_gap', 'select_fail']),
                min_size=1, max_size=12), st.integers(1, 6))
def test_any_fault_sequence_terminates_with_exactly_one_result(faults, k):
    """Whatever fails in whatever order, the loop ends (nothing blocks forever)."""
    h = Harness(goals=[(float(i % 4), float(i // 4)) for i in range(1, 13)],
                request_timeout_s=2.0, progress_timeout_s=4.0, silence_limit_s=8.0,
                retry_delay_s=0.2, dt=0.2, arrival_timeout_max_s=40.0)
    script = iter(faults)
    state = {'fault': 'ok'}

    def on_select(cmd):
        state['fault'] = next(script, 'ok')
        if state['fault'] == 'select_fail':
            return False, False, (0.0, 0.0), 0.0, 'no map yet'
        if state['fault'] == 'no_answer':
            return None
        return h.next_goal(cmd)

    def on_plan(cmd):
        if state['fault'] == 'plan_fail':
            return False, 0.0, 'no path'
        return True, math.dist(cmd.start_xy, cmd.goal_xy), ''

    def faults_now(h):
        f = state['fault']
        h.base = {'blocked': 'blocked', 'stuck': 'stuck'}.get(f, 'follow')
        h.sensors['scan'] = f != 'scan_gap' or h.t % 40 > 12
        h.sensors['odom'] = f != 'odom_gap' or h.t % 40 > 12
        if f == 'link' and h.follow is not None:
            rid, h.follow = h.follow[0], None
            h.execute(h.ex.on_follow_result(h.t, rid, FollowCode.LINK_LOST, ''))
        return False

    h.select_policy, h.plan_policy = on_select, on_plan
    h.start(max_iterations=k)
    h.run(max_t=3000.0, until=lambda h: faults_now(h))
    assert len(h.finished) == 1, (faults, h.ex.state, h.ex.message)
    assert h.finished[0].state in (State.DONE, State.FAILED)
    assert h.ex.progress.iteration <= k


def test_a_reached_goal_selected_again_is_refused_not_driven_to():
    """Flip-flop guard: a frontier still there after the robot stood on it is unobservable."""
    h = Harness(goals=[(2.0, 0.0), (3.0, 0.0), (2.1, 0.05), (0.0, 2.0)])
    h.start()
    assert h.run().state == State.DONE
    assert [(g.x, g.y) for g in h.ex.progress.goals] == [(2.0, 0.0), (3.0, 0.0), (0.0, 2.0)]
    assert h.selects[3].failed_goals == ((2.1, 0.05),)


def test_home_within_the_home_tolerance_counts_as_home():
    h = Harness(goals=[(2.0, 0.0)], home_tolerance_m=0.5)
    h.plan_policy = lambda cmd: (True, 2.0, '')
    h.start()
    h.run(until=lambda h: h.ex.state.name == 'RETURNING_HOME')
    home_plan = h.plans[-1]
    # the start pose itself: a tolerance would let the planner's goal centring move it
    assert home_plan.goal_xy == (0.0, 0.0) and home_plan.tolerance_m == 0.0
    assert h.run().state == State.DONE


def test_a_lethal_start_pose_is_planned_again_at_once_within_the_home_tolerance():
    h = Harness(goals=[(2.0, 0.0)], home_tolerance_m=0.5)
    h.plan_policy = lambda cmd: ((False, 0.0, 'goal is lethal') if cmd.tolerance_m == 0.0
                                 else (True, math.dist(cmd.start_xy, cmd.goal_xy), ''))
    h.start()
    assert h.run().state == State.DONE
    home = [p for p in h.plans if p.goal_xy == (0.0, 0.0)]
    assert [p.tolerance_m for p in home] == [0.0, 0.5]


def test_a_map_published_only_on_change_is_not_silence_while_the_robot_stands():
    h = Harness(goals=[(30.0, 0.0)], arrival_timeout_max_s=500.0, progress_timeout_s=100.0,
                speed_mps=0.5)
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING)
    h.base = 'stuck'                    # the base holds still (a deadman pause): map unchanged
    h.sensors['map'] = False
    h.run(until=lambda h: h.t > 40.0)
    assert h.ex.state == State.MOVING


def test_long_paths_go_to_the_base_segment_by_segment_in_one_iteration():
    h = Harness(goals=[(20.0, 0.0)], segment_m=6.0, speed_mps=1.0)
    h.start()
    assert h.run().state == State.DONE
    out = [f for f in h.follows if f.goal_xy == (20.0, 0.0)]
    home = [f for f in h.follows if f.goal_xy == (0.0, 0.0)]
    assert len(out) == 4 and all(f.max_length_m == 6.0 for f in out[:3])
    assert out[-1].max_length_m == 0.0            # the last piece is short: sent whole
    assert len(home) == 4 and h.ex.progress.iteration == 1
    starts = [p.start_xy[0] for p in h.plans if p.goal_xy == (20.0, 0.0)]
    assert starts == pytest.approx([0.0, 6.0, 12.0, 18.0], abs=0.11)  # from the fresh pose
    assert h.ex.progress.goals[0].reached


def test_a_base_blocked_just_short_of_the_goal_counts_as_arrival():
    h = Harness(goals=[(2.0, 0.0), (0.0, 2.0)])
    h.start()
    h.run(until=lambda h: h.follow is not None and math.dist(h.robot, (2.0, 0.0)) < 0.5)
    rid, h.follow = h.follow[0], None
    h.execute(h.ex.on_follow_result(h.t, rid, FollowCode.BLOCKED, 'no progress'))
    assert h.ex.progress.goals[0].reached and h.ex.progress.goals_failed == 0
    assert h.run().state == State.DONE


def _stop_short_of_home(h):
    """Make the base end every path home SUCCEEDED where it is (the planner ended it early)."""
    drive = h._drive

    def short_of_home():
        if h.follow is not None and h.follow[1] == (0.0, 0.0):
            rid, _ = h.follow
            h.follow = None
            h.execute(h.ex.on_follow_result(h.t, rid, FollowCode.SUCCEEDED, 'path done'))
            return
        drive()

    h._drive = short_of_home
    h.plan_policy = lambda cmd: (True, 0.0 if cmd.goal_xy == (0.0, 0.0)
                                 else math.dist(cmd.start_xy, cmd.goal_xy), '')
    return h


def test_home_as_close_as_the_planner_gets_is_home():
    # the start pose became lethal: the planner ends the path ~0.5 m from it, the base stops
    # there (SUCCEEDED), and the next plan home is empty. That is home, not a failure.
    h = _stop_short_of_home(Harness(goals=[(0.0, 0.8)], home_tolerance_m=0.35))
    h.start()
    result = h.run()
    assert result.state == State.DONE and 'as close as the map allows' in result.message
    far = _stop_short_of_home(Harness(goals=[(0.0, 1.5)], home_tolerance_m=0.35))
    far.start()
    assert far.run().state == State.FAILED      # far from home: still fails


def _moving(h):
    return h.ex.state == State.MOVING and h.follow is not None


def test_a_path_blocked_by_the_new_map_is_re_planned_to_the_same_goal_and_sent():
    h = Harness(goals=[(4.0, 0.0)])
    h.start()
    h.run(until=lambda h: _moving(h) and h.robot[0] > 1.0)
    follows, plans = len(h.follows), len(h.plans)
    cmds = h.ex.on_path_blocked(h.t, (2.0, 0.1))
    assert [type(c).__name__ for c in cmds] == ['CancelFollow', 'PlanPath']
    assert cmds[1].goal_xy == (4.0, 0.0) and cmds[1].start_xy[0] > 1.0   # from the fresh pose
    assert 'blocked at (2.00, 0.10)' in h.ex.message and 're-plan 1/5' in h.ex.message
    h.execute(cmds)
    assert h.run().state == State.DONE
    assert len(h.plans) == plans + 2                 # the re-plan, then the path home
    assert len(h.follows) == follows + 2 and h.follows[follows].goal_xy == (4.0, 0.0)
    assert h.ex.progress.iteration == 1 and h.ex.progress.goals[0].reached
    assert h.ex.progress.replans == 1 and h.ex.progress.goals_failed == 0


def test_re_plans_are_capped_per_goal_and_the_cap_resets_for_the_next_goal():
    h = Harness(goals=[(6.0, 0.0), (6.0, 3.0)], speed_mps=0.2, max_replans_per_goal=2)
    h.start()
    sent = 0
    for _ in range(5):
        h.run(until=_moving)
        cmds = h.ex.on_path_blocked(h.t, (5.0, 0.0))
        sent += bool(cmds)
        h.execute(cmds)
    assert sent == 2 and h.ex.progress.replans == 2
    h.run(until=lambda h: _moving(h) and h.ex.progress.iteration == 2)
    assert h.ex.on_path_blocked(h.t, (6.0, 2.0))     # a new goal: a fresh budget
    assert h.ex.progress.replans == 3


def test_a_goal_that_became_unreachable_on_re_planning_is_blacklisted():
    h = Harness(goals=[(4.0, 0.0), (0.0, 2.0)])
    h.start()
    h.run(until=lambda h: _moving(h) and h.robot[0] > 1.0)
    h.plan_policy = lambda cmd: ((False, 0.0, 'goal lethal') if cmd.goal_xy == (4.0, 0.0)
                                 else (True, 3.0, ''))
    h.execute(h.ex.on_path_blocked(h.t, (3.9, 0.0)))
    h.run(until=lambda h: len(h.selects) == 2)
    assert h.selects[1].failed_goals == ((4.0, 0.0),)
    assert h.ex.progress.goals_failed == 1
    assert h.run().state == State.DONE


def test_no_re_plan_when_disabled_or_not_moving():
    h = Harness(goals=[(4.0, 0.0)], replan_on_blocked=False)
    h.start()
    h.run(until=_moving)
    assert h.ex.on_path_blocked(h.t, (2.0, 0.0)) == []
    h = Harness(goals=[(4.0, 0.0)])
    h.start()
    assert h.ex.state != State.MOVING and h.ex.on_path_blocked(h.t, (2.0, 0.0)) == []


def test_drifting_off_the_path_is_re_planned_beyond_the_deviation_limit_only():
    h = Harness(goals=[(4.0, 0.0)], replan_deviation_m=0.12)
    h.start()
    h.run(until=lambda h: _moving(h) and h.robot[0] > 1.0)
    assert h.ex.on_path_deviation(h.t, 0.12) == []          # within the limit
    cmds = h.ex.on_path_deviation(h.t, 0.2)
    assert [type(c).__name__ for c in cmds] == ['CancelFollow', 'PlanPath']
    assert cmds[1].goal_xy == (4.0, 0.0) and cmds[1].start_xy[0] > 1.0
    assert '0.20 m off the path' in h.ex.message and 're-plan 1/5' in h.ex.message
    h.execute(cmds)
    assert h.run().state == State.DONE and h.ex.progress.replans == 1
    capped = Harness(goals=[(6.0, 0.0)], speed_mps=0.2, max_replans_per_goal=1)
    capped.start()
    capped.run(until=_moving)
    capped.execute(capped.ex.on_path_deviation(capped.t, 0.2))
    capped.run(until=_moving)
    assert capped.ex.on_path_deviation(capped.t, 0.2) == []       # its budget is spent ...
    assert capped.ex.on_path_blocked(capped.t, (5.0, 0.0))        # ... not the blocked one's
    off = Harness(goals=[(4.0, 0.0)], replan_deviation_m=0.0)
    off.start()
    off.run(until=_moving)
    assert off.ex.on_path_deviation(off.t, 5.0) == []


def test_distance_to_path_measures_to_the_segments_not_the_waypoints():
    from aslam_explorer.core.blocked import distance_to_path
    path = [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)]
    assert distance_to_path(path, (2.0, 0.3)) == pytest.approx(0.3)    # mid-segment
    assert distance_to_path(path, (4.5, 1.0)) == pytest.approx(0.5)
    assert distance_to_path(path, (-3.0, -4.0)) == pytest.approx(5.0)  # beyond the start
    assert distance_to_path([(1.0, 1.0)], (1.0, 2.0)) == pytest.approx(1.0)
    assert distance_to_path([], (0.0, 0.0)) == float('inf')


def test_home_closed_by_the_margin_is_planned_once_more_with_the_robot_radius_alone():
    """A room whose entrance closes as its walls are mapped better: the way out is escape."""
    h = Harness(goals=[(2.0, 0.0)], home_retry_s=0.5)
    h.plan_policy = lambda cmd: ((True, math.dist(cmd.start_xy, cmd.goal_xy), '')
                                 if cmd.goal_xy != h.ex.home_xy or cmd.escape
                                 else (False, 0.0, 'unreachable'))
    h.start()
    result = h.run()
    assert result.state == State.DONE, result.message
    home_plans = [c for c in h.plans if c.goal_xy == h.ex.home_xy]
    assert [c.escape for c in home_plans][-1] is True and not home_plans[0].escape
    assert sum(c.escape for c in home_plans) == 1
    assert all(not c.escape for c in h.plans if c.goal_xy != h.ex.home_xy)



def test_near_a_goal_whose_frontier_is_mapped_the_robot_stops_for_the_next_goal():
    """seen_stop_m: the last stretch to a goal already seen (and back) is not driven."""
    h = Harness(goals=[(4.0, 0.0), (0.0, 2.0)])
    h.start()
    h.run(until=lambda h: h.robot[0] >= 1.0)
    assert h.ex.on_frontier_seen(h.t) == [] and h.ex.state == State.MOVING    # still 3 m away
    h.run(until=lambda h: h.robot[0] >= 3.0)
    h.execute(h.ex.on_frontier_seen(h.t))
    assert h.cancels == 1 and h.follow is None
    assert h.ex.state == State.SELECTING and 'frontier is mapped' in h.ex.message
    assert h.run().state == State.DONE
    assert h.ex.progress.goals_seen_early == 1
    # left, not reached, but seen from about 1 m
    assert [(g.x, g.y, g.reached) for g in h.ex.progress.goals] == [
        (4.0, 0.0, False), (0.0, 2.0, True)]
    assert 0.5 < h.ex.progress.goals[0].seen_from_m <= h.ex.config.seen_stop_m
    assert h.selects[1].failed_goals == () and 3.0 <= h.selects[1].robot_xy[0] < 3.5


def test_a_goal_left_once_its_frontier_was_seen_is_refused_when_selected_again():
    """The same frontier back after it was seen from close by: a pocket those cells cannot map.

    On warehouse a shelf's inside, seen through a gap, drew the robot back 38 m for nothing.
    A goal farther than revisit_radius_m from it is still taken.
    """
    h = Harness(goals=[(4.0, 0.0), (4.2, 0.1), (4.0, 1.0)])
    h.start()
    h.run(until=lambda h: h.robot[0] >= 3.0)
    h.execute(h.ex.on_frontier_seen(h.t))
    assert h.run().state == State.DONE
    assert h.selects[2].failed_goals == ((4.2, 0.1),)
    assert [(g.x, g.y) for g in h.ex.progress.goals] == [(4.0, 0.0), (4.0, 1.0)]
    assert h.ex.progress.goals[1].reached


def test_frontier_seen_is_ignored_when_off_or_on_the_way_home():
    h = Harness(goals=[(2.0, 0.0)], seen_stop_m=0.0)
    h.start()
    h.run(until=lambda h: h.robot[0] >= 1.0)
    assert h.ex.on_frontier_seen(h.t) == [] and h.ex.state == State.MOVING
    h = Harness(goals=[(2.0, 0.0)])
    h.start()
    h.run(until=lambda h: h.ex.state == State.RETURNING_HOME and h.follow is not None)
    assert h.ex.on_frontier_seen(h.t) == [] and h.ex.state == State.RETURNING_HOME


def _changed(h, **values):
    """Apply values to the running explorer as the node does for `ros2 param set`."""
    config = dataclasses.replace(h.ex.config, **values)
    h.execute(h.ex.reconfigure(h.t, config, sorted(values)))


def test_strategy_set_while_running_goes_into_the_next_select():
    h = Harness(goals=[(2.0, 0.0), (2.0, 2.0)])
    h.start(strategy='nearest')
    h.run(until=lambda h: h.ex.state == State.MOVING)
    _changed(h, strategy='info_gain')
    assert h.ex.state == State.MOVING and h.ex.strategy == 'info_gain'
    assert h.run().state == State.DONE
    assert [s.strategy for s in h.selects] == ['nearest', 'info_gain', 'info_gain']


def test_max_iterations_lowered_while_moving_ends_the_goal_then_goes_home():
    h = Harness(goals=[(2.0, 0.0), (2.0, 2.0), (0.0, 2.0)])
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING)
    _changed(h, max_iterations=1)
    assert h.ex.state == State.MOVING and h.follow is not None      # the goal is finished
    result = h.run()
    assert result.state == State.DONE and 'max_iterations (1) reached' in result.message
    assert h.ex.progress.iteration == 1 and len(h.selects) == 1
    assert h.ex.progress.goals[0].reached


def test_max_iterations_lowered_between_goals_goes_home_at_once():
    h = Harness(goals=[(2.0, 0.0), (2.0, 2.0), (0.0, 2.0)])
    h.start()
    h.run(until=lambda h: h.ex.progress.iteration == 2 and h.ex.state == State.SELECTING)
    selects = len(h.selects)
    _changed(h, max_iterations=1)                     # below the 2 goals dispatched so far
    assert h.ex.state == State.RETURNING_HOME and h.plans[-1].goal_xy == (0.0, 0.0)
    result = h.run()
    assert result.state == State.DONE and 'max_iterations (1) reached' in result.message
    assert len(h.selects) == selects and h.ex.progress.iteration == 2


def test_max_iterations_raised_while_running_lets_the_run_go_on():
    h = Harness(goals=[(2.0, 0.0), (2.0, 2.0), (0.0, 2.0)])
    h.start(max_iterations=1)
    h.run(until=lambda h: h.ex.state == State.MOVING)
    _changed(h, max_iterations=3)
    result = h.run()
    assert result.state == State.DONE and 'max_iterations (3) reached' in result.message
    assert h.ex.progress.iteration == 3 and len(h.selects) == 3

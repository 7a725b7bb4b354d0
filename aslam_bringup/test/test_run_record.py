"""RunRecord: the rules the demo and explore_batch share for run.json."""

import pytest

from aslam_bringup.run_record import RunRecord


def test_path_goals_and_the_path_home():
    r = RunRecord()
    for i in range(11):                                   # 1 m along x in 10 s
        r.add_truth(float(i), 0.1 * i, 0.0, 0.0)
    r.add_selection(1.0, 0.0, 2.5)
    r.add_status(0.0, 10.0, 1, (1.0, 0.0), moving=True, returning_home=False)
    r.add_status(0.5, 11.0, 1, (1.0, 0.0), moving=True, returning_home=False)   # same goal
    r.add_status(6.0, 50.0, 2, (3.0, 0.0), moving=True, returning_home=False)
    r.add_status(10.0, 90.0, 2, (0.0, 0.0), moving=False, returning_home=True)
    assert r.path_at(5.5) == pytest.approx(0.55)
    assert r.path_at(-1.0) == 0.0 and r.path_at(99.0) == pytest.approx(1.0)
    assert r.exploration_path_m == pytest.approx(1.0)
    assert [(t, cov) for t, cov in r.coverage_timeline] == [(0.0, 10.0), (6.0, 50.0),
                                                             (10.0, 90.0)]
    goals = r.goals(reach_tolerance_m=0.2)
    assert [(g['iteration'], g['weight'], g['reached']) for g in goals] == [
        (1, 2.5, False), (2, None, False)]       # the robot stopped at 0.6 m before 6 s
    assert r.goals(reach_tolerance_m=0.45)[0]['reached']


def test_stamps_that_do_not_advance_keep_the_path_log_monotonic():
    r = RunRecord()
    r.add_truth(1.0, 0.0, 0.0, 0.0)
    r.add_truth(1.0, 1.0, 0.0, 0.0)
    assert r.path_log == ([1.0], [0.0]) and r.path_m == 1.0

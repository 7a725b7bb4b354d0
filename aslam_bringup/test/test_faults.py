"""Reading a fault-injected run (aslam_bringup.faults): time to stop, cause named, resumed."""

import json

import pytest

from aslam_bringup import faults


def test_time_to_stop_is_when_the_robot_stands_for_a_whole_window():
    # 0.25 m/s until t = 12, then still; sampled at 10 Hz
    truth = [(t / 10, min(t / 10, 12.0) * 0.25, 0.0) for t in range(0, 200)]
    stop_s, moved_m = faults.time_to_stop(truth, 10.0)
    assert stop_s == pytest.approx(2.0, abs=0.11)
    assert moved_m == pytest.approx(0.5, abs=0.03)
    assert faults.time_to_stop(truth[:125], 10.0)[0] is None     # ends before a still window


def test_outcome_names_the_silent_input_of_a_frozen_slam(tmp_path):
    run = {'fault': {'node': 'slam', 'signal': 'SIGSTOP', 'at_sim_s': 10.0,
                     'resumed_sim_s': 40.0},
           'pauses': [[14.0, 41.0, 'paused: SLAM correction (/tf map→odom) silent for 4.0 s',
                       'paused: SLAM pose silent for 30.0 s']],
           'coverage_timeline': [[5.0, 50.0], [30.0, 70.0]], 'map_saved_by': 'explorer'}
    (tmp_path / 'run.json').write_text(json.dumps(run))
    (tmp_path / 'report.json').write_text(json.dumps({'status': 'DONE', 'message': 'x',
                                                      'coverage_pct': 71.0, 'iterations': 3}))
    (tmp_path / 'ground_truth.tum').write_text(
        '\n'.join(f'{t / 10} {min(t / 10, 13.0) * 0.25} 0 0 0 0 0 1' for t in range(300)))
    o = faults.outcome(tmp_path)
    assert o['cause_named'] and o['resumed'] and o['timeline_max_pct'] == 70.0
    assert o['time_to_stop_s'] == pytest.approx(3.0, abs=0.11)
    assert 'map.yaml' not in o['saved'] and 'report.json' in o['saved']


def test_a_killed_node_counts_as_named_only_when_the_status_says_so(tmp_path):
    run = {'fault': {'node': 'planner', 'signal': 'SIGKILL', 'at_sim_s': 10.0}, 'pauses': []}
    (tmp_path / 'run.json').write_text(json.dumps(run))
    for status, message, named in (('NODE_DIED', 'planner exited with code -9 at sim t=10.1 s',
                                    True), ('ERROR', 'no answer', False)):
        (tmp_path / 'report.json').write_text(json.dumps({'status': status,
                                                          'message': message}))
        assert faults.outcome(tmp_path)['cause_named'] is named

"""The equivalence rows: one demo run, or several (the demo is not deterministic)."""

from aslam_eval.batch.compare import compare, compare_repeated


def _r(status, cov, it):
    return {'status': status, 'coverage_pct': cov, 'iterations': it, 'sim_duration_s': 100.0,
            'wall_duration_s': 50.0}


def test_one_demo_run_by_the_issue_criteria():
    row = compare('w', 0, _r('DONE', 99.5, 10), _r('DONE', 99.0, 13))
    assert row['status ok'] and row['cov ok'] and row['iter ok'] and row['agree']
    row = compare('w', 0, _r('DONE', 99.5, 10), _r('DONE', 98.4, 14))
    assert not row['cov ok'] and not row['iter ok'] and not row['agree']
    assert not compare('w', 0, _r('DONE', 99.5, 3), _r('TIMEOUT', 99.5, 3))['agree']


def test_several_demo_runs_compare_with_their_median_and_range():
    demos = [_r('DONE', 72.9, 7), _r('DONE', 71.7, 3), _r('DONE', 72.0, 6)]
    row = compare_repeated('three_rooms', 1, demos, _r('DONE', 72.5, 6))
    assert row['demo iter'] == 6 and row['demo cov %'] == 72.0
    assert row['iter ok'] and row['cov ok'] and row['agree']
    assert row['demo iter range'] == '3–7' and row['iter in demo range']
    assert row['demo statuses'] == 'DONE/DONE/DONE' and row['demo runs'] == 3
    row = compare_repeated('w', 0, [_r('DONE', 99.0, 2), _r('TIMEOUT', 90.0, 4)],
                           _r('DONE', 99.0, 9))
    assert row['demo iter'] == 3 and not row['iter ok'] and not row['iter in demo range']

"""Honest uncertainty: a scripted failure takes the SLAM to LOST and back (core/health.py)."""

import math

import numpy as np
import pytest

from aslam_common import se2
from aslam_slam.core.health import (
    DEGRADED,
    LOST,
    OK,
    Health,
    HealthConfig,
    KeyframeView,
    Verdict,
)
from aslam_slam.core.slam import Slam, SlamConfig
from aslam_testing.slam_walls import room_scan


def _garbage_scan(rng, n=360):
    """Return a broken sensor line: random ranges, nothing like the room."""
    a = -math.pi + np.arange(n) * 2 * math.pi / n
    return rng.uniform(0.3, 2.5, n).astype(np.float32), a


def _drive(slam, scan_for, seconds=16.0, speed=0.3):
    """Drive along +x from (-3.5, 0) with exact odometry at 10 Hz; return (truth, result)."""
    out = []
    for k in range(int(seconds * 10)):
        t = 0.1 * k
        truth = (-3.5 + speed * t, 0.2 * math.sin(0.3 * t), 0.0)
        slam.add_odometry(t, (truth[0] + 3.5, truth[1], 0.0), (speed, 0.0, 0.0))
        ranges, angles = scan_for(k, truth)
        out.append((truth, slam.process_scan(t, ranges, angles)))
    return out


ACTING = HealthConfig(act_when_lost=True)     # the tests of what LOST does, when asked to


def test_garbage_scans_go_lost_keep_the_map_and_recover_with_odometry():
    rng = np.random.default_rng(3)
    bad = range(50, 75)                              # 2.5 s of a broken sensor, 0.75 m

    def scan_for(k, truth):
        return _garbage_scan(rng) if k in bad else room_scan(truth)

    slam = Slam(SlamConfig(initial_pose=(-3.5, 0.0, 0.0), health=ACTING))
    runs = _drive(slam, scan_for)
    states = [r.state for _, r in runs]
    traces = [float(np.trace(r.covariance[:2, :2])) for _, r in runs]
    assert all(s == OK for s in states[:bad.start]), states[:bad.start]
    lost_at = states.index(LOST)
    assert bad.start < lost_at <= bad.start + slam.config.health.lost_after
    assert all(s == LOST for s in states[lost_at:bad.stop])
    assert all('inconsistent' in r.reasons for _, r in runs[bad.start:bad.stop])
    # while lost: nothing goes into the grid or the graph
    assert not any(r.keyframe for _, r in runs[lost_at:bad.stop])
    # the covariance grows while odometry carries the pose
    assert traces[bad.stop - 1] > 4 * traces[bad.start - 1]
    assert traces[bad.stop - 1] > traces[lost_at]
    # back to OK within a few good scans, at the right place, mapping again
    back = states.index(OK, bad.stop)
    assert back <= bad.stop + 4
    assert any(r.keyframe for _, r in runs[back:])
    assert all(s == OK for s in states[back:])
    truth, res = runs[-1]
    clean = Slam(SlamConfig(initial_pose=(-3.5, 0.0, 0.0)))
    _, ref = _drive(clean, lambda k, t: room_scan(t))[-1]
    assert math.hypot(res.pose[0] - ref.pose[0], res.pose[1] - ref.pose[1]) < 0.03
    assert math.hypot(res.pose[0] - truth[0], res.pose[1] - truth[1]) < 0.08
    assert traces[-1] < traces[bad.stop - 1] / 4
    assert slam.health.summary()['lost'] and slam.health.lost_events == 1
    assert slam.health.lost_scans == bad.stop - lost_at + (back - bad.stop)


def test_the_map_is_not_updated_while_lost():
    rng = np.random.default_rng(5)
    slam = Slam(SlamConfig(initial_pose=(-3.5, 0.0, 0.0), health=ACTING))

    def scan_for(k, truth):
        return _garbage_scan(rng) if k >= 40 else room_scan(truth)

    results = _drive(slam, scan_for, seconds=8.0)
    lost_at = [r.state for _, r in results].index(LOST)
    kf = [r.keyframe for _, r in results]
    assert not any(kf[lost_at:])
    assert lost_at == 40 + slam.config.health.lost_after - 1
    assert slam.health.lost_scans == len(results) - lost_at
    # the registration's local map and the grid stay as they were when LOST began
    slam2 = Slam(SlamConfig(initial_pose=(-3.5, 0.0, 0.0), health=ACTING))
    rng2 = np.random.default_rng(5)
    _drive(slam2, lambda k, t: _garbage_scan(rng2) if k >= 40 else room_scan(t),
           seconds=0.1 * lost_at)
    assert np.array_equal(slam.grid().logodds, slam2.grid().logodds)
    assert len(slam.registration.local_map_points()) == len(
        slam2.registration.local_map_points())


def test_a_kidnapped_robot_is_lost_then_relocalised_where_the_scans_are():
    # scans 50-69 come from 1.6 m aside and turned (kidnapped) while odometry goes on; then
    # the robot is put back: each time LOST within lost_after scans, then re-localised by
    # the wide search against the map (not by odometry, which never saw the jumps)
    slam = Slam(SlamConfig(initial_pose=(-3.5, 0.0, 0.0), health=ACTING))

    def aside(truth):
        return (truth[0] + 0.2, truth[1] - 1.6, 0.9)

    def scan_for(k, truth):
        return room_scan(aside(truth) if 50 <= k < 70 else truth)

    results = _drive(slam, scan_for)
    states = [r.state for _, r in results]
    assert all(s == OK for s in states[:50])
    n = slam.config.health.lost_after
    assert states[49 + n] == LOST and states[69 + n] == LOST
    for k in (60, 69, 100, -1):
        truth, res = results[k]
        where = aside(truth) if 50 <= k < 70 else truth
        assert states[k] == OK
        assert math.hypot(res.pose[0] - where[0], res.pose[1] - where[1]) < 0.08, k
        assert abs(se2.wrap_angle(res.pose[2] - where[2])) < 0.03
    assert slam.health.lost_events == 2 and slam.relocalise_searches >= 2


def test_by_default_lost_is_reported_and_the_registration_stands():
    # health.act_when_lost off (the default): the same poses and grid as with health off,
    # while the state, its reasons and the covariance still say the scans are bad
    rng, rng_off = np.random.default_rng(3), np.random.default_rng(3)
    bad = range(50, 75)
    report = Slam(SlamConfig(initial_pose=(-3.5, 0.0, 0.0)))
    off = Slam(SlamConfig(initial_pose=(-3.5, 0.0, 0.0), health=HealthConfig(enabled=False)))
    runs = _drive(report, lambda k, t: _garbage_scan(rng) if k in bad else room_scan(t))
    runs_off = _drive(off, lambda k, t: _garbage_scan(rng_off) if k in bad else room_scan(t))
    assert LOST in [r.state for _, r in runs] and report.health.summary()['lost']
    assert [r.pose for _, r in runs] == [r.pose for _, r in runs_off]
    assert np.array_equal(report.grid().logodds, off.grid().logodds)
    assert report.relocalise_searches == 0
    lost = [float(np.trace(r.covariance[:2, :2])) for _, r in runs if r.state == LOST]
    ok = [float(np.trace(r.covariance[:2, :2])) for _, r in runs[:50]]
    assert min(lost) > max(ok)


def test_health_off_changes_nothing():
    slam = Slam(SlamConfig(initial_pose=(-3.5, 0.0, 0.0),
                           health=HealthConfig(enabled=False)))
    rng = np.random.default_rng(3)
    results = _drive(slam, lambda k, t: _garbage_scan(rng) if k >= 50 else room_scan(t),
                     seconds=6.0)
    assert all(r.state == OK for _, r in results)
    assert slam.health.lost_scans == 0


def test_keyframe_view_supports_the_same_scene_and_contradicts_a_shifted_one():
    ranges, angles = room_scan((0.0, 0.0, 0.0))
    pts = np.column_stack((ranges * np.cos(angles), ranges * np.sin(angles)))
    view = KeyframeView((0.0, 0.0), pts, np.ones(len(pts), bool))
    sup, con = view.test(pts, 0.15, 0.03)
    assert sup == len(pts) and con == 0
    # the same scan seen 0.6 m to the side: walls inside the space the keyframe saw through
    shifted = se2.transform_points((0.0, 0.6, 0.0), pts)
    sup, con = view.test(shifted, 0.15, 0.03)
    assert con > 0.3 * len(pts)
    # points beyond what the keyframe saw (behind its walls) say nothing
    far = pts * 1.5
    assert view.test(far, 0.15, 0.03) == (0, 0)


def test_state_machine_counts_and_reasons():
    h = Health(HealthConfig(lost_after=2, recover_after=2))
    assert h.update(Verdict(reasons=['ambiguous'])) == DEGRADED and h.reason == 'ambiguous'
    assert h.update(Verdict(reasons=['inconsistent'], inconsistency=0.6)) == DEGRADED
    assert h.update(Verdict(reasons=['inconsistent'], inconsistency=0.6)) == LOST
    assert h.since_scans == 1 and h.reason == 'inconsistent'
    assert h.update(Verdict(evidence=100)) == LOST            # one good scan is not enough
    assert h.update(Verdict(evidence=100)) == OK
    s = h.summary()
    assert s['lost'] and s['lost_scans'] == 2 and s['degraded_scans'] == 2
    assert s['reasons'] == {'ambiguous': 1, 'inconsistent': 2}
    with pytest.raises(ValueError):
        HealthConfig(doubtful_share=0.5, inconsistent_share=0.3).validate()


def test_pipeline_report_says_lost_and_how_many_scans():
    from aslam_slam import pipeline
    from aslam_slam.datasets.recording import OdometrySample, Recording, Scan

    rng = np.random.default_rng(7)
    scans, odom = [], []
    for k in range(90):
        t = 0.1 * k
        truth = (-3.5 + 0.3 * t, 0.0, 0.0)
        ranges, angles = _garbage_scan(rng) if 40 <= k < 60 else room_scan(truth)
        scans.append(Scan(t, ranges, float(angles[0]), float(angles[1] - angles[0])))
        odom.append(OdometrySample(t, (0.3 * t, 0.0, 0.0), (0.3, 0.0, 0.0)))
    rec = Recording('garbage', scans, odom)
    run = pipeline.run(rec, SlamConfig(initial_pose=(-3.5, 0.0, 0.0)))
    report = pipeline.report(run, rec)
    assert report['lost'] is True
    assert 15 <= report['lost_scans'] <= 24
    assert report['localisation']['state'] == OK
    assert report['localisation']['reasons']['inconsistent'] == 20
    assert isinstance(report['degraded_scans'], int)
    clean = Recording('clean', [s for k, s in enumerate(scans) if not 40 <= k < 60], odom)
    report = pipeline.report(pipeline.run(clean, SlamConfig(initial_pose=(-3.5, 0.0, 0.0))),
                             clean)
    assert report['lost'] is False and report['lost_scans'] == 0

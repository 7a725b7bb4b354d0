"""The global back-end pass: wide loop search and robust (DCS, graduated) optimisation."""

import math

import numpy as np
import pytest

from aslam_common import se2
from aslam_slam.core.global_pass import (
    GlobalPassConfig,
    blend_broken_intervals,
    interpolate_broken_intervals,
    optimize_robust,
    place_isolated,
    robust_graph,
    run_global_pass,
    search,
)
from aslam_slam.core.pose_graph import PoseGraph
from aslam_slam.core.slam import Slam, SlamConfig
from aslam_testing.slam_walls import box, sample  # noqa: E402

SEQ_INFO = np.diag([400.0, 400.0, 2500.0])
LOOP_INFO = GlobalPassConfig().information
SHIFT = 3.0          # the wrong sequential edge puts the rest of the run this far ahead (m)


def _laps(laps=2, side=(16, 8)):
    """Keyframe poses 1 m apart around a 16 × 8 m rectangle, laps times."""
    poses = [(0.0, 0.0, 0.0)]
    for _ in range(laps):
        for n in (side[0], side[1], side[0], side[1]):
            for k in range(n):
                turn = math.pi / 2 if k == n - 1 else 0.0
                poses.append(se2.compose(poses[-1], (1.0, 0.0, turn)))
    return np.array(poses[:-1])


def _world(seed=3):
    """Points on the walls of a ring corridor around the track, plus random boxes."""
    rng = np.random.default_rng(seed)
    segs = [((-2, -2), (18, -2)), ((18, -2), (18, 10)), ((18, 10), (-2, 10)),
            ((-2, 10), (-2, -2)), ((2, 2), (14, 2)), ((14, 2), (14, 6)), ((14, 6), (2, 6)),
            ((2, 6), (2, 2))]
    for _ in range(25):                                  # clutter that makes places unique
        c = rng.uniform((-1.5, -1.5), (17.5, 9.5))
        if -1.0 < c[1] < 1.0 or 7.0 < c[1] < 9.0 or -1.0 < c[0] < 1.0 or 15.0 < c[0] < 17.0:
            continue                                    # keep the track itself free
        w = rng.uniform(0.2, 0.8, 2)
        segs += box(*(c - w / 2), *(c + w / 2))
    return sample(segs)


def _scans(true, world, reach_m=7.0):
    out = []
    for p in true:
        near = world[np.hypot(*(world - p[:2]).T) <= reach_m]
        out.append(se2.transform_points(se2.inverse(tuple(p)), near).astype(np.float32))
    return out


def _chain(true, edge):
    """Estimate and sequential graph of a front end; edge(k, z) -> (z, info) of edge k-1 -> k.

    z is the true relative pose; the estimate is the chain of the edges returned.
    """
    est = [tuple(true[0])]
    g = PoseGraph()
    g.add_node(true[0])
    for k in range(1, len(true)):
        z, info = edge(k, se2.relative(tuple(true[k - 1]), tuple(true[k])))
        est.append(se2.compose(est[-1], z))
        g.add_node(est[-1])
        g.add_edge(k - 1, k, z, info)
    return np.array(est), g


def _front_end(true, wrong_at):
    """Estimate and graph of a front end whose edge into wrong_at overshoots by SHIFT.

    The wrong edge is loose along its travel (an ambiguous corridor match, as Slam makes it);
    the closures the front end then made around the wrong estimate are tight and wrong.
    """
    def edge(k, z):
        if k != wrong_at:
            return z, SEQ_INFO
        cov = np.linalg.inv(SEQ_INFO[:2, :2]) + SHIFT ** 2 * np.diag([1.0, 0.0])
        info = SEQ_INFO.copy()
        info[:2, :2] = np.linalg.inv(cov)
        return (z[0] + SHIFT, z[1], z[2]), info

    est, g = _chain(true, edge)
    lap = len(true) // 2
    for j in range(wrong_at + 2, len(true), 4):             # wrong: they follow the estimate
        i = j - lap + 3
        g.add_edge(i, j, se2.relative(tuple(est[i]), tuple(est[j])), LOOP_INFO, loop=True)
    return est, g


def _errors(poses, true):
    return np.hypot(*(np.asarray(poses)[:, :2] - true[:, :2]).T)


def test_true_closures_outvote_a_wrong_sequential_edge_only_with_graduated_dcs():
    true = _laps()
    lap = len(true) // 2
    wrong_at = lap + 10
    est, g = _front_end(true, wrong_at)
    closures = []
    for j in range(lap + 1, len(true), 2):                 # what a wide search finds
        i = j - lap
        z = se2.relative(tuple(true[i]), tuple(true[j]))
        closures.append(type('C', (), {'i': i, 'j': j, 'z': z})())
    config = GlobalPassConfig()
    plain = robust_graph(g, closures, config)
    plain.optimize(100)                                   # least squares: a compromise
    robust = optimize_robust(robust_graph(g, closures, config), config)
    assert _errors(est, true).max() > SHIFT - 0.1
    assert _errors(plain.poses, true).max() > 0.5
    assert _errors(robust.poses, true).max() < 0.05
    # the wrong closures end with almost no weight, the true ones with full weight
    chi2 = robust.edge_chi2()
    loops = [k for k, e in enumerate(robust.edges) if e.loop]
    assert sum(chi2[k] > 100.0 for k in loops) == sum(1 for e in g.edges if e.loop)


def test_wide_search_finds_true_closures_metres_from_the_estimate():
    true = _laps()
    lap = len(true) // 2
    est, _ = _front_end(true, lap + 10)
    scans = _scans(true, _world())
    travel = np.arange(len(true), dtype=float)
    config = GlobalPassConfig(every=2, max_candidates=2)
    found = search(est, scans, travel, config, config.search_radius_m, config.window_xy_m,
                   config.window_yaw_rad)
    shifted = [c for c in found if c.j > lap + 10 and c.i < lap]
    assert len(shifted) >= 8
    ok = 0
    for c in shifted:
        err = se2.relative(se2.relative(tuple(true[c.i]), tuple(true[c.j])), c.z)
        guess = se2.relative(tuple(est[c.i]), tuple(est[c.j]))
        ok += math.hypot(err[0], err[1]) < 0.1 and abs(err[2]) < 0.02 \
            and math.hypot(guess[0] - c.z[0], guess[1] - c.z[1]) > 2.0
    assert ok >= 0.9 * len(shifted)
    # a narrow window around the wrong estimate finds none of them
    narrow = search(est, scans, travel, config, 4.0, 1.0, 0.2)
    assert not [c for c in narrow if c.j > lap + 12 and c.i < lap]


def test_global_pass_repairs_a_run_with_a_wrong_sequential_edge():
    true = _laps()
    lap = len(true) // 2
    est, g = _front_end(true, lap + 10)
    scans = _scans(true, _world())
    travel = np.arange(len(true), dtype=float)
    out, stats = run_global_pass(g, scans, travel, GlobalPassConfig(every=2, max_candidates=2))
    assert stats['wide_closures'] >= 8
    assert _errors(est, true)[lap + 10:].min() > SHIFT - 0.1
    assert _errors(out.poses, true).max() < 0.1
    assert len(g.edges) < len(out.edges)                  # the input graph is left as it was


DRIFT_INFO = np.diag([400.0, 400.0, 400.0])    # sequential edges of a drifting front end


def _drifting_front_end(true, start, yaw_bias):
    """Estimate and graph of a front end whose every edge after keyframe start turns yaw_bias."""
    return _chain(true, lambda k, z: ((z[0], z[1], z[2] + yaw_bias) if k > start else z,
                                      DRIFT_INFO))


def test_keyframes_the_first_optimisation_moved_far_are_searched_again_around_it():
    """A heading drift on the second lap: 10 m off by its end, beyond the first round's reach.

    The first round closes the start of the lap and moves the rest of it metres; searched
    again around that estimate, the middle of the lap closes too (as Intel's rooms after its
    once-visited centre did at two of nine front ends).
    """
    true = _laps()
    lap = len(true) // 2
    est, g = _drifting_front_end(true, lap + 5, 0.03)
    scans = _scans(true, _world())
    travel = np.arange(len(true), dtype=float)
    assert _errors(est, true).max() > 10.0
    mid = slice(lap + 32, lap + 36)
    runs = {}
    for moved_m in (0.0, 1.0):
        config = GlobalPassConfig(every=2, max_candidates=2, research_moved_m=moved_m)
        runs[moved_m] = run_global_pass(g, scans, travel, config)
    (once, s0), (again, s1) = runs[0.0], runs[1.0]
    assert s0['moved_keyframes'] == 0 and s0['moved_closures'] == 0
    assert s1['wide_closures'] == s0['wide_closures']        # the same first round
    assert s1['moved_keyframes'] >= 5 and s1['moved_closures'] >= 5, s1
    assert _errors(once.poses, true)[mid].min() > 0.25       # measured 0.30-0.82 m
    assert _errors(again.poses, true)[mid].max() < 0.1       # measured 0.01-0.08 m
    assert _errors(again.poses, true).max() < 0.7 * _errors(once.poses, true).max()


@pytest.mark.parametrize('alone_only', (False, True))
def test_finalize_runs_with_odometry_unless_told_and_validates_its_settings(alone_only):
    with pytest.raises(ValueError, match='every'):
        Slam(SlamConfig(global_pass=GlobalPassConfig(every=0)))
    with pytest.raises(ValueError, match='phi_schedule'):
        Slam(SlamConfig(global_pass=GlobalPassConfig(phi_schedule=())))
    with pytest.raises(ValueError, match='broken_scans'):
        Slam(SlamConfig(global_pass=GlobalPassConfig(broken_scans='spline')))
    with pytest.raises(ValueError, match='research_moved_m'):
        Slam(SlamConfig(global_pass=GlobalPassConfig(research_moved_m=-1.0)))
    a = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    c, s = np.cos(a), np.sin(a)
    for use_odom in (True, False):
        slam = Slam(SlamConfig(use_odometry=use_odom,
                               global_pass=GlobalPassConfig(scans_alone_only=alone_only)))
        for k in range(6):
            x = 0.6 * k - 1.5                   # along a 10 × 6 m room, walls at ±5, ±3
            with np.errstate(divide='ignore'):
                ranges = np.minimum(np.where(c > 0, (5 - x) / c, (-5 - x) / c),
                                    np.where(s > 0, 3 / s, -3 / s))
            slam.add_odometry(0.5 * k, (x, 0.0, 0.0))
            slam.process_scan(0.5 * k, ranges, a)
        assert slam.keyframes >= 2
        stats = slam.finalize()
        assert (stats is None) == (use_odom and alone_only)
        if stats is not None:
            assert stats['wide_closures'] == 0 and stats['seconds'] >= 0.0
            assert stats['isolated'] == []


def test_scans_inside_a_broken_edge_are_blended_between_its_keyframes():
    """The registration slid 3 m over a 1 m stretch; the pass put keyframe 1 back at 1 m."""
    kf_reg = [(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (4.0, 0.0, 0.0)]
    kf_poses = np.array([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (2.0, 0.0, 0.0)])
    anchors = [(0.0, 0, (0.0, 0.0, 0.0))]
    anchors += [(0.1 * q, 0, (0.75 * q, 0.0, 0.0)) for q in (1, 2, 3)]   # slid: 3 × truth
    anchors += [(0.4, 1, (0.0, 0.0, 0.0)), (0.5, 1, (0.5, 0.0, 0.0)), (0.6, 2, (0.0, 0.0, 0.0))]
    traj = np.array([(t, *se2.compose(tuple(kf_poses[k]), rel)) for t, k, rel in anchors])
    out = blend_broken_intervals(traj, anchors, kf_reg, kf_poses, GlobalPassConfig())
    assert traj[1:4, 1] == pytest.approx([0.75, 1.5, 2.25])          # as anchored: wrong
    assert out[1:4, 1] == pytest.approx([0.25, 0.5, 0.75])           # a linear slide undone
    assert np.array_equal(out[4:], traj[4:])                         # an intact edge: as is
    assert out[0] == pytest.approx(traj[0])


def test_scans_inside_a_broken_edge_are_put_in_time_between_its_keyframes():
    """The registration jumped 3 m and came back inside a 1 m stretch (Intel, scans alone)."""
    kf_reg = [(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (4.0, 0.0, 0.0)]
    kf_poses = np.array([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (2.0, 0.0, 0.0)])
    anchors = [(0.0, 0, (0.0, 0.0, 0.0))]
    anchors += [(0.1, 0, (0.25, 0.0, 0.0)), (0.2, 0, (2.9, 0.0, 0.0)), (0.3, 0, (2.95, 0.0, 0.1))]
    anchors += [(0.4, 1, (0.0, 0.0, 0.0)), (0.5, 1, (0.5, 0.0, 0.0)), (0.6, 2, (0.0, 0.0, 0.0))]
    traj = np.array([(t, *se2.compose(tuple(kf_poses[k]), rel)) for t, k, rel in anchors])
    config = GlobalPassConfig()
    out = interpolate_broken_intervals(traj, anchors, kf_reg, kf_poses, config)
    assert out[1:4, 1] == pytest.approx([0.25, 0.5, 0.75])          # time-linear, on the line
    assert out[1:4, 3] == pytest.approx([0.0, 0.0, 0.0])
    assert np.array_equal(out[4:], traj[4:])                         # an intact edge: as is
    assert out[0] == pytest.approx(traj[0])
    blended = blend_broken_intervals(traj, anchors, kf_reg, kf_poses, config)
    assert np.abs(blended[2:4, 1] - [0.5, 0.75]).max() > 0.3          # keeps the jump's shape


def _isolated_graph(support, run=1):
    """Keyframes 1 m apart; the registration jumped 3 m ahead into keyframe 2.

    The edges into and out of the run of keyframes 2 .. run + 1 are loose along the travel
    (an ambiguous corridor match, as Slam makes them) and disagree: the closure from 0 to
    the last holds the rest in place, and the two loose edges leave the run halfway, 1.5 m
    ahead, both broken. With support, a closure of keyframe 2 that fits that result.
    """
    n = run + 4
    true = np.array([(float(k), 0.0, 0.0) for k in range(n)])
    kf_reg = [(float(k) + 3.0 * (k >= 2), 0.0, 0.0) for k in range(n)]
    loose = np.diag([1e-2, SEQ_INFO[1, 1], SEQ_INFO[2, 2]])
    g = PoseGraph()
    for p in true:
        g.add_node(p)
    for k in range(n - 1):
        z = se2.relative(kf_reg[k], kf_reg[k + 1])
        g.add_edge(k, k + 1, z, loose if k in (1, run + 1) else SEQ_INFO)
    g.add_edge(0, n - 1, (n - 1.0, 0.0, 0.0), LOOP_INFO, loop=True, robust=True)
    if support:
        g.add_edge(0, 2, (3.5, 0.0, 0.0), LOOP_INFO, loop=True, robust=True)
    optimize_robust(g, GlobalPassConfig())
    return true, kf_reg, g


def test_a_keyframe_between_two_broken_edges_without_support_is_put_between_its_neighbours():
    true, kf_reg, g = _isolated_graph(support=False)
    stamps = [0.0, 1.0, 2.0, 3.0, 4.0]
    assert _errors(g.poses, true)[2] == pytest.approx(1.5, abs=0.05)   # halfway: both broken
    assert _errors(g.poses, true)[[0, 1, 3, 4]].max() < 0.01
    moved = place_isolated(g, kf_reg, stamps, GlobalPassConfig())
    assert moved == [2]
    assert _errors(g.poses, true).max() < 0.01
    # a closure that fits the result supports the keyframe: it stays where the graph put it
    true, kf_reg, g = _isolated_graph(support=True)
    before = g.poses.copy()
    assert place_isolated(g, kf_reg, stamps, GlobalPassConfig()) == []
    assert np.array_equal(g.poses, before)


def test_a_short_run_between_two_broken_edges_is_put_between_its_neighbours():
    true, kf_reg, g = _isolated_graph(support=False, run=2)
    stamps = np.arange(len(true), dtype=float)
    assert _errors(g.poses, true)[2:4] == pytest.approx([1.5, 1.5], abs=0.05)
    before = g.poses.copy()
    assert place_isolated(g, kf_reg, stamps, GlobalPassConfig(isolated_max_keyframes=1)) == []
    assert np.array_equal(g.poses, before)                           # longer than allowed
    assert place_isolated(g, kf_reg, stamps, GlobalPassConfig()) == [2, 3]
    assert _errors(g.poses, true).max() < 0.01

"""Wide correlative search by branch and bound (rank_all=False) against scoring every block."""


from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np

from aslam_common import se2
from aslam_slam.core.block_search import (
    best_first,
    bound_levels,
    bound_levels_reference,
    top_first,
)
from aslam_slam.core.correlative import LikelihoodField, match
from aslam_testing.slam_walls import box, sample  # noqa: E402


def _room(seed):
    """Walls of a 12 × 8 m room with a few random boxes (points every 5 cm)."""
    rng = np.random.default_rng(seed)
    segs = [((-6, -4), (6, -4)), ((6, -4), (6, 4)), ((6, 4), (-6, 4)), ((-6, 4), (-6, -4))]
    for _ in range(6):
        c = rng.uniform((-5, -3), (5, 3))
        w = rng.uniform(0.3, 1.0, 2)
        segs += box(*(c - w / 2), *(c + w / 2))
    return sample(segs)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), dx=st.floats(-3.0, 3.0), dy=st.floats(-2.0, 2.0),
       dth=st.floats(-0.3, 0.3), levels=st.integers(1, 3))
def test_branch_and_bound_finds_what_scoring_every_block_finds(seed, dx, dy, dth, levels):
    world = _room(seed)
    rng = np.random.default_rng(seed)
    field = LikelihoodField(world, 0.1, 0.1, margin_m=5.5)
    true = (dx, dy, dth)
    scan = se2.transform_points(se2.inverse(true), world[rng.choice(len(world), 300)])
    guess = (0.0, 0.0, 0.0)
    kw = {'max_points': 60, 'rank_all': False}
    full = match(field, scan, guess, 5.0, 0.4, max_levels=0, **kw)
    fast = match(field, scan, guess, 5.0, 0.4, max_levels=levels, **kw)
    assert fast.score == full.score               # the same best fine score, exactly
    # (the pose may differ on an exact tie: seed 317, dx 3, dy −1.58, dth 0.17, levels 1
    # finds score 0.61065 at two yaws, 0.022 rad apart, and refines them in another order)
    assert fast.evaluated < full.evaluated        # ... from fewer poses scored


def test_the_field_keeps_the_padded_levels_of_its_last_window_only():
    field = LikelihoodField(_room(1), 0.1, 0.1, margin_m=5.5)
    scan = se2.transform_points(se2.inverse((1.0, 0.5, 0.1)), _room(1)[::7])
    first = match(field, scan, (0.0, 0.0, 0.0), 5.0, 0.4, max_points=60, rank_all=False)
    again = match(field, scan, (0.0, 0.0, 0.0), 5.0, 0.4, max_points=60, rank_all=False)
    assert again == first                         # served from the cached padding
    assert len(field._padded) == 1
    narrow = match(field, scan, (1.0, 0.5, 0.1), 0.5, 0.1, max_points=60, rank_all=False)
    assert len(field._padded) == 1                # another window replaced it
    assert narrow.score >= first.score           # started at the truth
    # the cache follows the field: another field's levels are never used
    other = LikelihoodField(_room(2), 0.1, 0.1, margin_m=5.5)
    fresh = LikelihoodField(_room(2), 0.1, 0.1, margin_m=5.5)
    kw = {'max_points': 60, 'rank_all': False}
    assert match(other, scan, (0.0, 0.0, 0.0), 5.0, 0.4, **kw) \
        == match(fresh, scan, (0.0, 0.0, 0.0), 5.0, 0.4, **kw)


def test_blocks_below_min_score_are_not_searched():
    world = _room(5)
    field = LikelihoodField(world, 0.1, 0.1, margin_m=5.5)
    scan = se2.transform_points(se2.inverse((2.0, -1.0, 0.2)), world[::5])
    kw = {'max_points': 60, 'rank_all': False}
    best = match(field, scan, (0.0, 0.0, 0.0), 5.0, 0.4, **kw)
    assert best.score > 0.5
    floor = match(field, scan, (0.0, 0.0, 0.0), 5.0, 0.4, min_score=0.45, **kw)
    assert (floor.pose, floor.score) == (best.pose, best.score)
    assert floor.evaluated <= best.evaluated
    # nothing reaches the floor: a weak result, found quickly
    none = match(field, scan, (0.0, 0.0, 0.0), 5.0, 0.4, min_score=best.score + 0.01, **kw)
    assert none.score < best.score + 0.01
    assert none.evaluated < best.evaluated


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), dx=st.floats(-1.0, 1.0), dy=st.floats(-1.0, 1.0),
       dth=st.floats(-0.5, 0.5))
def test_front_end_search_with_a_runner_up_matches_the_full_sort(seed, dx, dy, dth):
    """The scans-alone front end: 1.3 m / 0.7 rad at 5 cm, best pose and its runner-up."""
    world = _room(seed)
    rng = np.random.default_rng(seed)
    field = LikelihoodField(world, 0.05, 0.08, margin_m=1.8)
    near = world[np.hypot(*(world - (dx, dy)).T) < 10.0]
    scan = se2.transform_points(se2.inverse((dx, dy, dth)), near[rng.choice(len(near), 400)])
    scan += rng.normal(0.0, 0.02, scan.shape)
    full = match(field, scan, (0.0, 0.0, 0.0), 1.3, 0.7, max_levels=0, alternative_m=0.4)
    fast = match(field, scan, (0.0, 0.0, 0.0), 1.3, 0.7, alternative_m=0.4)
    assert (fast.pose, fast.score) == (full.pose, full.score)
    assert (fast.alternative, fast.alternative_score) == (full.alternative,
                                                          full.alternative_score)
    assert fast.evaluated < full.evaluated


def test_a_scan_that_fits_nowhere_gets_the_full_sorts_pose():
    blob = np.random.default_rng(0).uniform(-0.1, 0.1, (50, 2))
    field = LikelihoodField(blob, 0.05, 0.08, margin_m=5.0)
    far_away = np.random.default_rng(1).uniform(30.0, 40.0, (200, 2))   # 0 wherever it goes
    full = match(field, far_away, (0.0, 0.0, 0.0), 1.3, 0.7, max_levels=0)
    fast = match(field, far_away, (0.0, 0.0, 0.0), 1.3, 0.7)
    assert full.score == fast.score == 0.0
    assert fast.pose == full.pose


def test_bound_levels_equal_the_whole_array_maxima():
    """The cropped bound levels equal the plain shifted maxima over the whole array."""
    rng = np.random.default_rng(4)
    for fill in (0.0, 0.25):
        coarse = np.full((70, 60), fill, np.float32)
        coarse[30:45, 20:28] = rng.uniform(0.0, 1.0, (15, 8)).astype(np.float32)
        got = bound_levels(coarse, 4, 3, fill)
        prev = coarse
        for level in range(1, 4):
            s = 4 << (level - 1)
            shifted = np.full((70 + s, 60 + s), fill, np.float32)
            shifted[:70, :60] = prev
            want = np.maximum.reduce([shifted[:70, :60], shifted[s:, :60], shifted[:70, s:],
                                      shifted[s:, s:]])
            assert np.array_equal(got[level], want)
            prev = want


def test_bound_levels_with_a_known_support_equal_the_searched_ones():
    rng = np.random.default_rng(6)
    coarse = np.zeros((50, 40), np.float32)
    coarse[10:20, 30:40] = rng.uniform(0.1, 1.0, (10, 10)).astype(np.float32)
    for support in (((10, 20), (30, 40)), ((0, 50), (0, 40)), ((8, 22), (25, 40))):
        got = bound_levels(coarse, 4, 2, 0.0, support)
        for a, b in zip(got, bound_levels(coarse, 4, 2, 0.0)):
            assert np.array_equal(a, b)
    empty = bound_levels(np.zeros((9, 9), np.float32), 2, 2, 0.0, ((0, 0), (0, 0)))
    assert len(empty) == 3 and not any(b.any() for b in empty)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), h=st.integers(1, 40), w=st.integers(1, 40),
       block=st.integers(1, 5), levels=st.integers(1, 4), fill=st.sampled_from([0.0, 0.3]))
def test_bound_levels_of_small_random_crops_equal_the_plain_maxima(seed, h, w, block, levels,
                                                                   fill):
    """Crops narrower than a level's shift included: past the crop, bounds are the fill."""
    rng = np.random.default_rng(seed)
    coarse = np.full((h + 20, w + 20), fill, np.float32)
    coarse[10:10 + h, 10:10 + w] = rng.uniform(0.0, 1.0, (h, w)).astype(np.float32)
    got = bound_levels(coarse, block, levels, fill)
    prev = coarse
    for level in range(1, levels + 1):
        s = block << (level - 1)
        shifted = np.full((h + 20 + s, w + 20 + s), fill, np.float32)
        shifted[:h + 20, :w + 20] = prev
        want = np.maximum.reduce([shifted[:h + 20, :w + 20], shifted[s:, :w + 20],
                                  shifted[:h + 20, s:], shifted[s:, s:]])
        assert np.array_equal(got[level], want)
        prev = want


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(0, 3000), count=st.integers(1, 400),
       levels=st.sampled_from([2, 5, 1000]))
def test_top_first_is_the_full_stable_sorts_head(seed, n, count, levels):
    rng = np.random.default_rng(seed)
    values = (rng.integers(0, levels, n) / levels).astype(np.float32)   # many ties
    values[rng.random(n) < 0.05] = -0.0
    got = top_first(values, count)
    assert np.array_equal(got, best_first(values)[:count])
    if n > count:                                  # the head only, best first
        assert len(got) == count and values[got[0]] == values.max()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), h=st.integers(1, 60), w=st.integers(1, 60),
       block=st.integers(1, 5), levels=st.integers(0, 3), fill=st.sampled_from([0.0, 0.3]),
       known=st.booleans())
def test_compiled_bound_levels_equal_the_numpy_ones(seed, h, w, block, levels, fill, known):
    rng = np.random.default_rng(seed)
    coarse = np.full((h + 12, w + 9), fill, np.float32)
    coarse[5:5 + h, 3:3 + w] = (rng.random((h, w)) ** 3).astype(np.float32)
    support = ((5, 5 + h), (3, 3 + w)) if known else None
    got = bound_levels(coarse, block, levels, fill, support)
    want = bound_levels_reference(coarse, block, levels, fill, support)
    assert len(got) == len(want) == levels + 1
    for a, b in zip(got, want):
        assert a.dtype == b.dtype and np.array_equal(a, b)          # bit for bit


def test_compiled_bound_levels_on_a_real_field():
    from aslam_slam.core.correlative import LikelihoodField
    t = np.linspace(0.0, 1.0, 2000)[:, None]
    walls = np.concatenate((t * (12.0, 0.0), t * (0.0, 9.0), (3.0, 9.0) + t * (9.0, -2.0)))
    field = LikelihoodField(walls, 0.05, 0.08, margin_m=1.8)
    for levels in (1, 2, 3):
        got = bound_levels(field.coarse, 4, levels, 0.0, field._coarse_support)
        want = bound_levels_reference(field.coarse, 4, levels, 0.0, field._coarse_support)
        assert all(np.array_equal(a, b) for a, b in zip(got, want))
        assert got[-1].max() == 1.0

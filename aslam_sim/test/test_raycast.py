"""Tests for aslam_sim.raycast: exact distances, agreement with the naive loop, sensor model."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_sim.raycast import Scanner, cast_rays, cast_rays_naive
from aslam_sim.world import World


def box_world(glass_wall=False):
    """Return a 5 m x 5 m raster at 0.05 m; walls fill x, y < 0.5 and x, y >= 4.5."""
    occ = np.zeros((100, 100), bool)
    occ[:10, :] = occ[90:, :] = occ[:, :10] = occ[:, 90:] = True
    glass = None
    if glass_wall:
        occ[:, 60:62] = True            # a 0.1 m glass pane at x in [3.0, 3.1)
        glass = np.zeros_like(occ)
        glass[10:90, 60:62] = True
    return World(occ, 0.05, (0.0, 0.0), start_pose=(2.0, 2.5, 0.0), glass=glass)


def test_facing_walls_at_hand_computed_distances():
    w = box_world()
    ranges = cast_rays(w, 2.0, 2.5, [0.0, math.pi / 2, math.pi, -math.pi / 2], 10.0)
    np.testing.assert_allclose(ranges, [2.5, 2.0, 1.5, 2.0], atol=1e-9)
    # 45° from (2.0, 2.5): the wall x = 4.5 is 2.5 away in x, y = 4.5 is 2.0 away in y
    r = cast_rays(w, 2.0, 2.5, [math.pi / 4], 10.0)
    assert r[0] == pytest.approx(2.0 * math.sqrt(2), abs=1e-9)


def test_range_limit_gives_inf():
    w = box_world()
    r = cast_rays(w, 2.0, 2.5, [0.0, math.pi], 2.0)
    assert r[0] == np.inf and r[1] == pytest.approx(1.5)


def test_inside_a_wall_is_range_zero():
    w = box_world()
    assert cast_rays(w, 0.2, 2.5, [0.0], 10.0)[0] == 0.0


@settings(max_examples=60, deadline=None)
@given(st.floats(0.55, 4.45), st.floats(0.55, 4.45), st.floats(-math.pi, math.pi))
def test_random_rays_match_the_analytic_box(x, y, a):
    w = box_world()
    c, s = math.cos(a), math.sin(a)
    cands = []
    if c > 0:
        cands.append((4.5 - x) / c)
    if c < 0:
        cands.append((0.5 - x) / c)
    if s > 0:
        cands.append((4.5 - y) / s)
    if s < 0:
        cands.append((0.5 - y) / s)
    r = cast_rays(w, x, y, [a], 20.0)[0]
    assert r == pytest.approx(min(cands), abs=1e-9)


@pytest.mark.parametrize('world_name', ['paper_corridor', 'small_rooms'])
def test_vectorised_agrees_with_naive_loop(world_name):
    w = World.builtin(world_name)
    rng = np.random.default_rng(3)
    angles = -math.pi + np.arange(360) * (2 * math.pi / 360)
    cells = np.argwhere(w.reachable_mask(w.start_pose[:2]))
    for _ in range(3):
        iy, ix = cells[rng.integers(len(cells))]
        x, y = w.cell_center(ix, iy)
        x, y = x + rng.uniform(-0.02, 0.02), y + rng.uniform(-0.02, 0.02)
        fast = cast_rays(w, x, y, angles, 12.0)
        slow = cast_rays_naive(w, x, y, angles, 12.0)
        np.testing.assert_array_equal(np.isfinite(fast), np.isfinite(slow))
        finite = np.isfinite(fast)
        np.testing.assert_allclose(fast[finite], slow[finite], atol=1e-9)


def test_diagonal_one_cell_wall_does_not_leak():
    occ = np.zeros((60, 60), bool)
    for i in range(10, 50):
        occ[i, i] = True                 # a staircase line, 8-connected, one cell thick
    w = World(occ, 0.05, (0.0, 0.0), start_pose=(2.0, 0.5, 0.0))
    angles = np.linspace(math.pi / 2 + 0.05, math.pi - 0.05, 400)
    r = cast_rays(w, 2.0, 0.5, angles, 10.0)
    # every ray towards the upper left from below the line stops at the line, not the border
    hit_x = 2.0 + r * np.cos(angles)
    hit_y = 0.5 + r * np.sin(angles)
    assert np.all(np.abs(hit_x - hit_y) < 0.1)


def test_scanner_angles_are_relative_to_the_sensor_yaw():
    w = box_world()
    sc = Scanner(w, n_beams=4, glass_transmit_prob=0.0)
    np.testing.assert_allclose(sc.angles_rad, [-math.pi, -math.pi / 2, 0.0, math.pi / 2])
    r = sc.scan(2.0, 2.5, math.pi / 2)      # facing +y: beam 0 looks along -y in the world
    np.testing.assert_allclose(r, [2.0, 2.5, 2.0, 1.5], atol=1e-9)
    r = sc.scan(2.0, 2.5, 0.0, angles_rad=[0.0])
    np.testing.assert_allclose(r, [2.5])


def test_noise_statistics_match_the_setting():
    w = box_world()
    sc = Scanner(w, n_beams=2000, noise_std_m=0.02, glass_transmit_prob=0.0, seed=7)
    truth = cast_rays(w, 2.0, 2.5, sc.angles_rad, 30.0)
    errors = np.concatenate([sc.scan(2.0, 2.5, 0.0) - truth for _ in range(5)])
    assert abs(errors.mean()) < 0.002
    assert errors.std() == pytest.approx(0.02, rel=0.05)


def test_dropout_rate_and_seed_reproducibility():
    w = box_world()
    sc = Scanner(w, n_beams=5000, dropout_prob=0.1, glass_transmit_prob=0.0, seed=11)
    r = sc.scan(2.0, 2.5, 0.0)
    assert np.isinf(r).mean() == pytest.approx(0.1, abs=0.015)
    again = Scanner(w, n_beams=5000, dropout_prob=0.1, glass_transmit_prob=0.0, seed=11)
    np.testing.assert_array_equal(r, again.scan(2.0, 2.5, 0.0))


def test_range_min_drops_close_returns():
    w = box_world()
    sc = Scanner(w, n_beams=4, range_min_m=1.6, glass_transmit_prob=0.0)
    r = sc.scan(2.0, 2.5, 0.0)
    assert np.isinf(r[0]) and r[2] == pytest.approx(2.5)   # 1.5 m behind < range_min


@pytest.mark.parametrize('p', [0.0, 0.3, 1.0])
def test_glass_passes_beams_with_the_given_probability(p):
    w = box_world(glass_wall=True)
    sc = Scanner(w, n_beams=4000, glass_transmit_prob=p, seed=5)
    sc.angles_rad = np.zeros(4000)           # all beams at the pane, 1.0 m ahead
    r = sc.scan(2.0, 2.5, 0.0)
    through = np.isclose(r, 2.5)            # the far wall at x = 4.5
    stopped = np.isclose(r, 1.0)            # the glass at x = 3.0
    assert (through | stopped).all()
    assert through.mean() == pytest.approx(p, abs=0.03)


def test_glass_in_paper_corridor_is_seen_through_sometimes():
    w = World.builtin('paper_corridor')
    # from the corridor, look down through the lower glass panel (x 10..12.5, y -0.65..-0.5)
    angles = np.full(2000, -math.pi / 2)
    opaque = cast_rays(w, 11.0, 0.5, angles[:1], 12.0)[0]
    assert opaque == pytest.approx(1.0, abs=1e-9)
    rng = np.random.default_rng(0)
    r = cast_rays(w, 11.0, 0.5, angles, 12.0, glass_transmit_prob=0.5, rng=rng)
    beyond = r > 1.2
    assert 0.4 < beyond.mean() < 0.6
    assert np.all(r[beyond] > 1.15)


def test_scanner_rejects_bad_settings():
    w = box_world()
    with pytest.raises(ValueError, match='dropout_prob'):
        Scanner(w, dropout_prob=1.5)
    with pytest.raises(ValueError, match='range_min_m'):
        Scanner(w, range_min_m=5.0, range_max_m=4.0)

"""The empty-space skipping raycaster gives what the full crossing enumeration gives.

Four variants: numpy or compiled (raycast_kernel), each with and without skipping; the
numpy full enumeration is the reference.

Many random poses (some next to walls, some at cell corners) in several worlds: built-ins,
a glass box, a random clutter world with one-cell and diagonal walls; the same hits, the
same ranges, the same glass transmission draws for a seed, and the naive loop agrees too.
"""

import math

import numpy as np
import pytest

from aslam_sim import raycast
from aslam_sim.raycast import Scanner, cast_rays, cast_rays_naive, free_skip
from aslam_sim.world import World


def glass_box():
    occ = np.zeros((100, 120), bool)
    occ[:3, :] = occ[-3:, :] = occ[:, :3] = occ[:, -3:] = True
    occ[20:80, 60:62] = True
    glass = np.zeros_like(occ)
    glass[20:80, 60:62] = True
    occ[50, 20:40] = True                      # a one-cell wall
    for k in range(15):                        # a diagonal one-cell wall
        occ[70 - k, 80 + k] = True
    return World(occ, 0.05, (-1.0, 2.0), start_pose=(0.5, 3.0, 0.0), glass=glass,
                 name='glass_box')


def clutter(seed):
    rng = np.random.default_rng(seed)
    occ = rng.random((90, 140)) < 0.02        # scattered single cells
    occ[:1, :] = occ[-1:, :] = occ[:, :1] = occ[:, -1:] = True
    for _ in range(8):                         # a few blocks
        y, x = rng.integers(5, 80), rng.integers(5, 130)
        occ[y:y + rng.integers(1, 8), x:x + rng.integers(1, 8)] = True
    glass = np.zeros_like(occ)
    glass[40:60, 70] = True
    occ |= glass
    return World(occ, 0.1, (0.3, -0.7), start_pose=(5.0, 4.0, 0.0), glass=glass,
                 name=f'clutter{seed}')


WORLDS = {'paper_corridor': lambda: World.load('paper_corridor'),
          'small_rooms': lambda: World.load('small_rooms'),
          'glass_box': glass_box, 'clutter0': lambda: clutter(0), 'clutter1': lambda: clutter(1)}


def poses(world, n, seed):
    """Random poses in free cells, some snapped to cell corners and lines."""
    rng = np.random.default_rng(seed)
    free = np.argwhere(~world.occupied)
    picks = free[rng.integers(len(free), size=n)]
    xs, ys = world.cell_center(picks[:, 1], picks[:, 0])
    half = world.resolution / 2
    xs = xs + rng.uniform(-half, half, n)
    ys = ys + rng.uniform(-half, half, n)
    xs[::5] = np.round(xs[::5] / world.resolution) * world.resolution   # on grid lines
    ys[::7] = np.round(ys[::7] / world.resolution) * world.resolution
    return list(zip(xs, ys, rng.uniform(-math.pi, math.pi, n)))


@pytest.mark.parametrize('name', sorted(WORLDS))
def test_skipping_equals_full_enumeration_and_naive(name):
    world = WORLDS[name]()
    beams = -math.pi + np.arange(360) * (2 * math.pi / 360)
    beams[::90] = [0.0, math.pi / 2, math.pi, -math.pi / 2]   # axis-parallel rays too
    for i, (x, y, yaw) in enumerate(poses(world, 40, 7)):
        for max_range, p_glass in ((30.0, 0.5), (3.0, 0.0), (12.0, 1.0)):
            angles = beams + (0.0 if i % 4 == 0 else yaw)
            old = cast_rays(world, x, y, angles, max_range, p_glass,
                            np.random.default_rng(i), skip_empty=False, compiled=False)
            hit = np.isfinite(old)
            for skip_empty, compiled in ((True, False), (False, True), (True, True)):
                new = cast_rays(world, x, y, angles, max_range, p_glass,
                                np.random.default_rng(i), skip_empty=skip_empty,
                                compiled=compiled)
                assert np.array_equal(np.isfinite(old), np.isfinite(new))
                np.testing.assert_allclose(new[hit], old[hit], rtol=0, atol=1e-9)
            if p_glass == 0.0 and not world.glass.any():
                naive = cast_rays_naive(world, x, y, angles, max_range)
                both = np.isfinite(naive) & hit
                assert (np.isfinite(naive) == hit).mean() > 0.995
                np.testing.assert_allclose(new[both], naive[both], atol=1e-6)


def test_scanner_output_and_draws_unchanged_for_a_seed(monkeypatch):
    world = World.load('paper_corridor')
    kw = {'noise_std_m': 0.01, 'dropout_prob': 0.02, 'glass_transmit_prob': 0.5, 'seed': 5}
    fast, full = Scanner(world, **kw), Scanner(world, **kw)
    full_cast = raycast.cast_rays
    for x, y, yaw in poses(world, 30, 3):
        a = fast.scan(x, y, yaw)
        monkeypatch.setattr(raycast, 'cast_rays', lambda *args, **k: full_cast(
            *args, **k, skip_empty=False, compiled=False))
        b = full.scan(x, y, yaw)
        monkeypatch.setattr(raycast, 'cast_rays', full_cast)
        assert np.array_equal(np.isfinite(a), np.isfinite(b))
        np.testing.assert_allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=0, atol=1e-9)
    # the generators are in the same state: the same number of draws were taken
    assert fast.rng.random() == full.rng.random()


def test_skip_map_is_zero_at_walls_and_conservative():
    world = clutter(2)
    skip = free_skip(world)
    assert skip.shape == world.occupied.shape
    assert (skip[world.occupied] == 0).all()
    # skip is less than the distance between the cell's square and every wall cell's square
    walls = np.argwhere(world.occupied)
    rng = np.random.default_rng(0)
    for iy, ix in np.argwhere(skip > 0)[rng.integers((skip > 0).sum(), size=300)]:
        gap = np.maximum(np.abs(walls - (iy, ix)) - 1, 0)
        d = np.hypot(gap[:, 0], gap[:, 1]).min() * world.resolution
        assert skip[iy, ix] < d
        assert skip[iy, ix] > d - 0.1 * world.resolution      # and not much less
    assert skip.max() > 0

"""Tests for aslam_sim.coverage on hand-made grids."""

import numpy as np
import pytest

from aslam_sim.coverage import coverage, sample_grid
from aslam_sim.world import World


def room_world():
    """Return a 2 m x 1 m free room (0.1 m cells) inside a one-cell wall ring."""
    occ = np.zeros((12, 22), bool)      # border ring added by World
    return World(occ, 0.1, (-0.1, -0.1), start_pose=(0.5, 0.5, 0.0), aoi=(0.0, 1.0, 0.0, 1.0))


def test_fully_known_grid_is_100_percent():
    w = room_world()
    h, wd = w.shape
    grid = np.zeros((h, wd), np.int8)
    c = coverage(w, grid.ravel(), wd, h, w.resolution, w.origin_xy, robot_radius_m=0.1)
    assert c.aoi_pct == 100.0 and c.aoi_unknown_cells == 0
    assert c.aoi_cells == 10 * 10          # cell centres 0.05 .. 0.95 in x and y
    assert c.reachable_pct == 100.0 and c.reachable_cells == 20 * 10


def test_unknown_half_and_occupied_cells_count_as_known():
    w = room_world()
    h, wd = w.shape
    grid = np.full((h, wd), -1, np.int8)
    grid[:, :6] = 100                      # world x < 0.5: marked occupied, still "known"
    c = coverage(w, grid, wd, h, w.resolution, w.origin_xy, robot_radius_m=0.1)
    assert c.aoi_pct == pytest.approx(50.0)
    assert c.aoi_unknown_cells == 50
    assert c.aoi_false_occupied_cells == 50
    assert c.reachable_pct == pytest.approx(25.0)


def test_grid_with_other_resolution_and_origin_is_sampled_at_cell_centres():
    w = room_world()
    # a coarse 0.5 m grid whose origin is offset; it covers x in [0.3, 1.3), y in [-1, 2)
    grid = np.zeros((6, 2), np.int8)
    c = coverage(w, grid, 2, 6, 0.5, (0.3, -1.0), robot_radius_m=0.1)
    # AOI cell centres are x = 0.05 .. 0.95; those >= 0.3 (0.35 .. 0.95) are 7 of 10 columns
    assert c.aoi_pct == pytest.approx(70.0)
    sampled = sample_grid(w, grid, 2, 6, 0.5, (0.3, -1.0))
    assert sampled.shape == w.shape
    # world columns 0..3 have centres -0.05 .. 0.25, columns 4..13 centres 0.35 .. 1.25
    assert (sampled[:, :4] == -1).all() and (sampled[:, 4:14] == 0).all()
    assert (sampled[:, 14:] == -1).all()


def test_aoi_override_and_empty_aoi():
    w = room_world()
    h, wd = w.shape
    grid = np.zeros((h, wd), np.int8)
    c = coverage(w, grid, wd, h, w.resolution, w.origin_xy, aoi=(5.0, 6.0, 5.0, 6.0))
    assert c.aoi_cells == 0 and c.aoi_pct == 0.0


def test_unreachable_room_is_not_in_the_reachable_share():
    occ = np.zeros((20, 40), bool)
    occ[:, 20] = True                      # a closed wall splits the world in two
    w = World(occ, 0.1, (0.0, 0.0), start_pose=(0.5, 1.0, 0.0), aoi=(0.0, 4.0, 0.0, 2.0))
    grid = np.full((20, 40), -1, np.int8)
    grid[:, :20] = 0                       # only the start side is mapped
    c = coverage(w, grid, 40, 20, 0.1, (0.0, 0.0), robot_radius_m=0.2)
    assert c.reachable_pct == 100.0
    assert c.aoi_pct == pytest.approx(50.0, abs=3.0)


def test_paper_corridor_blank_map_is_zero():
    w = World.builtin('paper_corridor')
    c = coverage(w, np.full(10, -1, np.int8), 5, 2, 0.05, (0.0, 0.0))
    assert c.aoi_pct == 0.0 and c.aoi_cells > 25000
    assert c.reachable_unknown_cells == c.reachable_cells > c.aoi_cells

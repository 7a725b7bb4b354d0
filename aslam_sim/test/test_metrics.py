"""Tests for aslam_sim.metrics on hand-made worlds and maps with known answers."""

import numpy as np
import pytest
from scipy import ndimage

from aslam_sim.metrics import (
    coverage,
    exploration_path_m,
    finished_at_home,
    map_accuracy,
    path_to_coverage,
    reachable_free_mask,
    sample_grid,
    timeline_row,
    trajectory_error,
)
from aslam_sim.world import World


def room_world():
    """Return a 2 m x 1 m free room (0.1 m cells) inside a one-cell wall ring."""
    occ = np.zeros((12, 22), bool)      # border ring added by World
    return World(occ, 0.1, (-0.1, -0.1), start_pose=(0.5, 0.5, 0.0), aoi=(0.0, 1.0, 0.0, 1.0))


def test_fully_known_grid_is_100_percent():
    w = room_world()
    h, wd = w.shape
    grid = np.zeros((h, wd), np.int8)
    c = coverage(w, grid.ravel(), wd, h, w.resolution, w.origin_xy)
    assert c.aoi_pct == 100.0 and c.aoi_unknown_cells == 0
    assert c.aoi_cells == 10 * 10          # cell centres 0.05 .. 0.95 in x and y
    assert c.reachable_pct == 100.0 and c.reachable_cells == 20 * 10


def test_unknown_half_and_occupied_cells_count_as_known():
    w = room_world()
    h, wd = w.shape
    grid = np.full((h, wd), -1, np.int8)
    grid[:, :6] = 100                      # world x < 0.5: marked occupied, still "known"
    c = coverage(w, grid, wd, h, w.resolution, w.origin_xy)
    assert c.aoi_pct == pytest.approx(50.0)
    assert c.aoi_unknown_cells == 50
    assert c.aoi_false_occupied_cells == 50
    # no robot-radius inflation: all 200 floor cells count, 5 of 20 columns are known
    assert c.reachable_cells == 200 and c.reachable_pct == pytest.approx(25.0)


def test_grid_with_other_resolution_and_origin_is_sampled_at_cell_centres():
    w = room_world()
    # a coarse 0.5 m grid whose origin is offset; it covers x in [0.3, 1.3), y in [-1, 2)
    grid = np.zeros((6, 2), np.int8)
    c = coverage(w, grid, 2, 6, 0.5, (0.3, -1.0))
    # AOI cell centres are x = 0.05 .. 0.95; those >= 0.3 (0.35 .. 0.95) are 7 of 10 columns
    assert c.aoi_pct == pytest.approx(70.0)
    # floor centres 0.05 .. 1.95: 0.35 .. 1.25 are inside the built map, 10 of 20 columns
    assert c.reachable_pct == pytest.approx(50.0)
    sampled = sample_grid(w, grid, 2, 6, 0.5, (0.3, -1.0))
    assert sampled.shape == w.shape
    # world columns 0..3 have centres -0.05 .. 0.25, columns 4..13 centres 0.35 .. 1.25
    assert (sampled[:, :4] == -1).all() and (sampled[:, 4:14] == 0).all()
    assert (sampled[:, 14:] == -1).all()


def test_finer_built_map_with_a_negative_offset_origin():
    w = room_world()
    # 0.05 m cells from (-1, -1): 80 x 80 cells reach x, y < 3; unknown where world x < 1.0
    grid = np.zeros((80, 80), np.int8)
    grid[:, :40] = -1
    c = coverage(w, grid, 80, 80, 0.05, (-1.0, -1.0))
    assert c.reachable_pct == pytest.approx(50.0)     # floor columns x = 1.05 .. 1.95 known
    assert c.aoi_pct == 0.0


def test_aoi_override_and_empty_aoi():
    w = room_world()
    h, wd = w.shape
    grid = np.zeros((h, wd), np.int8)
    c = coverage(w, grid, wd, h, w.resolution, w.origin_xy, aoi=(5.0, 6.0, 5.0, 6.0))
    assert c.aoi_cells == 0 and c.aoi_pct == 0.0


def test_a_closed_off_pocket_is_not_reachable_free_space():
    occ = np.zeros((20, 40), bool)
    occ[:, 20] = True                      # a closed wall splits the world in two
    w = World(occ, 0.1, (0.0, 0.0), start_pose=(0.5, 1.0, 0.0), aoi=(0.0, 4.0, 0.0, 2.0))
    grid = np.full((20, 40), -1, np.int8)
    grid[:, :20] = 0                       # only the start side is mapped
    c = coverage(w, grid, 40, 20, 0.1, (0.0, 0.0))
    assert c.reachable_cells == 18 * 19    # rows 1..18, columns 1..19
    assert c.reachable_pct == 100.0
    assert c.aoi_pct == pytest.approx(50.0, abs=3.0)


def test_a_diagonal_one_cell_gap_connects_but_a_robot_could_not_pass():
    occ = np.zeros((10, 10), bool)
    occ[:5, 5] = True                      # a staircase wall: column 5 below row 5, ...
    occ[5:, 4] = True                      # ... column 4 from row 5 up
    w = World(occ, 0.1, (0.0, 0.0), start_pose=(0.25, 0.25, 0.0))
    # cells (4, 4) and (5, 5) touch only at a corner: 4-connected, the two sides are apart
    four, count = ndimage.label(~w.occupied)
    assert count == 2 and four[2, 2] != four[2, 8]
    reach = reachable_free_mask(w)
    assert reach[2, 2] and reach[2, 8] and reach[8, 8] and reach[8, 2]
    assert reach.sum() == (~w.occupied).sum() == 8 * 8 - 8
    assert not w.reachable_floor_mask((0.25, 0.25), 0.05)[2, 8]   # the old, inflated view


def test_start_on_a_wall_cell_moves_to_the_nearest_free_cell_and_a_boxed_start_is_empty():
    w = room_world()
    assert reachable_free_mask(w, (-0.05, 0.5)).sum() == 200      # start on the border wall
    occ = np.ones((30, 30), bool)
    occ[14:16, 14:16] = False
    boxed = World(occ, 0.1, (0.0, 0.0), start_pose=(0.05, 0.05, 0.0))
    assert reachable_free_mask(boxed).sum() == 0


def test_reachable_mask_is_cached_and_returned_as_a_copy():
    w = room_world()
    first = reachable_free_mask(w)
    first[:] = False
    assert reachable_free_mask(w).sum() == 200
    w.occupied = w.occupied.copy()
    w.occupied[:, 10] = True                               # a new wall: recomputed
    assert reachable_free_mask(w).sum() == 90


def test_paper_corridor_blank_map_is_zero():
    w = World.builtin('paper_corridor')
    c = coverage(w, np.full(10, -1, np.int8), 5, 2, 0.05, (0.0, 0.0))
    assert c.aoi_pct == 0.0 and c.aoi_cells > 25000
    assert c.reachable_unknown_cells == c.reachable_cells > c.aoi_cells


# ---- map accuracy -----------------------------------------------------------------------------

def box_world():
    """Return a 1 m x 1 m room (0.1 m cells, walls = the one-cell border ring) at (0, 0)."""
    return World(np.zeros((12, 12), bool), 0.1, (0.0, 0.0), start_pose=(0.6, 0.6, 0.0))


def truth_grid(w):
    return np.where(w.occupied, 100, 0).astype(np.int8)


def test_a_perfect_map_is_fully_accurate():
    w = box_world()
    acc = map_accuracy(w, truth_grid(w), 12, 12, 0.1, (0.0, 0.0))
    assert acc['true_walls_found_pct'] == 100.0 and acc['built_walls_true_pct'] == 100.0
    assert acc['true_wall_cells'] == 12 * 4 - 4    # the ring (corners face a floor corner)
    assert acc['built_wall_cells'] == 44


def test_walls_one_cell_off_count_and_two_cells_off_do_not():
    w = box_world()
    grid = np.zeros((12, 12), np.int8)
    grid[:, 1] = 100                               # the left wall drawn one cell inside
    acc = map_accuracy(w, grid, 12, 12, 0.1, (0.0, 0.0))
    assert acc['built_walls_true_pct'] == 100.0
    # within one cell: the left wall (12 cells) and two cells of the top and bottom walls each
    assert acc['true_walls_found_pct'] == pytest.approx(100.0 * 16 / 44, abs=1e-3)
    grid = np.zeros((12, 12), np.int8)
    grid[2:10, 3] = 100                            # two cells inside: neither way counts
    acc = map_accuracy(w, grid, 12, 12, 0.1, (0.0, 0.0))
    assert acc['built_walls_true_pct'] == 0.0 and acc['true_walls_found_pct'] == 0.0


def test_accuracy_with_an_offset_coarser_map_and_an_empty_map():
    w = box_world()
    # 0.2 m cells from (-0.2, -0.2): built cell column 1 spans x in [0, 0.2) (the left wall)
    grid = np.zeros((8, 8), np.int8)
    grid[1:7, 1] = 100
    grid[4, 3] = 100                               # a phantom wall in the middle of the room
    acc = map_accuracy(w, grid, 8, 8, 0.2, (-0.2, -0.2))
    assert acc['tolerance_cells'] == 2
    assert acc['built_wall_cells'] == 7
    assert acc['built_walls_true_pct'] == pytest.approx(100.0 * 6 / 7, abs=1e-3)
    assert acc['true_walls_found_pct'] >= 100.0 * 12 / 44
    empty = map_accuracy(w, np.full((8, 8), -1, np.int8), 8, 8, 0.2, (-0.2, -0.2))
    assert empty['built_walls_true_pct'] is None and empty['true_walls_found_pct'] == 0.0


# ---- path metrics -----------------------------------------------------------------------------

def line_trajectory(n=11):
    t = np.arange(n, dtype=float)
    return np.column_stack([t, t, np.zeros(n), np.zeros(n)])      # 1 m per second along x


def test_path_to_coverage_uses_the_reachable_column():
    w = room_world()
    grid = np.zeros(w.shape, np.int8)
    cov = coverage(w, grid, w.shape[1], w.shape[0], 0.1, w.origin_xy)
    row = timeline_row(cov, 3.0, 2.5)
    assert row == (3.0, 100.0, 2.5, 100.0)
    timeline = [(0.0, 50.0, 0.0, 40.0), (1.0, 99.9, 1.0, 94.0), (2.0, 100.0, 2.0, 96.0),
                (3.0, 100.0, 3.0, 99.5)]
    assert path_to_coverage(timeline, 95.0) == 2.0
    assert path_to_coverage(timeline, 99.0) == 3.0
    assert path_to_coverage(timeline, 99.9) is None
    assert path_to_coverage([(0.0, 99.0, 1.0)], 95.0) is None     # an old 3-column row
    assert path_to_coverage(None, 95.0) is None


def test_exploration_path_ends_when_the_robot_was_last_at_the_last_goal():
    gt = line_trajectory()
    gt = np.vstack([gt, gt[::-1][1:] + [11, 0, 0, 0]])             # 10 m out, 10 m back
    goals = [{'x': 4.0, 'y': 0.0}, {'x': 10.0, 'y': 0.0}]
    assert exploration_path_m(gt, goals, 0.2) == pytest.approx(10.0)
    assert exploration_path_m(gt, [{'x': 10.0, 'y': 3.0}], 0.2) == pytest.approx(10.0)
    assert exploration_path_m(gt, [], 0.2) is None
    assert finished_at_home(gt, (0.0, 0.0)) is True
    assert finished_at_home(gt[:5], (0.0, 0.0)) is False
    assert finished_at_home(np.zeros((0, 4)), (0.0, 0.0)) is None


def test_trajectory_error_interpolates_the_reference():
    ref = line_trajectory()
    est = ref[::2].copy()
    est[:, 0] += 0.5                                # between reference stamps
    est[:, 1] += 0.5
    est[:, 2] += 0.3
    assert trajectory_error(est[:-1], ref) == pytest.approx(0.3)
    assert trajectory_error(est + [100, 0, 0, 0], ref) is None

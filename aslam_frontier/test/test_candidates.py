"""Algorithm 1's candidate test on hand-made grids, and vectorised == per-cell reference."""

from hypothesis import given, settings
from hypothesis import strategies as st
import hypothesis.extra.numpy as hnp
import numpy as np
import pytest

from aslam_frontier.core.candidates import (
    candidate_cells,
    candidate_cells_loop,
    relaxed_candidate_cells,
)

# cells of the 5 x 5 window outside the centre's plus: where unknown cells may go
OFF_PLUS = [(i, j) for i in range(5) for j in range(5)
            if not (abs(i - 2) + abs(j - 2) <= 1)]


def window(unknown_count):
    """Return a 5 x 5 free grid with unknown_count unknown cells outside the centre's plus."""
    grid = np.zeros((5, 5), np.int8)
    for i, j in OFF_PLUS[:unknown_count]:
        grid[i, j] = -1
    return grid


@pytest.mark.parametrize('unknown, expected', [(0, False), (8, False), (9, True), (20, True)])
def test_paper_5x5_example_one_third_unknown(unknown, expected):
    mask = candidate_cells(window(unknown))
    assert mask[2, 2] == expected
    assert mask.sum() == int(expected)  # only the centre has a whole window inside the grid


def test_one_occupied_cell_in_window_rejects():
    grid = window(12)
    grid[0, 0] = 1
    assert not candidate_cells(grid).any()


@pytest.mark.parametrize('cell', [(1, 2), (3, 2), (2, 1), (2, 3), (2, 2)])
def test_plus_must_be_free(cell):
    grid = window(12)
    grid[cell] = -1
    assert not candidate_cells(grid)[2, 2]


def test_straight_frontier_edge_has_no_candidate_but_relaxed_does():
    grid = np.zeros((12, 12), np.int8)
    grid[7:, :] = -1   # clean straight edge between free rows 0..6 and unknown rows 7..11
    assert not candidate_cells(grid).any()
    relaxed = relaxed_candidate_cells(grid)
    assert relaxed[6, 2:-2].all() and relaxed.sum() == 8  # only row 6 sees >= 9 unknown


def test_small_grids_have_no_candidates():
    assert not candidate_cells(np.zeros((4, 9), np.int8)).any()
    assert candidate_cells(np.zeros((0, 0), np.int8)).shape == (0, 0)


@settings(max_examples=40, deadline=None)
@given(hnp.arrays(np.int8, st.tuples(st.integers(5, 14), st.integers(5, 14)),
                  elements=st.sampled_from([-1, -1, 0, 0, 0, 1])))
def test_vectorised_equals_per_cell_loop(grid):
    assert np.array_equal(candidate_cells(grid), candidate_cells_loop(grid))

"""Candidate cells of the paper's Algorithm 1, vectorised (no per-cell Python loop).

Cell (i, j) is a candidate when it and its 4 direct neighbours are free, and the 5 x 5 window
centred on it holds no occupied cell and at least 1/3 of its 25 cells unknown (>= 9 cells).
Only cells whose whole window lies inside the grid are tested.
"""

import numpy as np

from aslam_common.grid import FREE, OCCUPIED, UNKNOWN

WINDOW = 5
MIN_UNKNOWN = 9  # smallest count >= 25 / 3


def window_sums(mask):
    """Return the 5 x 5 window sums of a bool mask (H, W) over valid windows: (H - 4, W - 4)."""
    a = mask.view(np.uint8)
    rows = a[:, 0:-4] + a[:, 1:-3]
    for k in (2, 3):
        rows += a[:, k:k - 4]
    rows += a[:, 4:]
    out = rows[0:-4] + rows[1:-3]
    for k in (2, 3):
        out += rows[k:k - 4]
    out += rows[4:]
    return out


def candidate_cells(grid):
    """Return the bool mask (H, W) of Algorithm 1's candidate cells of a 0/1/-1 grid."""
    grid = np.asarray(grid)
    mask = np.zeros(grid.shape, bool)
    if grid.shape[0] < WINDOW or grid.shape[1] < WINDOW:
        return mask
    free = grid == FREE
    inner = free[2:-2, 2:-2] & free[1:-3, 2:-2]
    inner &= free[3:-1, 2:-2]
    inner &= free[2:-2, 1:-3]
    inner &= free[2:-2, 3:-1]
    inner &= window_sums(grid == OCCUPIED) == 0
    inner &= window_sums(grid == UNKNOWN) >= MIN_UNKNOWN
    mask[2:-2, 2:-2] = inner
    return mask


def relaxed_candidate_cells(grid, unknown=None):
    """Return candidates without the 4-neighbour test: straight frontier edges qualify too.

    Used only by the frontier fallback of goal selection, when Algorithm 1 finds nothing left
    but the map still has free/unknown edges (a clean straight edge has no Algorithm 1
    candidate: the cells beside it see at most 5 unknown cells, or an unknown neighbour).
    unknown: the bool mask (H, W) of the unknown cells that count (default: all of them); the
    fallback passes those inside the area of interest, so a doorway on the AOI border looking
    into a room outside it is no frontier.
    """
    grid = np.asarray(grid)
    mask = np.zeros(grid.shape, bool)
    if grid.shape[0] < WINDOW or grid.shape[1] < WINDOW:
        return mask
    if unknown is None:
        unknown = grid == UNKNOWN
    inner = grid[2:-2, 2:-2] == FREE
    inner &= window_sums(grid == OCCUPIED) == 0
    inner &= window_sums(np.asarray(unknown, bool)) >= MIN_UNKNOWN
    mask[2:-2, 2:-2] = inner
    return mask


def candidate_cells_loop(grid):
    """Return the same mask as candidate_cells with a per-cell loop (reference for tests/bench)."""
    grid = np.asarray(grid)
    h, w = grid.shape
    mask = np.zeros(grid.shape, bool)
    for i in range(2, h - 2):
        for j in range(2, w - 2):
            if not (grid[i, j] == FREE and grid[i - 1, j] == FREE and grid[i + 1, j] == FREE
                    and grid[i, j - 1] == FREE and grid[i, j + 1] == FREE):
                continue
            occupied = unknown = 0
            for di in range(-2, 3):
                for dj in range(-2, 3):
                    value = grid[i + di, j + dj]
                    occupied += value == OCCUPIED
                    unknown += value == UNKNOWN
            mask[i, j] = occupied == 0 and 3 * unknown >= WINDOW * WINDOW
    return mask

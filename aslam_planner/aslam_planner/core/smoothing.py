"""Path shortcutting (line of sight on the inflated grid) and waypoint spacing.

A shortcut between two cells of an A* path replaces the cells in between when the straight
segment crosses only traversable cells and costs no more than the grid path it replaces (within
``tolerance``), so shortcuts keep the wall-distance preference and stay out of unknown space
that the cost grid makes expensive.
"""

import numpy as np

from aslam_planner.core.astar import CARDINAL, DIAGONAL

_SAMPLES_PER_CELL = 4


def segment_cells(a_cell, b_cell):
    """Return the cells (M, 2) a straight segment between two cell centres passes through.

    Sampled at a quarter cell, so corner-grazing cells are included too.
    """
    a = np.asarray(a_cell, float)
    b = np.asarray(b_cell, float)
    n = int(np.ceil(np.abs(b - a).max() * _SAMPLES_PER_CELL)) + 1
    t = np.linspace(0.0, 1.0, n)[:, None]
    return np.rint(a + t * (b - a)).astype(np.int64)


def segment_cost(cost_grid, a_cell, b_cell):
    """Return the model cost of driving straight from a to b, or np.inf if a cell is blocked.

    Same units as astar.path_cost: mean entry cost along the segment x length x CARDINAL.
    """
    cells = segment_cells(a_cell, b_cell)
    costs = cost_grid[cells[:, 0], cells[:, 1]]
    if (costs[1:] <= 0).any():
        return np.inf
    length = float(np.hypot(*(np.asarray(b_cell, float) - np.asarray(a_cell, float))))
    return float(costs[1:].mean()) * length * CARDINAL if len(costs) > 1 else 0.0


def shortcut(cost_grid, cells, tolerance=0.02):
    """Return indices into cells (N, 2) of the corners of a shortcut path (first and last kept).

    From each corner, jumps ahead by doubling steps while the segment is clear and no more
    expensive than (1 + tolerance) x the grid path, then bisects back to the farthest such cell.
    """
    cells = np.asarray(cells)
    n = len(cells)
    if n <= 2:
        return np.arange(n)
    steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
    step_cost = cost_grid[cells[1:, 0], cells[1:, 1]] * np.where(steps == 2, DIAGONAL, CARDINAL)
    prefix = np.concatenate([[0.0], np.cumsum(step_cost, dtype=float)])

    def ok(i, j):
        limit = (prefix[j] - prefix[i]) * (1.0 + tolerance)
        return segment_cost(cost_grid, cells[i], cells[j]) <= limit

    kept = [0]
    i = 0
    while i < n - 1:
        good, step = i + 1, 1
        bad = None
        while True:
            j = min(i + 2 * step, n - 1)
            if j == good:
                break
            if ok(i, j):
                good, step = j, 2 * step
                if j == n - 1:
                    break
            else:
                bad = j
                break
        if bad is not None:
            while bad - good > 1:
                mid = (good + bad) // 2
                if ok(i, mid):
                    good = mid
                else:
                    bad = mid
        kept.append(good)
        i = good
    return np.asarray(kept)


def space_waypoints(xy, spacing_m):
    """Return xy (N, 2) with points added so no two consecutive ones are over spacing_m apart.

    spacing_m <= 0 returns xy unchanged (corners only: the fewest bytes over the radio link).
    """
    xy = np.asarray(xy, float)
    if spacing_m <= 0.0 or len(xy) < 2:
        return xy
    out = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:]):
        pieces = max(1, int(np.ceil(np.hypot(*(b - a)) / spacing_m - 1e-9)))
        t = (np.arange(1, pieces + 1) / pieces)[:, None]
        out.append(a + t * (b - a))
    return np.concatenate(out)


def path_length_m(xy):
    """Return the length [m] of a polyline (N, 2)."""
    xy = np.asarray(xy, float)
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0

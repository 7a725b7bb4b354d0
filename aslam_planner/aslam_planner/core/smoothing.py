"""Path shortcutting (line of sight on the inflated grid) and waypoint spacing.

A shortcut between two cells of an A* path replaces the cells in between when the straight
segment crosses only traversable cells and costs no more than the grid path it replaces (within
``tolerance``), so shortcuts keep the wall-distance preference and stay out of unknown space
that the cost grid makes expensive. Given the clearance map, a shortcut also never passes
closer to a wall than the cells it replaces did (up to ``preferred_clearance_m``, beyond which
more room is of no use): a cheap straight line must not cut the inside of a corner that the
A* path rounded at a distance.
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


def line_cells(a_cell, b_cell):
    """Return the cells (M, 2) entered along a straight segment, one per major-axis step.

    The start cell is excluded (it is not entered); a Bresenham line.
    """
    a = np.asarray(a_cell, np.int64)
    b = np.asarray(b_cell, np.int64)
    steps = int(np.abs(b - a).max())
    t = (np.arange(1, steps + 1) / max(steps, 1))[:, None]
    return np.floor(a + t * (b - a) + 0.5).astype(np.int64)


def segment_cost(cost_grid, a_cell, b_cell):
    """Return the model cost of driving straight from a to b, or np.inf if a cell is blocked.

    Same units as astar.path_cost: one cell is entered per step along the major axis (a
    Bresenham line), each charged its cost x (segment length / steps) x CARDINAL, so straight
    and diagonal runs cost exactly what A* charges for them. Blocked cells are looked for on a
    denser sampling that includes corner-grazing cells.
    """
    a = np.asarray(a_cell, np.int64)
    b = np.asarray(b_cell, np.int64)
    steps = int(np.abs(b - a).max())
    if steps == 0:
        return 0.0
    swept = segment_cells(a, b)
    if (cost_grid[swept[:, 0], swept[:, 1]] <= 0).any() and steps > 1:
        return np.inf
    cells = line_cells(a, b)
    costs = cost_grid[cells[:, 0], cells[:, 1]]
    if (costs <= 0).any():
        return np.inf
    length = float(np.hypot(*(b - a)))
    return float(costs.sum()) * length / steps * CARDINAL


def shortcut(cost_grid, cells, tolerance=0.02, clearance=None, preferred_clearance_m=np.inf):
    """Return indices into cells (N, 2) of the corners of a shortcut path (first and last kept).

    From each corner, jumps ahead by doubling steps while the segment is clear and no more
    expensive than (1 + tolerance) x the grid path, then bisects back to the farthest such cell;
    so the whole shortcut path costs at most (1 + tolerance) x the A* path. With ``clearance``
    (H, W) [m], a segment is also refused when a cell it enters has less clearance than
    min(the least clearance of the path cells it replaces, preferred_clearance_m).
    """
    cells = np.asarray(cells)
    n = len(cells)
    if n <= 2:
        return np.arange(n)
    steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
    step_cost = cost_grid[cells[1:, 0], cells[1:, 1]] * np.where(steps == 2, DIAGONAL, CARDINAL)
    prefix = np.concatenate([[0.0], np.cumsum(step_cost, dtype=float)])
    path_clearance = None
    if clearance is not None:
        path_clearance = np.minimum(clearance[cells[:, 0], cells[:, 1]], preferred_clearance_m)

    def ok(i, j):
        limit = (prefix[j] - prefix[i]) * (1.0 + tolerance)
        if not segment_cost(cost_grid, cells[i], cells[j]) <= limit:
            return False
        if path_clearance is None or j <= i + 1:
            return True
        line = line_cells(cells[i], cells[j])
        return bool(clearance[line[:, 0], line[:, 1]].min() >= path_clearance[i:j + 1].min())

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
    return _drop_collinear(cells, np.asarray(kept), ok)


def _drop_collinear(cells, kept, ok):
    """Return kept without corners on the straight line through their neighbours.

    A corner is dropped only when ok(i, j) accepts the merged segment (its sampled cells and
    cost can differ from those of the two pieces).
    """
    out = [int(kept[0])]
    for k in range(1, len(kept) - 1):
        a, b, c = cells[out[-1]], cells[kept[k]], cells[kept[k + 1]]
        d1, d2 = b - a, c - b
        straight = d1[0] * d2[1] - d1[1] * d2[0] == 0 and (d1 * d2).sum() > 0
        if not (straight and ok(out[-1], int(kept[k + 1]))):
            out.append(int(kept[k]))
    out.append(int(kept[-1]))
    return np.asarray(out)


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

"""Line of sight on the 0/1/-1 grid: a snapped goal must see the frontier it was snapped from.

A candidate in space too narrow for the robot (a slot between shelves) snaps to the nearest
cell the robot can stand on, which may lie behind a wall; from there the frontier can never be
observed, and the robot drives to it, refuses it and tries its neighbour, cell after cell.
Goals are therefore snapped to the nearest standing cell with a clear line of sight (no
occupied cell on the segment) to the candidate, or not at all.
"""

import numpy as np

from aslam_common.grid import OCCUPIED


def _samples(n_cells):
    """Return sampling fractions along a segment n_cells long (half-cell steps, ends dropped)."""
    steps = max(2, int(np.ceil(2.0 * n_cells)))
    return np.arange(1, steps) / steps


def line_of_sight(grid, from_cells, to_cell):
    """Return True where the segment from each cell (N, 2) (iy, ix) to to_cell meets no wall."""
    grid = np.asarray(grid)
    a = np.asarray(from_cells, float).reshape(-1, 2)
    if not len(a):
        return np.zeros(0, bool)
    b = np.asarray(to_cell, float)
    t = _samples(np.abs(a - b).max())
    pts = np.rint(a[:, None, :] + (b - a)[:, None, :] * t[None, :, None]).astype(np.int64)
    pts[..., 0] = np.clip(pts[..., 0], 0, grid.shape[0] - 1)
    pts[..., 1] = np.clip(pts[..., 1], 0, grid.shape[1] - 1)
    return ~(grid[pts[..., 0], pts[..., 1]] == OCCUPIED).any(axis=1)


def visible_snap(grid, labels, label, cell, max_distance_cells):
    """Return the cell of component label nearest to cell that sees it, within range; or None.

    labels: where goals may stand, by component (FreeSpace.goal_labels); cell: (iy, ix).
    """
    r = int(np.ceil(max_distance_cells))
    h, w = labels.shape
    y0, x0 = max(0, cell[0] - r), max(0, cell[1] - r)
    y1, x1 = min(h, cell[0] + r + 1), min(w, cell[1] + r + 1)
    if y0 >= y1 or x0 >= x1:
        return None
    found = np.argwhere(labels[y0:y1, x0:x1] == label) + (y0, x0)
    if not len(found):
        return None
    d2 = ((found - np.asarray(cell)) ** 2).sum(axis=1)
    keep = d2 <= max_distance_cells * max_distance_cells
    found, d2 = found[keep], d2[keep]
    order = np.argsort(d2, kind='stable')
    for chunk in range(0, len(order), 64):       # nearest first; usually the first chunk
        idx = order[chunk:chunk + 64]
        seen = np.flatnonzero(line_of_sight(grid, found[idx], cell))
        if len(seen):
            best = found[idx[seen[0]]]
            return (int(best[0]), int(best[1]))
    return None

"""Reference shortest paths with scipy.sparse.csgraph, for tests and the planner bench.

Same cost model as astar.py; slow (the whole graph is built), never used for planning.
"""

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from aslam_planner.core.astar import CARDINAL, DIAGONAL

_MOVES = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def grid_graph(cost_grid):
    """Return the 8-connected grid as a sparse (H*W, H*W) matrix of step costs."""
    cost_grid = np.asarray(cost_grid, np.int64)
    h, w = cost_grid.shape
    index = np.arange(h * w).reshape(h, w)
    rows, cols, weights = [], [], []
    for dy, dx in _MOVES:
        src = index[max(0, -dy):h - max(0, dy), max(0, -dx):w - max(0, dx)]
        dst = index[max(0, dy):h - max(0, -dy) or None, max(0, dx):w - max(0, -dx) or None]
        entry = cost_grid.ravel()[dst.ravel()]
        keep = entry > 0
        rows.append(src.ravel()[keep])
        cols.append(dst.ravel()[keep])
        weights.append(entry[keep] * (DIAGONAL if dy and dx else CARDINAL))
    return coo_matrix((np.concatenate(weights).astype(float),
                       (np.concatenate(rows), np.concatenate(cols))), shape=(h * w, h * w)).tocsr()


def dijkstra_cost(cost_grid, start_cell, goal_cell, graph=None):
    """Return the optimal path cost between two cells (np.inf when unreachable)."""
    shape = np.shape(cost_grid)
    if graph is None:
        graph = grid_graph(cost_grid)
    start = start_cell[0] * shape[1] + start_cell[1]
    goal = goal_cell[0] * shape[1] + goal_cell[1]
    return float(dijkstra(graph, indices=start, directed=True)[goal])

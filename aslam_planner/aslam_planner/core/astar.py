"""8-connected A* with the octile heuristic on an integer cost grid (python-tcod's compiled A*).

Path cost model, shared with the Dijkstra reference in ``dijkstra.py``: a step into cell b costs
``cost[b] * CARDINAL`` (straight) or ``cost[b] * DIAGONAL`` (diagonal); cost <= 0 = blocked.
99 / 70 approximates sqrt(2) to 0.005 %. The implementation was chosen by measurement
(bench/bench_planner.py): tcod's A* returns the Dijkstra-optimal cost and is the fastest exact
option once its per-search set-up is reused (``GridAStar``); scikit-image's MCP and scipy's
csgraph are Dijkstra searches, and pyastar2d prices a diagonal step like a straight one.
"""

from dataclasses import dataclass

import numpy as np
import tcod.path

CARDINAL = 70
DIAGONAL = 99
_UNREACHED = np.iinfo(np.int32).max


@dataclass
class AStarResult:
    """Cells (N, 2) as (iy, ix) from start to goal inclusive, and the path cost (model units)."""

    cells: np.ndarray
    cost: int


def path_cost(cost_grid, cells):
    """Return the model cost of a cell path (N, 2): sum of entry cost x step weight."""
    cells = np.asarray(cells)
    if len(cells) < 2:
        return 0
    steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
    weight = np.where(steps == 2, DIAGONAL, CARDINAL)
    return int((cost_grid[cells[1:, 0], cells[1:, 1]].astype(np.int64) * weight).sum())


class GridAStar:
    """A* searches on one cost grid, reusing tcod's graph and work arrays between searches.

    Allocating tcod's distance and traversal arrays costs ~10 ms on a 1-Mcell grid, more than
    a typical search; resetting them costs ~2 ms. Not thread-safe: one search at a time.
    """

    def __init__(self, cost_grid):
        self.cost = np.ascontiguousarray(cost_grid, dtype=np.int32)
        positive = self.cost[self.cost > 0]
        self._greed = int(positive.min()) if positive.size else 1
        self._graph = tcod.path.SimpleGraph(cost=self.cost, cardinal=CARDINAL,
                                            diagonal=DIAGONAL, greed=self._greed)
        self._finder = None

    def plan(self, start_cell, goal_cell):
        """Return the cheapest path between two cells as an AStarResult, or None.

        The start cell may be blocked (the robot is where it is); a blocked or outside goal,
        an outside start, or no connection gives None.
        """
        shape = self.cost.shape
        start = (int(start_cell[0]), int(start_cell[1]))
        goal = (int(goal_cell[0]), int(goal_cell[1]))
        for cell in (start, goal):
            if not (0 <= cell[0] < shape[0] and 0 <= cell[1] < shape[1]):
                return None
        if self.cost[goal] <= 0:
            return None
        if start == goal:
            return AStarResult(np.array([start], np.int64), 0)
        if self._finder is None:
            self._finder = tcod.path.Pathfinder(self._graph)
        else:
            self._finder.distance[...] = _UNREACHED
        self._finder.distance[start] = 0
        self._finder.traversal[start] = start
        self._finder.rebuild_frontier()
        cells = np.asarray(self._finder.path_to(goal), np.int64)
        if len(cells) < 2 or tuple(cells[0]) != start or tuple(cells[-1]) != goal:
            return None
        return AStarResult(cells, path_cost(self.cost, cells))


def plan(cost_grid, start_cell, goal_cell):
    """Return the cheapest 8-connected path between two cells (one-shot GridAStar), or None.

    cost_grid: integer (H, W) cost to enter each cell, <= 0 = blocked.
    """
    return GridAStar(cost_grid).plan(start_cell, goal_cell)

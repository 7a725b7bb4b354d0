"""Where the robot can stand: free cells with clearance, their components, path lengths.

Built on aslam_planner's costmap with unknown cells lethal, so a goal snapped here is a known
free cell the planner (same radius) can reach. One FreeSpace per map; lookups are cached.
"""

import numpy as np
from scipy import ndimage
import tcod.path

from aslam_common.grid import UNKNOWN
from aslam_planner.core.astar import CARDINAL, DIAGONAL
from aslam_planner.core.costmap import CostmapConfig, build_costmap

HIDDEN_SIDE_M = 0.4  # unknown cells this close to an occupied one may hide its other side


class FreeSpace:
    """Cells a robot of clearance_m can occupy on one grid, and lookups per robot component."""

    def __init__(self, grid, geometry, clearance_m, costmap=None, unknown_clearance_m=0.0,
                 hidden_side_m=HIDDEN_SIDE_M):
        if costmap is None:
            config = CostmapConfig(robot_radius_m=clearance_m, inflation_margin_m=0.0,
                                   unknown_policy='lethal', wall_cost_weight=0.0)
            costmap = build_costmap(grid, geometry, config)
        if not (unknown_clearance_m >= 0.0 and hidden_side_m >= 0.0):
            raise ValueError('unknown_clearance_m and hidden_side_m must be >= 0, got '
                             f'{unknown_clearance_m}, {hidden_side_m}')
        self.geometry = geometry
        self.labels = costmap.labels
        self.goal_labels = self.labels
        if unknown_clearance_m > 0.0 and grid is not None:
            # where a goal may stand: also this far from unknown cells within hidden_side_m of
            # an occupied cell, where the hidden side of a mapped obstacle (a pot's far half,
            # a pillar's back) may stand; open unknown space does not move a goal
            hidden = (np.asarray(grid) == UNKNOWN) & (costmap.clearance <= hidden_side_m)
            if hidden.any():
                to_hidden = ndimage.distance_transform_edt(~hidden) * geometry.resolution
                self.goal_labels = np.where(to_hidden >= unknown_clearance_m, self.labels, 0)
        self._nearest = {}
        self._distance = {}

    @classmethod
    def from_costmap(cls, costmap, grid=None, unknown_clearance_m=0.0):
        """Reuse a planner Costmap built with unknown_policy 'lethal' (shares its work).

        With grid (0/1/-1) and unknown_clearance_m > 0, goals keep that far from unknown cells
        next to obstacles.
        """
        return cls(grid, costmap.geometry, costmap.config.lethal_radius_m, costmap,
                   unknown_clearance_m)

    def component(self, xy, escape_m):
        """Return (label, cell) of the robot at xy; label 0 (cell None) if nowhere to stand.

        A robot grazing an obstacle (its cell not safe) belongs to the nearest safe cell's
        component within escape_m, and that cell is returned.
        """
        cell = tuple(int(v) for v in self.geometry.world_to_cell(xy))
        if not self.geometry.contains(cell):
            return 0, None
        if self.labels[cell] > 0:
            return int(self.labels[cell]), cell
        near = self.snap_one(cell, None, escape_m)
        return (int(self.labels[near]), near) if near is not None else (0, None)

    def snap_one(self, cell, label, max_distance_m):
        """Return the cell of component label (any if None) nearest to cell within range."""
        radius = max_distance_m / self.geometry.resolution
        r = int(np.ceil(radius))
        h, w = self.labels.shape
        y0, x0 = max(0, cell[0] - r), max(0, cell[1] - r)
        y1, x1 = min(h, cell[0] + r + 1), min(w, cell[1] + r + 1)
        if y0 >= y1 or x0 >= x1:
            return None
        window = self.labels[y0:y1, x0:x1]
        found = np.argwhere(window > 0 if label is None else window == label)
        if not len(found):
            return None
        found += (y0, x0)
        d2 = ((found - np.asarray(cell)) ** 2).sum(axis=1)
        best = int(d2.argmin())
        if d2[best] > radius * radius:
            return None
        return (int(found[best, 0]), int(found[best, 1]))

    def snap(self, cells, label, goal=False):
        """Return (nearest component cells (N, 2), distances (N,) [m]) for cells (N, 2).

        goal: nearest cells where a goal may stand (goal_labels) instead.
        """
        key = (label, bool(goal))
        if key not in self._nearest:
            outside = (self.goal_labels if goal else self.labels) != label
            if outside.all():
                self._nearest[key] = None
            else:
                dist, index = ndimage.distance_transform_edt(outside, return_indices=True)
                self._nearest[key] = (dist * self.geometry.resolution, index)
        cells = np.asarray(cells).reshape(-1, 2)
        if self._nearest[key] is None:
            return cells.copy(), np.full(len(cells), np.inf)
        dist, index = self._nearest[key]
        near = np.stack([index[0][cells[:, 0], cells[:, 1]],
                         index[1][cells[:, 0], cells[:, 1]]], axis=1)
        return near, dist[cells[:, 0], cells[:, 1]]

    def path_length_m(self, from_cell, label, cells):
        """Return 8-connected path lengths [m] inside the component from from_cell to cells.

        Cells off the component are measured from their nearest component cell, plus that
        straight offset; np.inf where unreachable.
        """
        key = (tuple(from_cell), label)
        if key not in self._distance:
            self._distance = {key: self._field(from_cell, label)}
        return self._lookup(self._distance[key], label, cells)

    def distances_from(self, cell, label, cells):
        """Return path lengths [m] from any cell to cells (N, 2) inside component label.

        Like path_length_m, but cell may lie off the component (it starts from its nearest
        component cell, plus that straight offset), and the field is not cached (the cache
        keeps the robot's).
        """
        near, offset = self.snap([cell], label)
        if not np.isfinite(offset[0]):
            return np.full(len(np.asarray(cells).reshape(-1, 2)), np.inf)
        field = self._field(tuple(int(v) for v in near[0]), label)
        return self._lookup(field, label, cells) + offset[0]

    def _field(self, from_cell, label):
        cost = (self.labels == label).astype(np.int32)
        dist = tcod.path.maxarray(cost.shape, dtype=np.int32)
        dist[tuple(from_cell)] = 0
        tcod.path.dijkstra2d(dist, cost, CARDINAL, DIAGONAL, out=dist)
        unreached = dist == np.iinfo(np.int32).max
        field = dist.astype(float) * (self.geometry.resolution / CARDINAL)
        field[unreached] = np.inf
        return field

    def _lookup(self, field, label, cells):
        near, offset = self.snap(cells, label)
        return field[near[:, 0], near[:, 1]] + offset

"""The planner: map in, start and goal poses in, a smoothed collision-free polyline out.

One PathPlanner per map stream. Costmaps (one per unknown policy) and A* work arrays are built
on first use after each ``set_map`` and reused by every plan on that map.
"""

from dataclasses import dataclass, field, replace
import time

import numpy as np
from scipy import ndimage

from aslam_common.grid import UNKNOWN, GridGeometry
from aslam_common.params import nested, param, require
from aslam_planner.core.astar import GridAStar
from aslam_planner.core.costmap import CostmapConfig, build_costmap
from aslam_planner.core.inflate import clearance_m
from aslam_planner.core.smoothing import path_length_m, shortcut, space_waypoints


@dataclass(frozen=True)
class PlannerConfig:
    """Planner parameters (costmap ones in ``costmap``); ``validate()`` names a bad one."""

    costmap: CostmapConfig = nested(CostmapConfig)
    smoothing: bool = param(
        True, 'shortcut the A* path by line of sight, never closer to walls than the A* path')
    shortcut_tolerance: float = param(
        0.02, 'a shortcut may cost this fraction more than the A* path', low=0.0)
    waypoint_spacing_m: float = param(
        0.0, 'max distance between waypoints (0 = corners only)', unit='m', low=0.0)
    start_escape_m: float = param(
        0.5, 'a start in the inflation moves to a free cell this close', unit='m', low=0.0)
    centre_goals: bool = param(
        True, 'move a goal within its tolerance to the cell with the most room from walls (and '
        'unknown cells, with goals_avoid_unknown)')
    goals_avoid_unknown: bool = param(
        True, 'centre_goals also keeps goals off unknown cells, where walls may not be mapped '
        'yet (safer; sees less through doors)')

    def validate(self):
        """Raise ParameterError naming the first parameter out of range; return self."""
        self.costmap.validate()
        for name in ('shortcut_tolerance', 'waypoint_spacing_m', 'start_escape_m'):
            require(getattr(self, name) >= 0.0, name, f'must be >= 0, got {getattr(self, name)!r}')
        return self


@dataclass
class PlanResult:
    """Outcome of one plan: waypoints xy (N, 2) [m] from start to goal, or a failure message."""

    success: bool
    message: str
    xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    length_m: float = 0.0
    cost: float = float('inf')
    compute_time_s: float = 0.0
    cells: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))


def _window(shape, cell, radius_cells):
    r = int(np.ceil(radius_cells))
    y0, x0 = max(0, cell[0] - r), max(0, cell[1] - r)
    y1, x1 = min(shape[0], cell[0] + r + 1), min(shape[1], cell[1] + r + 1)
    return y0, x0, y1, x1


def roomiest_cell(grid, clearance, labels, label, cell, radius_cells, preferred_m, resolution,
                  avoid_unknown=True):
    """Return the cell of component label within radius_cells of cell with the most room.

    Room = distance [m] to the nearest occupied (or, with avoid_unknown, unknown) cell, up to
    preferred_m (more is of no use); ties go to the cell nearest to cell (which may lie
    outside the grid). A goal next to a wall moves to the middle of its doorway or corridor,
    and a frontier goal steps back from the unknown, where a wall not yet mapped may stand.
    """
    pad = int(np.ceil(radius_cells + preferred_m / resolution))
    y0, x0, y1, x1 = _window(labels.shape, cell, radius_cells)
    if y0 >= y1 or x0 >= x1:
        return None
    iy, ix = np.mgrid[y0:y1, x0:x1]
    d2 = (iy - cell[0]) ** 2 + (ix - cell[1]) ** 2
    inside = (labels[y0:y1, x0:x1] == label) & (d2 <= radius_cells * radius_cells)
    if not inside.any():
        return None
    py0, px0, py1, px1 = _window(labels.shape, cell, pad)
    unknown = (grid[py0:py1, px0:px1] == UNKNOWN) & avoid_unknown
    to_unknown = np.full(unknown.shape, np.inf)
    if unknown.any():
        to_unknown = ndimage.distance_transform_edt(~unknown) * resolution
    room = np.minimum(clearance[y0:y1, x0:x1],
                      to_unknown[y0 - py0:y1 - py0, x0 - px0:x1 - px0])
    room = np.where(inside, np.minimum(room, preferred_m), -1.0)
    best = np.flatnonzero((room >= room.max() - 1e-6).ravel())
    k = best[np.argmin(d2.ravel()[best])]
    return (int(iy.ravel()[k]), int(ix.ravel()[k])), float(room.max())


def nearest_cell(mask, cell, radius_cells):
    """Return the mask cell nearest to cell (may lie outside) within radius_cells, or None."""
    y0, x0, y1, x1 = _window(mask.shape, cell, radius_cells)
    if y0 >= y1 or x0 >= x1:
        return None
    found = np.argwhere(mask[y0:y1, x0:x1])
    if not len(found):
        return None
    found += (y0, x0)
    d2 = ((found - np.asarray(cell)) ** 2).sum(axis=1)
    best = int(d2.argmin())
    if d2[best] > radius_cells * radius_cells:
        return None
    return (int(found[best, 0]), int(found[best, 1]))


class PathPlanner:
    """A* on the inflated grid with shortcutting; plans in the map frame, metres."""

    def __init__(self, config=PlannerConfig()):
        self.config = config.validate()
        self.grid = None
        self.geometry = None
        self._clearance = None
        self._searches = {}

    def configure(self, config):
        """Use a new PlannerConfig for all next plans (costmaps are rebuilt on first use)."""
        self.config = config.validate()
        self._searches = {}

    def set_map(self, grid, geometry):
        """Use a new 0/1/-1 grid (H, W) placed by geometry (GridGeometry) for all next plans."""
        self.grid = np.asarray(grid, np.int8)
        self.geometry = GridGeometry(geometry.resolution, tuple(geometry.origin_xy),
                                     self.grid.shape)
        self._clearance = None
        self._searches = {}

    def costmap(self, unknown_policy=None, escape=False):
        """Return (Costmap, GridAStar) for a policy (None = configured one), built once per map.

        escape: lethal is the robot radius alone (no inflation margin), for a way out only.
        """
        policy = unknown_policy or self.config.costmap.unknown_policy
        key = (policy, bool(escape))
        if key not in self._searches:
            if self._clearance is None:
                self._clearance = clearance_m(self.grid, self.geometry.resolution)
            config = replace(self.config.costmap, unknown_policy=policy)
            if escape:
                config = replace(config, inflation_margin_m=0.0)
            costmap = build_costmap(self.grid, self.geometry, config, self._clearance)
            self._searches[key] = (costmap, GridAStar(costmap.cost))
        return self._searches[key]

    def plan(self, start_xy, goal_xy, goal_tolerance_m=0.0, unknown_policy=None, escape=False):
        """Return a PlanResult from start_xy to goal_xy (map frame, metres).

        A goal on a lethal or unreachable cell is replaced by the nearest reachable cell within
        goal_tolerance_m; with centre_goals, any goal moves to the cell with the most room
        (from walls and unknown cells) within goal_tolerance_m, so the robot does not stop
        against a wall, nor right at a frontier where walls may not be mapped yet.
        A start on a lethal cell (the robot grazing the inflation) escapes to the nearest
        free cell within start_escape_m. escape=True plans with the robot radius alone as the
        lethal radius: a last resort for a robot that got into a room whose entrance the
        safety margin closes once its walls are mapped better (it came in that way).
        """
        began = time.perf_counter()
        result = self._plan(np.asarray(start_xy, float), np.asarray(goal_xy, float),
                            float(goal_tolerance_m), unknown_policy, escape)
        result.compute_time_s = time.perf_counter() - began
        return result

    def reachable(self, goal_xy, start_xy, goal_tolerance_m=0.0):
        """Return True when a path from start_xy to goal_xy exists (the check before dispatch)."""
        return self.plan(start_xy, goal_xy, goal_tolerance_m).success

    def _plan(self, start_xy, goal_xy, tolerance_m, unknown_policy, escape=False):
        if self.grid is None:
            return PlanResult(False, 'no map yet')
        policy = unknown_policy or self.config.costmap.unknown_policy
        if policy not in ('free', 'lethal', 'costly'):
            return PlanResult(False, f'unknown_policy {policy!r}: expected free, lethal or costly')
        if not (np.isfinite(start_xy).all() and np.isfinite(goal_xy).all()):
            return PlanResult(False, 'start or goal is not finite')
        geo = self.geometry
        start, goal = (tuple(int(v) for v in geo.world_to_cell(p)) for p in (start_xy, goal_xy))
        if not geo.contains(start):
            return PlanResult(False, f'start {start_xy.tolist()} is outside the map')
        if not geo.contains(goal) and tolerance_m <= 0.0:
            return PlanResult(False, f'goal {goal_xy.tolist()} is outside the map')
        costmap, search = self.costmap(policy, escape)
        traversable = costmap.traversable
        resolution = geo.resolution
        escaped = not traversable[start]
        if escaped:
            escape = nearest_cell(traversable, start, self.config.start_escape_m / resolution)
            if escape is None:
                return PlanResult(False, 'start is inside an obstacle (no free cell within '
                                  f'start_escape_m={self.config.start_escape_m})')
            start = escape
        label = costmap.labels[start]
        goal_exact = geo.contains(goal) and costmap.labels[goal] == label
        if not goal_exact:
            near = None
            if tolerance_m > 0.0:
                near = nearest_cell(costmap.labels == label, goal, tolerance_m / resolution)
            if near is None:
                lethal = not geo.contains(goal) or not traversable[goal]
                why = 'lethal' if lethal else 'unreachable'
                return PlanResult(False, f'goal {goal_xy.tolist()} is {why} '
                                  f'(goal_tolerance_m={tolerance_m})')
            goal = near
        if self.config.centre_goals and tolerance_m > 0.0:
            original = tuple(int(v) for v in geo.world_to_cell(goal_xy))
            # a cell centre may lie half a diagonal farther from goal_xy than its cell
            centred = roomiest_cell(self.grid, costmap.clearance, costmap.labels, label,
                                    original, tolerance_m / resolution - 0.71,
                                    costmap.config.preferred_clearance_m, resolution,
                                    self.config.goals_avoid_unknown)
            if centred is not None and centred[0] != goal:
                goal, goal_exact = centred[0], False
        found = search.plan(start, goal)
        if found is None:
            return PlanResult(False, 'no path found')
        cells = found.cells
        corners = cells
        if self.config.smoothing:
            corners = cells[shortcut(costmap.cost, cells, self.config.shortcut_tolerance,
                                     costmap.clearance,
                                     costmap.config.preferred_clearance_m)]
        xy = geo.cell_to_world(corners).astype(float)
        if len(xy) == 1:
            xy = np.vstack([xy, xy])
        if escaped:
            xy = np.vstack([start_xy, xy])
        else:
            xy[0] = start_xy
        if goal_exact:
            xy[-1] = goal_xy
        xy = space_waypoints(xy, self.config.waypoint_spacing_m)
        return PlanResult(True, 'ok', xy, path_length_m(xy), float(found.cost), cells=cells)

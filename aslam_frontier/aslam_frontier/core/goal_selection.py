"""Goal selection: the paper's Algorithm 1, plus failure-removers that act only on failures.

With ``SelectionConfig.paper()`` (and no blacklist, previous goal or reachability callable)
``select_goal`` is exactly Algorithm 1: candidates, k-means++, w = C_k / sqrt(d), 0 outside the
area of interest, goal = argmax w, home when no w > 0. The failure-removers (on by default)
change the result only when something would fail:

- snapping: a goal with no room for the robot (clearance < goal_clearance_m from occupied
  cells and, with goals_avoid_unknown, from unknown cells near obstacles: the hidden side of a
  pot next to a frontier is not mapped yet) or off the robot's free space moves to the nearest
  such cell of the robot's free space within snap_max_m that has a line of sight to it (not
  through a wall, so the frontier can be observed from there); goals that cannot move there,
  or whose snapped goal lies in a blacklisted zone, are skipped;
- planner check: ``reachable(goal_xy)`` (e.g. PathPlanner.reachable) before returning a goal;
- blacklist: candidates near goals that failed are skipped (blacklist.Blacklist, with expiry);
- hysteresis: a previous goal not yet reached is kept unless the best beats it by a margin;
- flip-flop guard: when the best goal lies far away (> flip_distance_m) and back near a goal
  handed out before (within flip_radius_m), the robot left frontier there once already; the
  candidates within flip_distance_m of the robot go first, so each region is finished before
  the robot turns back instead of shuttling between two distant clusters;
- frontier fallback: when Algorithm 1 would go home but free/unknown edges remain, the
  relaxed candidates (no 4-neighbour test) are tried before giving up; only unknown cells
  inside the area of interest count for them (a doorway on the AOI border looking into a
  room outside it is not worth a trip).
"""

from dataclasses import dataclass, field, fields, replace
import time

import numpy as np

from aslam_common.grid import UNKNOWN, GridGeometry
from aslam_common.params import param, require
from aslam_frontier.core import strategies
from aslam_frontier.core.blacklist import Blacklist
from aslam_frontier.core.candidates import candidate_cells, relaxed_candidate_cells
from aslam_frontier.core.clustering import cluster_candidates
from aslam_frontier.core.reachability import FreeSpace
from aslam_frontier.core.visibility import line_of_sight, visible_snap
from aslam_frontier.core.weights import in_aoi

_BULK_SNAP_AFTER = 16  # single-window snap failures before snapping all candidates at once
MAX_VISITED = 64       # goals remembered for the flip-flop guard


@dataclass(frozen=True)
class SelectionConfig:
    """Goal-selection parameters; ``validate()`` raises ParameterError naming a bad one.

    ``goal_clearance_m`` and ``escape_m`` are not node parameters: the frontier node sets the
    clearance from robot_radius_m + inflation_margin_m.
    """

    strategy: str = param('paper', 'default strategy (a request may name another)',
                          choices=strategies.STRATEGIES, runtime=True)
    k: int = param(7, 'number of k-means++ clusters (fewer candidates: one cluster each)',
                   low=1)
    seed: int = param(0, 'k-means++ seed', low=0)
    snap_goals: bool = param(True, 'move goals without room for the robot to its nearest free '
                             'space')
    goal_clearance_m: float = 0.30
    goals_avoid_unknown: bool = param(
        True, 'snapped goals keep the robot radius + margin from unknown cells next to '
        'obstacles too (a side not yet mapped)')
    snap_max_m: float = param(1.0, 'farthest a goal may move when snapped', unit='m', low=0.0)
    escape_m: float = 0.5
    frontier_fallback: bool = param(True, 'try straight frontier edges before going home')
    hysteresis: bool = param(True, 'keep an unreached goal unless a new one beats it by the '
                             'margin')
    hysteresis_margin: float = param(0.25, 'relative score margin a new goal needs to replace '
                                     'one', low=0.0)
    hysteresis_radius_m: float = param(0.5, 'candidates this close to the previous goal count '
                                       'as it', unit='m', low=0.0)
    reached_radius_m: float = param(0.5, 'robot this close to the previous goal: it was '
                                    'reached', unit='m', low=0.0)
    flip_guard: bool = param(True, 'finish the frontier near the robot before turning back to '
                             'a region left earlier (no shuttling between distant clusters)')
    flip_distance_m: float = param(8.0, 'flip-flop guard: goals farther than this mean turning '
                                   'back; candidates within it count as local', unit='m',
                                   low=0.0)
    flip_radius_m: float = param(3.0, 'flip-flop guard: a goal this close to an earlier goal is '
                                 'in a region visited before', unit='m', low=0.0)
    blacklist_radius_m: float = param(1.0, 'candidates this close to a failed goal are skipped',
                                      unit='m', low=0.0)
    blacklist_expiry_s: float = param(
        600.0, 'a failed goal is forgiven after this long (0 = never); longer than a trip '
        'across the map, or goals ping-pong', unit='s')
    max_reachability_checks: int = param(5, 'planner checks per selection before giving up',
                                         low=0)
    potential_scale: float = param(3.0, 'explore_lite: weight of the distance', unit='1/m',
                                   low=0.0)
    gain_scale: float = param(1.0, 'explore_lite: weight of the frontier size', unit='1/m',
                              low=0.0)
    info_radius_m: float = param(3.0, 'info_gain and aslam: sensor range counted for unknown '
                                 'cells',
                                 unit='m', low=0.0)
    info_lambda: float = param(0.2, 'info_gain and aslam: path-length decay', unit='1/m',
                               low=0.0)
    tour_k: int = param(4, 'aslam: clusters in the look-ahead tour (the most information x '
                        'path-length decay; every order tried)', low=1,
                        high=strategies.MAX_TOUR_K)

    @property
    def unknown_clearance_m(self):
        """Distance [m] a snapped goal keeps from unknown cells (0 = none)."""
        return self.goal_clearance_m if self.goals_avoid_unknown else 0.0

    @classmethod
    def paper(cls, **overrides):
        """Return the configuration that is exactly the paper's Algorithm 1 (removers off)."""
        return cls(**{'snap_goals': False, 'frontier_fallback': False, 'hysteresis': False,
                      'flip_guard': False, 'max_reachability_checks': 0, **overrides})

    def validate(self):
        """Raise ParameterError naming the first parameter out of range; return self."""
        require(self.strategy in strategies.STRATEGIES, 'strategy',
                f'{self.strategy!r} is not one of {", ".join(strategies.STRATEGIES)}')
        require(self.k >= 1, 'k', f'must be >= 1, got {self.k!r}')
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type is float and f.name != 'blacklist_expiry_s':
                require(value >= 0.0, f.name, f'must be >= 0, got {value!r}')
        require(1 <= self.tour_k <= strategies.MAX_TOUR_K, 'tour_k',
                f'must be in [1, {strategies.MAX_TOUR_K}], got {self.tour_k!r}')
        require(self.max_reachability_checks >= 0, 'max_reachability_checks',
                f'must be >= 0, got {self.max_reachability_checks!r}')
        return self


@dataclass
class PreviousGoal:
    """The goal handed out last (for hysteresis): its candidate cell and the goal sent."""

    candidate_xy: tuple
    goal_xy: tuple
    strategy: str


@dataclass
class Cluster:
    """One k-means cluster of candidates, summarised by its best candidate."""

    label: int
    centroid_xy: tuple
    best_xy: tuple
    size: int
    distance_m: float
    weight: float
    in_aoi: bool
    blacklisted: bool


@dataclass
class GoalSelection:
    """Result of one selection. ``go_home``: nothing left, goal_xy is home."""

    goal_xy: tuple
    go_home: bool
    weight: float
    strategy: str
    candidate_count: int = 0
    clusters: list = field(default_factory=list)
    selected: int = -1
    candidate_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    candidate: int = -1
    snapped: bool = False
    fallback: bool = False
    kept_previous: bool = False
    flip_guarded: bool = False
    message: str = ''
    compute_time_s: float = 0.0


def select_goal(grid, resolution, origin_xy, robot_xy, home_xy=(0.0, 0.0), aoi=None,
                config=None, *, free_space=None, reachable=None, blacklist=None, now_s=0.0,
                previous=None, visited=()):
    """Select the next exploration goal on a 0/1/-1 grid (H, W), row 0 at the lowest y.

    aoi: (x_min, x_max, y_min, y_max) [m] or None. free_space: a FreeSpace of this grid (built
    when snapping or path lengths need one and none is given). reachable: callable goal_xy ->
    bool. blacklist: a Blacklist, read at now_s [s]. previous: the PreviousGoal for hysteresis.
    visited: goals handed out before (M, 2) [m], for the flip-flop guard.
    """
    began = time.perf_counter()
    config = (config or SelectionConfig()).validate()
    grid = np.asarray(grid)
    geometry = GridGeometry(float(resolution), tuple(origin_xy), grid.shape)
    robot_xy = np.asarray(robot_xy, float)[:2]
    if free_space is None and (config.snap_goals or config.strategy in strategies.NEEDS_PATHS):
        free_space = FreeSpace(grid, geometry, config.goal_clearance_m,
                               unknown_clearance_m=config.unknown_clearance_m)
    visited = np.asarray(visited, float).reshape(-1, 2)
    args = (grid, geometry, robot_xy, home_xy, aoi, config, free_space, reachable, blacklist,
            now_s, previous, visited)
    strict = candidate_cells(grid)
    result = _select(strict, *args)
    if result.go_home and config.frontier_fallback:
        relaxed = relaxed_candidate_cells(grid, _unknown_in_aoi(grid, geometry, aoi))
        # Not a count comparison: relaxed counts only unknown cells inside the area of
        # interest, so it can have fewer cells than Algorithm 1 (whose candidates may all
        # look out of the area) and still hold the only ones inside it.
        if (relaxed & ~strict).any():
            alternative = _select(relaxed, *args)
            if not alternative.go_home:
                alternative.fallback = True
                alternative.message = f'frontier fallback ({result.message})'
                result = alternative
    result.compute_time_s = time.perf_counter() - began
    return result


def _unknown_in_aoi(grid, geometry, aoi):
    """Return the bool mask of unknown cells whose centres lie in the area of interest."""
    unknown = grid == UNKNOWN
    if aoi is None:
        return unknown
    h, w = grid.shape
    ox, oy = geometry.origin_xy
    xs = ox + (np.arange(w) + 0.5) * geometry.resolution
    ys = oy + (np.arange(h) + 0.5) * geometry.resolution
    inside_x = (xs >= aoi[0]) & (xs <= aoi[1])
    inside_y = (ys >= aoi[2]) & (ys <= aoi[3])
    return unknown & inside_y[:, None] & inside_x[None, :]


def _home(home_xy, strategy, message, **extra):
    return GoalSelection((float(home_xy[0]), float(home_xy[1])), True, 0.0, strategy,
                         message=message, **extra)


def _scores(strategy, grid, geometry, cells, xy, labels, centres, robot_xy, config,
            free_space, label, robot_cell, allowed):
    if strategy == 'paper':
        return strategies.paper_scores(xy, labels, robot_xy)
    if strategy == 'explore_lite':
        return strategies.explore_lite_scores(xy, labels, centres, robot_xy,
                                              geometry.resolution, config.potential_scale,
                                              config.gain_scale)
    path_m = np.full(len(xy), np.inf)
    if label:
        path_m = free_space.path_length_m(robot_cell, label, cells)
    if strategy == 'nearest':
        return strategies.nearest_scores(path_m)
    if strategy == 'aslam':
        return strategies.aslam_scores(
            grid, cells, labels, path_m, geometry.resolution, allowed,
            lambda cell, to: free_space.distances_from(cell, label, to),
            config.info_radius_m, config.info_lambda, config.tour_k)[0]
    return strategies.info_gain_scores(grid, cells, path_m, geometry.resolution,
                                       config.info_radius_m, config.info_lambda)


def _select(mask, grid, geometry, robot_xy, home_xy, aoi, config, free_space, reachable,
            blacklist, now_s, previous, visited):
    cells = np.stack(np.divmod(np.flatnonzero(mask), mask.shape[1]), axis=1)  # (iy, ix)
    xy = geometry.cell_to_world(cells)
    n = len(xy)
    strategy = config.strategy
    if n == 0:
        return _home(home_xy, strategy, 'no candidate cells')
    labels, centres = cluster_candidates(xy, config.k, config.seed)
    label, robot_cell = free_space.component(robot_xy, config.escape_m) \
        if free_space is not None else (0, None)
    inside = in_aoi(xy, aoi)
    banned = blacklist.mask(xy, now_s) if blacklist is not None else np.zeros(n, bool)
    scores = _scores(strategy, grid, geometry, cells, xy, labels, centres, robot_xy, config,
                     free_space, label, robot_cell, inside & ~banned)
    eligible = inside & (scores > 0 if strategy in ('paper', 'info_gain', 'aslam')
                         else np.isfinite(scores))
    eligible &= ~banned
    ranked = np.argsort(-scores, kind='stable')
    order = ranked[eligible[ranked]].tolist()
    kept = False
    if order and previous is not None and config.hysteresis and previous.strategy == strategy \
            and np.hypot(*(robot_xy - previous.goal_xy)) > config.reached_radius_m:
        near = eligible & (np.hypot(*(xy - previous.candidate_xy).T) <= config.hysteresis_radius_m)
        if near.any():
            keep = int(np.flatnonzero(near)[np.argmax(scores[near])])
            if scores[order[0]] <= scores[keep] + config.hysteresis_margin * abs(scores[keep]):
                order.remove(keep)
                order.insert(0, keep)
                kept = True
    guarded = False
    if order and not kept and config.flip_guard:
        order, guarded = _guard_flip_flop(order, xy, robot_xy, visited, config)

    def banned_at(goal_xy):
        return blacklist is not None and bool(blacklist.mask([goal_xy], now_s)[0])

    chosen, goal_xy, snapped, why = _first_usable(order, cells, xy, grid, geometry, config,
                                                  free_space, label, reachable, banned_at)
    clusters = _clusters(xy, labels, centres, scores, eligible, inside, banned, robot_xy)
    summary = {'candidate_count': n, 'candidate_xy': xy, 'clusters': clusters}
    if chosen < 0:
        return _home(home_xy, strategy, why, **summary)
    return GoalSelection(goal_xy, False, float(scores[chosen]), strategy,
                         selected=int(labels[chosen]), candidate=chosen, snapped=snapped,
                         kept_previous=kept, flip_guarded=guarded, message='ok', **summary)


def _guard_flip_flop(order, xy, robot_xy, visited, config):
    """Return (order, guarded): local candidates first when the best one means turning back."""
    best = xy[order[0]]
    if not len(visited) or np.hypot(*(best - robot_xy)) <= config.flip_distance_m:
        return order, False
    if not (np.hypot(*(visited - best).T) <= config.flip_radius_m).any():
        return order, False
    near = np.hypot(*(xy[order] - robot_xy).T) <= config.flip_distance_m
    if not near.any():
        return order, False
    order = np.asarray(order)
    return order[near].tolist() + order[~near].tolist(), True


def _first_usable(order, cells, xy, grid, geometry, config, free_space, label, reachable,
                  banned_at):
    """Return (candidate index, goal_xy, snapped, message) of the best usable candidate.

    A snapped goal sees its candidate (visibility.visible_snap); one that lands in a
    blacklisted zone (banned_at(goal_xy)) is skipped like a blacklisted candidate.
    """
    excluded = np.zeros(len(xy), bool)
    snap = config.snap_goals and free_space is not None and label > 0
    max_cells = config.snap_max_m / geometry.resolution
    failures, bulk, checks = 0, None, 0
    for idx in order:
        if excluded[idx]:
            continue
        cell = tuple(int(v) for v in cells[idx])
        goal_cell = cell
        if snap and free_space.goal_labels[cell] != label:
            if bulk is not None:
                goal_cell = tuple(int(v) for v in bulk[0][idx])
                if not line_of_sight(grid, [goal_cell], cell)[0]:
                    goal_cell = visible_snap(grid, free_space.goal_labels, label, cell, max_cells)
            else:
                goal_cell = visible_snap(grid, free_space.goal_labels, label, cell, max_cells)
                if goal_cell is None:
                    failures += 1
                    if failures >= _BULK_SNAP_AFTER:
                        bulk = free_space.snap(cells, label, goal=True)
                        excluded |= bulk[1] > config.snap_max_m
            if goal_cell is None:
                continue
        goal_xy = tuple(float(v) for v in geometry.cell_to_world(goal_cell)) \
            if goal_cell != cell else (float(xy[idx, 0]), float(xy[idx, 1]))
        if goal_cell != cell and banned_at(goal_xy):
            continue
        if reachable is not None and config.max_reachability_checks > 0:
            if checks >= config.max_reachability_checks:
                break
            checks += 1
            if not reachable(goal_xy):
                excluded |= np.hypot(*(xy - xy[idx]).T) <= config.snap_max_m
                continue
        return idx, goal_xy, goal_cell != cell, 'ok'
    if checks:
        return -1, None, False, f'no reachable goal after {checks} planner checks'
    if order:
        return -1, None, False, 'no candidate reachable by the robot'
    return -1, None, False, 'no positive weight'


def _clusters(xy, labels, centres, scores, eligible, inside, banned, robot_xy):
    out = []
    for k in range(len(centres)):
        members = np.flatnonzero(labels == k)
        if not len(members):
            continue
        pool = members[eligible[members]] if eligible[members].any() else members
        best = int(pool[np.argmax(scores[pool])])
        out.append(Cluster(k, (float(centres[k][0]), float(centres[k][1])),
                           (float(xy[best, 0]), float(xy[best, 1])), len(members),
                           float(np.hypot(*(xy[best] - robot_xy))),
                           float(scores[best]) if eligible[best] else 0.0,
                           bool(inside[best]), bool(banned[best])))
    return out


class GoalSelector:
    """Goal selection with state: the blacklist and the previous goal (for hysteresis)."""

    def __init__(self, config=None):
        self.config = (config or SelectionConfig()).validate()
        self.blacklist = Blacklist(self.config.blacklist_radius_m, self.config.blacklist_expiry_s)
        self.previous = None
        self.visited = []

    def report_failed(self, xy, now_s):
        """Blacklist a goal that failed (and the candidate it was snapped from)."""
        self.blacklist.add(xy, now_s)
        prev = self.previous
        if prev is not None and np.hypot(prev.goal_xy[0] - xy[0],
                                          prev.goal_xy[1] - xy[1]) < 1e-6:
            if np.hypot(*np.subtract(prev.candidate_xy, xy)) > self.blacklist.radius_m:
                self.blacklist.add(prev.candidate_xy, now_s)
            self.previous = None

    def clear_blacklist(self):
        """Forget every failed goal."""
        self.blacklist.clear()

    def select(self, grid, resolution, origin_xy, robot_xy, home_xy=(0.0, 0.0), aoi=None,
               now_s=0.0, strategy=None, free_space=None, reachable=None):
        """Select a goal with this selector's blacklist and hysteresis; remember it."""
        config = replace(self.config, strategy=strategy) if strategy else self.config
        result = select_goal(grid, resolution, origin_xy, robot_xy, home_xy, aoi, config,
                             free_space=free_space, reachable=reachable,
                             blacklist=self.blacklist, now_s=now_s, previous=self.previous,
                             visited=self.visited)
        self.previous = None if result.go_home else PreviousGoal(
            tuple(result.candidate_xy[result.candidate]), result.goal_xy, result.strategy)
        if result.go_home:
            self.visited = []      # the exploration is over: the next one starts afresh
        elif not self.visited or np.hypot(*np.subtract(self.visited[-1], result.goal_xy)) > 1e-6:
            self.visited = (self.visited + [result.goal_xy])[-MAX_VISITED:]
        return result

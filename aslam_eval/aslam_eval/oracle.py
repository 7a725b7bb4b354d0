"""Oracle tour: with the whole map known, a short path from the start that sees 99 % of it.

The reference for "close to the limit": an exploration's path (start to its last goal) over
this tour's length. Method, in four steps:

1. Targets: the reachable free space of aslam_sim.metrics (free cells 8-connected to the start
   cell), grouped into square coverage cells of ``cell_m`` (one target per group, at the member
   cell nearest the group's centre, weighted by its member count).
2. Candidate viewpoints: where the robot can stand, i.e. cells whose centre has the robot
   radius + inflation margin of clearance (aslam_bringup/config/robot.yaml) and that connect to
   the start; one per ``spacing_m`` square, the roomiest. From each, the LD-OEM model's beams
   are cast with aslam_sim.raycast (glass stops a beam: the sim lets it through only with some
   probability, so nothing behind glass is credited); a beam sees up to its return, or up to
   ``no_return_clear_m`` when nothing returns within the maximum range (what SLAM marks free).
   A point is seen from a viewpoint when it lies no farther than the beam nearest its bearing.
3. Greedy set cover (lazy, weights = reachable cells) until 99 % of the reachable cells are
   seen, checked cell by cell at full resolution and topped up if the grouping overstated it.
4. Tour: shortest paths between the start and the chosen viewpoints on the standable cells
   (scipy.sparse.csgraph Dijkstra on a 16-connected grid, at most 0.2 m cells: one call gives
   a row of the distance matrix, knight moves keep grid paths within 3 % of the taut length),
   then an open path from the start by nearest neighbour, improved by 2-opt and Or-opt.

``oracle_tour`` and ``tour_length_m`` cache results on disk (ASLAM_CACHE or
~/.cache/aslam/oracle), keyed by the world's rasters, start, sensor and algorithm version.
"""

from dataclasses import asdict, dataclass, field
import hashlib
import heapq
import json
import math
import os
import pathlib
import tempfile
import time

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from aslam_sim import metrics
from aslam_sim.raycast import cast_rays
from aslam_sim.world import World

ALGORITHM_VERSION = 1
ROBOT_RADIUS_M = 0.25           # aslam_bringup/config/robot.yaml robot_radius_m
INFLATION_MARGIN_M = 0.04       # aslam_bringup/config/robot.yaml inflation_margin_m
TARGET_SEEN_PCT = 99.0
MAX_PATH_CELL_M = 0.2           # coarser path cells could join the two sides of a thin wall


@dataclass(frozen=True)
class SensorModel:
    """The sim's LD-OEM 1000 model as far as visibility goes (360° field of view)."""

    max_range_m: float = 30.0           # aslam_sim config scan_range_max_m
    no_return_clear_m: float = 4.0      # aslam_slam SlamConfig no_return_clear_m


@dataclass
class OracleTour:
    """A tour from the start over viewpoints; viewpoints[order[k]] is the k-th one visited."""

    length_m: float
    viewpoints: list                     # [(x, y)] in the order greedy chose them
    order: list                          # visiting order (indices into viewpoints)
    seen_pct: float                      # share of the reachable free cells seen, 0..100
    compute_s: float
    nn_length_m: float = 0.0             # the nearest-neighbour tour before 2-opt / Or-opt
    path_xy: list = field(default_factory=list)      # the tour as a polyline [(x, y)]
    stats: dict = field(default_factory=dict)        # grid sizes, counts, stage times


# ---- visibility ---------------------------------------------------------------------------

def beam_angles(n):
    """Return n beam angles evenly over a full turn from -pi (LaserScan order)."""
    return -math.pi + np.arange(n) * (2.0 * math.pi / n)


def visible_lengths(world, x, y, n_beams, sensor=SensorModel()):
    """Return per beam the distance [m] it sees free space to, from (x, y)."""
    ranges = cast_rays(world, x, y, beam_angles(n_beams), sensor.max_range_m)
    return np.where(np.isfinite(ranges), ranges,
                    min(sensor.no_return_clear_m, sensor.max_range_m))


def seen_from(x, y, lengths, px, py):
    """Return which points (px, py) the beams of lengths (from visible_lengths) see."""
    n = len(lengths)
    dx, dy = px - x, py - y
    d = np.hypot(dx, dy)
    k = np.rint((np.arctan2(dy, dx) + math.pi) * (n / (2.0 * math.pi))).astype(np.int64) % n
    return d <= lengths[k]


# ---- grids --------------------------------------------------------------------------------

def _block_reps(mask, factor, score):
    """Return (flat fine index, count) per factor-sized block of mask: the best-scoring cell."""
    iy, ix = np.nonzero(mask)
    if not len(iy):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    w = mask.shape[1]
    block = (iy // factor) * (w // factor + 1) + ix // factor
    order = np.lexsort((-score[iy, ix], block))
    block_sorted = block[order]
    first = np.flatnonzero(np.r_[True, block_sorted[1:] != block_sorted[:-1]])
    counts = np.diff(np.r_[first, len(order)])
    return (iy * w + ix)[order[first]], counts


def _path_graph(passable, cell_m):
    """Return the 16-connected graph (CSR, metres) of a passable mask."""
    h, w = passable.shape
    index = np.arange(h * w).reshape(h, w)
    rows, cols, weights = [], [], []
    moves = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]
    moves += [(dy, dx) for dy, dx in ((1, 2), (2, 1), (-1, 2), (-2, 1), (1, -2), (2, -1),
                                      (-1, -2), (-2, -1))]
    for dy, dx in moves:
        ok = passable.copy()
        ok &= np.roll(np.roll(passable, -dy, 0), -dx, 1)
        if abs(dy) == 2 or abs(dx) == 2:
            # a knight move crosses the two cells between: both must be passable
            sy, sx = int(np.sign(dy)), int(np.sign(dx))
            a = (sy, 0) if abs(dy) == 2 else (0, sx)
            ok &= np.roll(np.roll(passable, -a[0], 0), -a[1], 1)
            ok &= np.roll(np.roll(passable, -sy, 0), -sx, 1)
        # no wrap-around at the borders
        if dy > 0:
            ok[h - dy:, :] = False
        if dy < 0:
            ok[:-dy, :] = False
        if dx > 0:
            ok[:, w - dx:] = False
        if dx < 0:
            ok[:, :-dx] = False
        src = index[ok]
        rows.append(src)
        cols.append(src + dy * w + dx)
        weights.append(np.full(len(src), math.hypot(dy, dx) * cell_m))
    return coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(h * w, h * w)).tocsr()


# ---- tour ---------------------------------------------------------------------------------

def open_tour_length(dist, order):
    """Return the length of the open path 0 -> order[0] -> order[1] -> ... (dist indices)."""
    nodes = [0] + [int(i) for i in order]
    return float(sum(dist[a, b] for a, b in zip(nodes, nodes[1:])))


def nearest_neighbour_order(dist):
    """Return the nodes 1..n-1 in nearest-neighbour order from node 0."""
    n = len(dist)
    left = set(range(1, n))
    order, here = [], 0
    while left:
        nxt = min(left, key=lambda j: (dist[here, j], j))
        order.append(nxt)
        left.remove(nxt)
        here = nxt
    return order


def two_opt(dist, order):
    """Return order improved by 2-opt on the open path from node 0 (never longer)."""
    path = [0] + list(order)
    n = len(path)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            a, b = path[i - 1], path[i]
            js = np.arange(i + 1, n)
            c = np.array(path)[js]
            nxt = np.array(path + [-1])[js + 1]
            tail = np.where(nxt >= 0, dist[c, np.maximum(nxt, 0)], 0.0)
            new_tail = np.where(nxt >= 0, dist[b, np.maximum(nxt, 0)], 0.0)
            delta = dist[a, c] + new_tail - dist[a, b] - tail
            k = int(np.argmin(delta))
            if delta[k] < -1e-9:
                j = int(js[k])
                path[i:j + 1] = path[i:j + 1][::-1]
                improved = True
    return path[1:]


def or_opt(dist, order, max_segment=3):
    """Return order improved by moving segments of up to max_segment nodes (never longer)."""
    path = [0] + list(order)
    improved = True
    while improved:
        improved = False
        for seg in range(1, max_segment + 1):
            for i in range(1, len(path) - seg + 1):
                first, last = path[i], path[i + seg - 1]
                prev = path[i - 1]
                after = path[i + seg] if i + seg < len(path) else None
                gain = dist[prev, first] + (0.0 if after is None else
                                            dist[last, after] - dist[prev, after])
                rest = path[:i] + path[i + seg:]
                q0 = np.array(rest)
                q1 = np.array(rest[1:] + [-1])
                has_next = q1 >= 0
                q1c = np.maximum(q1, 0)
                best = None
                for flip in (False, True):
                    a, b = (last, first) if flip else (first, last)
                    cost = dist[q0, a] + np.where(has_next, dist[b, q1c] - dist[q0, q1c], 0.0)
                    if not flip:
                        cost[i - 1] = np.inf        # the segment's own place
                    j = int(np.argmin(cost))
                    if cost[j] < gain - 1e-9 and (best is None or cost[j] < best[0]):
                        best = (cost[j], j, flip)
                if best is not None:
                    _, j, flip = best
                    segment = path[i:i + seg][::-1] if flip else path[i:i + seg]
                    path = rest[:j + 1] + segment + rest[j + 1:]
                    improved = True
                    break
            if improved:
                break
    return path[1:]


# ---- the oracle ---------------------------------------------------------------------------

def _coverage_factor(world, reach_cells):
    """Return the coverage cell size in world cells: about 40,000 targets at most."""
    area = reach_cells * world.resolution ** 2
    return max(1, int(round(math.sqrt(area / 40000.0) / world.resolution)))


class Scene:
    """Targets, candidate viewpoints, their beams and the path graph of one world and start."""

    def __init__(self, world, start_pose=None, sensor=SensorModel(), spacing_m=None,
                 n_beams=None, progress=None):
        t0 = time.perf_counter()
        self.world, self.sensor, self.times = world, sensor, {}
        say = progress or (lambda _msg: None)
        res = self.res = world.resolution
        self.start = tuple(float(v) for v in (world.start_pose if start_pose is None
                                              else start_pose))
        reach = metrics.reachable_free_mask(world, self.start[:2])
        self.reach_cells = int(reach.sum())
        h, w = self.shape = reach.shape
        fy, fx = np.nonzero(reach.T)[::-1]          # sorted by x, for range queries
        cx_all, cy_all = world.cell_center(np.arange(w), np.arange(h))
        self.fine_x, self.fine_y = cx_all[fx], cy_all[fy]

        # 1. targets: coverage cells of `factor` world cells, weight = reachable cells in them
        factor = _coverage_factor(world, max(self.reach_cells, 1))
        self.cell_m = factor * res
        gy, gx = np.mgrid[0:h, 0:w]
        centre_d = -np.hypot(gy % factor - (factor - 1) / 2, gx % factor - (factor - 1) / 2)
        t_flat, self.t_weight = _block_reps(reach, factor, centre_d)
        self.tx, self.ty = cx_all[t_flat % w], cy_all[t_flat // w]
        by_x = np.argsort(self.tx, kind='stable')
        self.tx, self.ty, self.t_weight = self.tx[by_x], self.ty[by_x], self.t_weight[by_x]

        # 2. candidates: standable cells, one per spacing square (the roomiest)
        standable = world.reachable_mask(self.start[:2], ROBOT_RADIUS_M + INFLATION_MARGIN_M)
        if not standable.any():
            ix, iy = (int(v) for v in world.world_to_cell(self.start[0], self.start[1]))
            standable[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)] = True
        self.spacing_m = spacing_m or max(0.75, 4.0 * self.cell_m)
        self.c_flat, _ = _block_reps(standable, max(1, int(round(self.spacing_m / res))),
                                     world.clearance_m())
        self.cand_x, self.cand_y = cx_all[self.c_flat % w], cy_all[self.c_flat // w]
        if n_beams is None:
            # beams 1.5 coverage cells apart at 15 m (or the world's diagonal, if smaller)
            diag = math.hypot(w * res, h * res)
            n_beams = int(math.ceil(2.0 * math.pi * min(15.0, diag) / (1.5 * self.cell_m)))
            n_beams = max(360, min(n_beams, 2000))
        self.n_beams = n_beams
        self.times['setup_s'] = time.perf_counter() - t0
        say(f'{len(t_flat)} targets ({self.cell_m:.2f} m cells), {len(self.c_flat)} '
            f'candidates ({self.spacing_m:.2f} m apart), {n_beams} beams each')

        t1 = time.perf_counter()
        self.lengths = np.empty((len(self.c_flat), n_beams), np.float32)
        self.cover = []
        for k in range(len(self.c_flat)):
            x, y = self.cand_x[k], self.cand_y[k]
            self.lengths[k] = visible_lengths(world, x, y, n_beams, sensor)
            idx = _in_box(self.tx, self.ty, x, y, float(self.lengths[k].max()))
            self.cover.append(idx[seen_from(x, y, self.lengths[k], self.tx[idx],
                                            self.ty[idx])])
            if (k + 1) % 500 == 0:
                say(f'visibility {k + 1}/{len(self.c_flat)}')
        self.times['visibility_s'] = time.perf_counter() - t1
        # what any standable place sees: the target when doors too narrow for the robot
        # leave reachable free space that can not be seen from anywhere (else all of it)
        visible = np.zeros(len(self.tx), bool)
        for idx in self.cover:
            visible[idx] = True
        self.visible_pct = 100.0 * float(self.t_weight[visible].sum()) / max(self.reach_cells, 1)
        self.need = TARGET_SEEN_PCT / 100.0 * self.reach_cells * min(self.visible_pct, 100.0) / 100

        # the path graph: standable cells pooled to at most MAX_PATH_CELL_M
        t2 = time.perf_counter()
        self.pf = pf = max(1, min(int(MAX_PATH_CELL_M / res + 1e-9), factor))
        ph, self.pw = -(-h // pf), -(-w // pf)
        padded = np.zeros((ph * pf, self.pw * pf), bool)
        padded[:h, :w] = standable
        self.passable = padded.reshape(ph, pf, self.pw, pf).any(axis=(1, 3))
        self.graph = _path_graph(self.passable, pf * res)
        sx, sy = (int(v) for v in world.world_to_cell(self.start[0], self.start[1]))
        self.start_cell = _path_cell(self.passable, min(max(sy, 0), h - 1) // pf,
                                     min(max(sx, 0), w - 1) // pf)
        self.times['graph_s'] = time.perf_counter() - t2

    def fine_seen(self, k, cells=None):
        """Return the reachable cells (indices, of cells if given) candidate k sees."""
        x, y, r = self.cand_x[k], self.cand_y[k], float(self.lengths[k].max())
        if cells is None:
            near = _in_box(self.fine_x, self.fine_y, x, y, r)
        else:
            near = cells[(np.abs(self.fine_x[cells] - x) <= r)
                         & (np.abs(self.fine_y[cells] - y) <= r)]
        return near[seen_from(x, y, self.lengths[k], self.fine_x[near], self.fine_y[near])]

    def node_cell(self, k):
        """Return candidate k's path-graph node."""
        w = self.shape[1]
        return int((self.c_flat[k] // w // self.pf) * self.pw + (self.c_flat[k] % w) // self.pf)

    def distances(self, nodes, to=()):
        """Return path distances [m]: nodes x nodes (symmetric) and nodes x to."""
        to = list(to)
        dist = np.zeros((len(nodes), len(nodes)))
        extra = np.zeros((len(nodes), len(to)))
        for i0 in range(0, len(nodes), 16):
            rows = dijkstra(self.graph, indices=nodes[i0:i0 + 16])
            dist[i0:i0 + 16] = rows[:, nodes]
            extra[i0:i0 + 16] = rows[:, to]
        return np.minimum(dist, dist.T), extra


def _in_box(px, py, x, y, r):
    """Return the indices of points (px sorted ascending) within the square x, y +- r."""
    lo, hi = np.searchsorted(px, (x - r, x + r + 1e-9))
    return lo + np.flatnonzero(np.abs(py[lo:hi] - y) <= r)


def choose_viewpoints(scene):
    """Return candidate indices seeing >= TARGET_SEEN_PCT and the seen share [%]."""
    chosen, _, count = _cover(scene)
    return chosen, 100.0 * float((count > 0).sum()) / max(scene.reach_cells, 1)


def _cover(scene):
    """Return (chosen, {k: cells k sees}, per-cell count of chosen viewpoints seeing it)."""
    chosen = _greedy(scene.cover, scene.t_weight.astype(float), scene.need)
    seen_by = {k: scene.fine_seen(k) for k in chosen}
    count = np.zeros(scene.reach_cells, np.int32)
    for idx in seen_by.values():
        count[idx] += 1
    for _ in range(50):             # top up where the coverage cells overstated what is seen
        todo = np.flatnonzero(count == 0)
        if scene.reach_cells - len(todo) >= scene.need:
            break
        gains = [len(scene.fine_seen(k, todo)) for k in range(len(scene.c_flat))]
        k = int(np.argmax(gains))
        if gains[k] < max(1, 2e-4 * scene.reach_cells):
            break
        chosen.append(k)
        seen_by[k] = scene.fine_seen(k)
        count[seen_by[k]] += 1
    # drop viewpoints the others make redundant (greedy's early picks often are)
    for k in sorted(chosen, key=lambda k: int((count[seen_by[k]] == 1).sum())):
        unique = int((count[seen_by[k]] == 1).sum())
        if len(chosen) > 1 and int((count > 0).sum()) - unique >= scene.need:
            chosen.remove(k)
            count[seen_by.pop(k)] -= 1
    return chosen, seen_by, count


class _Tour:
    """Viewpoints being toured: node 0 is the start, node j >= 1 is candidate chosen[j - 1]."""

    def __init__(self, scene, chosen, seen_by, count):
        self.scene, self.chosen, self.seen_by, self.count = scene, chosen, seen_by, count
        self.cand_nodes = [scene.node_cell(k) for k in range(len(scene.c_flat))]
        self.nodes = [scene.start_cell] + [self.cand_nodes[k] for k in chosen]
        self.dist, self.to_cand = scene.distances(self.nodes, self.cand_nodes)

    def drop(self, keep):
        """Keep only the nodes in keep (sorted, starting with 0)."""
        for j in range(1, len(self.nodes)):
            if j not in keep:
                k = self.chosen[j - 1]
                self.count[self.seen_by.pop(k)] -= 1
        self.chosen = [self.chosen[j - 1] for j in keep[1:]]
        self.nodes = [self.nodes[j] for j in keep]
        self.dist = self.dist[np.ix_(keep, keep)]
        self.to_cand = self.to_cand[keep]

    def slack(self):
        return int((self.count > 0).sum()) - self.scene.need

    def relocate(self, order, tries=30):
        """Move viewpoints to candidates with a smaller detour that keep the share seen.

        Returns True if one moved; order (node indices) stays valid.
        """
        moved = False
        path = [0] + list(order)
        in_tour = set(self.chosen)
        for pos in range(1, len(path)):
            j, prev = path[pos], path[pos - 1]
            nxt = path[pos + 1] if pos + 1 < len(path) else None
            k = self.chosen[j - 1]
            base = 0.0 if nxt is None else self.dist[prev, nxt]
            detour = self.dist[prev, j] + (0.0 if nxt is None else self.dist[j, nxt]) - base
            cand_detour = self.to_cand[prev] + (0.0 if nxt is None else self.to_cand[nxt]) - base
            better = np.flatnonzero(cand_detour < detour - 0.05)
            better = better[np.argsort(cand_detour[better], kind='stable')][:tries]
            unique = self.seen_by[k][self.count[self.seen_by[k]] == 1]
            slack = self.slack()
            for c in better:
                c = int(c)
                if c in in_tour:
                    continue
                if len(unique) - len(self.scene.fine_seen(c, unique)) > slack:
                    continue
                self.count[self.seen_by.pop(k)] -= 1
                self.seen_by[c] = self.scene.fine_seen(c)
                self.count[self.seen_by[c]] += 1
                self.chosen[j - 1] = c
                in_tour.discard(k)
                in_tour.add(c)
                self.nodes[j] = self.cand_nodes[c]
                row = dijkstra(self.scene.graph, indices=self.nodes[j])
                self.dist[j, :] = self.dist[:, j] = row[self.nodes]
                self.dist[j, j] = 0.0
                self.to_cand[j] = row[self.cand_nodes]
                moved = True
                break
        return moved

    def prune(self, order):
        """Drop, one at a time, the viewpoint whose removal saves most and keeps the share."""
        order = list(order)
        while len(order) > 1:
            path = [0] + order
            best, best_saving = None, 1e-9
            slack = self.slack()
            for pos in range(1, len(path)):
                j, prev = path[pos], path[pos - 1]
                nxt = path[pos + 1] if pos + 1 < len(path) else None
                k = self.chosen[j - 1]
                if int((self.count[self.seen_by[k]] == 1).sum()) > slack:
                    continue
                saving = self.dist[prev, j] + (0.0 if nxt is None else
                                               self.dist[j, nxt] - self.dist[prev, nxt])
                if saving > best_saving:
                    best, best_saving = j, saving
            if best is None:
                break
            keep = [j for j in range(len(self.nodes)) if j != best]
            renumber = {old: new for new, old in enumerate(keep)}
            self.drop(keep)
            order = [renumber[j] for j in order if j != best]
        return order


def improve_order(dist, order):
    """Return order after 2-opt and Or-opt rounds (never longer than order)."""
    better = two_opt(dist, order)
    for _ in range(5):
        length = open_tour_length(dist, better)
        better = two_opt(dist, or_opt(dist, better))
        if open_tour_length(dist, better) >= length - 1e-9:
            break
    return better


def compute_oracle_tour(world, start_pose=None, sensor=SensorModel(), progress=None,
                        spacing_m=None, n_beams=None):
    """Return the OracleTour of world from start_pose (not cached: see oracle_tour)."""
    say = progress or (lambda _msg: None)
    t0, cpu0 = time.perf_counter(), time.process_time()
    scene = Scene(world, start_pose, sensor, spacing_m, n_beams, progress)
    if not scene.reach_cells:
        return OracleTour(0.0, [], [], 0.0, round(time.perf_counter() - t0, 3))
    t2 = time.perf_counter()
    chosen, seen_by, count = _cover(scene)
    scene.times['cover_s'] = time.perf_counter() - t2
    say(f'{len(chosen)} viewpoints see {100.0 * (count > 0).sum() / scene.reach_cells:.2f} % '
        f'of {scene.reach_cells} reachable cells')

    t3 = time.perf_counter()
    tour = _Tour(scene, chosen, seen_by, count)
    ok = np.isfinite(tour.dist[0])
    if not ok.all():
        say(f'{int((~ok).sum())} viewpoints unreachable on the path grid: dropped')
        tour.drop(list(np.flatnonzero(ok)))
    nn = nearest_neighbour_order(tour.dist)
    nn_length = open_tour_length(tour.dist, nn)
    better = improve_order(tour.dist, nn)
    for _ in range(4):               # move viewpoints nearer the tour, drop redundant ones
        before = open_tour_length(tour.dist, better)
        moved = tour.relocate(better)
        better = improve_order(tour.dist, tour.prune(better))
        if not moved and open_tour_length(tour.dist, better) >= before - 1e-9:
            break
    chosen, dist, nodes = tour.chosen, tour.dist, tour.nodes
    seen_pct = 100.0 * float((tour.count > 0).sum()) / scene.reach_cells
    length = open_tour_length(dist, better)
    scene.times['tour_s'] = time.perf_counter() - t3
    path_xy = _tour_polyline(scene.graph, nodes, [0] + better, dist, scene.pw,
                             scene.pf * scene.res, world.origin_xy)
    stats = {'reachable_cells': scene.reach_cells, 'targets': int(len(scene.tx)),
             'coverage_cell_m': scene.cell_m, 'candidates': int(len(scene.c_flat)),
             'candidate_spacing_m': scene.spacing_m, 'beams': scene.n_beams,
             'path_cell_m': scene.pf * scene.res, 'visible_pct': round(scene.visible_pct, 3),
             'cpu_s': round(time.process_time() - cpu0, 3),
             **{k: round(v, 3) for k, v in scene.times.items()}}
    return OracleTour(
        length_m=round(length, 3),
        viewpoints=[(float(scene.cand_x[k]), float(scene.cand_y[k])) for k in chosen],
        order=[i - 1 for i in better], seen_pct=round(seen_pct, 3),
        compute_s=round(time.perf_counter() - t0, 3), nn_length_m=round(nn_length, 3),
        path_xy=path_xy, stats=stats)


def nearest_view_tour_length(scene, max_stops=10000):
    """Return (length m, stops, seen %) of a nearest-frontier-like greedy on scene.

    From where it is, the robot drives to the nearest candidate (path distance) that sees a
    reachable cell not seen yet, until TARGET_SEEN_PCT is seen: the baseline the oracle must
    beat.
    """
    count = np.zeros(scene.reach_cells, bool)
    cand_nodes = np.array([scene.node_cell(k) for k in range(len(scene.c_flat))])
    here_node, here = scene.start_cell, None
    if len(scene.c_flat):
        d0 = np.hypot(scene.cand_x - scene.start[0], scene.cand_y - scene.start[1])
        here = int(np.argmin(d0))
        count[scene.fine_seen(here)] = True
    length, stops = 0.0, 0
    while count.sum() < scene.need and stops < max_stops:
        todo = np.flatnonzero(~count)
        d = dijkstra(scene.graph, indices=here_node)[cand_nodes]
        for k in np.argsort(d, kind='stable'):
            if not np.isfinite(d[k]):
                return length, stops, 100.0 * count.sum() / scene.reach_cells
            new = scene.fine_seen(int(k), todo)
            if len(new):
                count[new] = True
                length += float(d[k])
                here_node, stops = int(cand_nodes[k]), stops + 1
                break
        else:
            break
    return length, stops, 100.0 * count.sum() / max(scene.reach_cells, 1)


def _greedy(cover, weight, need):
    """Return candidate indices by lazy greedy set cover until weight `need` is covered."""
    covered = np.zeros(len(weight), bool)
    heap = [(-float(weight[c].sum()), k) for k, c in enumerate(cover)]
    heapq.heapify(heap)
    chosen, total = [], 0.0
    while heap and total < need:
        neg, k = heapq.heappop(heap)
        gain = float(weight[cover[k][~covered[cover[k]]]].sum())
        if gain <= 0.0:
            continue
        if heap and gain < -heap[0][0] - 1e-9:
            heapq.heappush(heap, (-gain, k))         # stale: re-rank with the true gain
            continue
        chosen.append(k)
        covered[cover[k]] = True
        total += gain
    return chosen


def _path_cell(passable, py, px):
    """Return the flat index of the passable path cell nearest (py, px)."""
    if passable[py, px]:
        return py * passable.shape[1] + px
    _, (iy, ix) = ndimage.distance_transform_edt(~passable, return_indices=True)
    return int(iy[py, px]) * passable.shape[1] + int(ix[py, px])


def _tour_polyline(graph, node_cells, path, dist, pw, cell_m, origin_xy):
    """Return the tour's grid path as [(x, y)] (one Dijkstra per leg, cut off at its length)."""
    xy = []
    for a, b in zip(path, path[1:]):
        src, dst = node_cells[a], node_cells[b]
        _, pred = dijkstra(graph, indices=src, return_predecessors=True,
                           limit=dist[a, b] * 1.0001 + 1e-6)
        cells = [dst]
        while cells[-1] != src and pred[cells[-1]] >= 0:
            cells.append(int(pred[cells[-1]]))
        for c in reversed(cells[1:] if xy else cells):
            xy.append((round(origin_xy[0] + (c % pw + 0.5) * cell_m, 3),
                       round(origin_xy[1] + (c // pw + 0.5) * cell_m, 3)))
    return xy


# ---- cache and public API -----------------------------------------------------------------

def cache_dir():
    """Return the oracle cache directory (ASLAM_CACHE, else ~/.cache/aslam/oracle)."""
    env = os.environ.get('ASLAM_CACHE')
    return pathlib.Path(env) if env else pathlib.Path.home() / '.cache' / 'aslam' / 'oracle'


def cache_key(world, start_pose, sensor=SensorModel()):
    """Return the hex key of a world's rasters, start pose, sensor and this algorithm."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(world.occupied, dtype=np.uint8).tobytes())
    h.update(np.ascontiguousarray(world.glass, dtype=np.uint8).tobytes())
    h.update(json.dumps({
        'shape': list(world.occupied.shape), 'resolution': world.resolution,
        'origin': [round(v, 6) for v in world.origin_xy],
        'start': [round(float(v), 3) for v in start_pose[:2]], 'sensor': asdict(sensor),
        'robot': [ROBOT_RADIUS_M, INFLATION_MARGIN_M], 'target_pct': TARGET_SEEN_PCT,
        'version': ALGORITHM_VERSION}, sort_keys=True).encode())
    return h.hexdigest()[:32]


def _as_world(world):
    return world if isinstance(world, World) else World.load(world)


def oracle_tour(world, start_pose=None, sensor=SensorModel(), progress=None, use_cache=True):
    """Return the OracleTour of world (a World, built-in name or map YAML) from start_pose.

    start_pose defaults to the world's own. Cached on disk (see cache_key); concurrent
    processes may compute the same tour, each writes it atomically.
    """
    world = _as_world(world)
    start = tuple(float(v) for v in (world.start_pose if start_pose is None else start_pose))
    path = cache_dir() / f'{cache_key(world, start, sensor)}.json'
    if use_cache and path.is_file():
        try:
            data = json.loads(path.read_text())
            data['viewpoints'] = [tuple(v) for v in data['viewpoints']]
            data['path_xy'] = [tuple(v) for v in data['path_xy']]
            return OracleTour(**data)
        except (OSError, ValueError, TypeError, KeyError):
            pass                     # unreadable or from an older layout: compute again
    tour = compute_oracle_tour(world, start, sensor, progress)
    if use_cache:
        _write_atomic(path, json.dumps(asdict(tour)))
    return tour


def tour_length_m(world, start_pose=None):
    """Return the oracle tour's length [m] (cached like oracle_tour)."""
    return oracle_tour(world, start_pose).length_m


def _write_atomic(path, text):
    """Write text to path through a temporary file in the same directory (rename is atomic)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix='.tmp')
    try:
        with os.fdopen(fd, 'w') as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError:
        try:
            os.unlink(tmp)
        except OSError:
            pass

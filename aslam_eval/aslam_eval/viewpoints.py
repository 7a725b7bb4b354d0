"""Where the oracle can look from: targets, candidate viewpoints, their beams, the path graph.

A Scene holds, for one world and start, the reachable free space (aslam_sim.metrics) grouped
into weighted targets, the candidate viewpoints where the robot can stand, what each sees with
the LD-OEM model (aslam_sim.raycast beams), and the 16-connected graph of standable cells the
tour is planned on. ``cover`` chooses viewpoints by lazy greedy set cover. aslam_eval.oracle
describes the method.
"""

from dataclasses import dataclass
import heapq
import math
import time

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from aslam_sim import metrics
from aslam_sim.raycast import cast_rays

ROBOT_RADIUS_M = 0.25           # aslam_bringup/config/robot.yaml robot_radius_m
INFLATION_MARGIN_M = 0.04       # aslam_bringup/config/robot.yaml inflation_margin_m
TARGET_SEEN_PCT = 99.0
MAX_PATH_CELL_M = 0.2           # coarser path cells could join the two sides of a thin wall


@dataclass(frozen=True)
class SensorModel:
    """The sim's LD-OEM 1000 model as far as visibility goes (360° field of view)."""

    max_range_m: float = 30.0           # aslam_sim config scan_range_max_m
    no_return_clear_m: float = 4.0      # aslam_slam SlamConfig no_return_clear_m


DEFAULT_SENSOR = SensorModel()


def beam_angles(n):
    """Return n beam angles evenly over a full turn from -pi (LaserScan order)."""
    return -math.pi + np.arange(n) * (2.0 * math.pi / n)


def visible_lengths(world, x, y, n_beams, sensor=DEFAULT_SENSOR):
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


def _coverage_factor(world, reach_cells):
    """Return the coverage cell size in world cells: about 40,000 targets at most."""
    area = reach_cells * world.resolution ** 2
    return max(1, int(round(math.sqrt(area / 40000.0) / world.resolution)))


class Scene:
    """Targets, candidate viewpoints, their beams and the path graph of one world and start."""

    def __init__(self, world, start_pose=None, sensor=DEFAULT_SENSOR, spacing_m=None,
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
        self.start_cell = path_cell(self.passable, min(max(sy, 0), h - 1) // pf,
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
    chosen, _, count = cover(scene)
    return chosen, 100.0 * float((count > 0).sum()) / max(scene.reach_cells, 1)


def cover(scene):
    """Return (chosen, {k: cells k sees}, per-cell count of chosen viewpoints seeing it)."""
    chosen = greedy_cover(scene.cover, scene.t_weight.astype(float), scene.need)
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


def greedy_cover(sets, weight, need):
    """Return candidate indices by lazy greedy set cover until weight `need` is covered."""
    covered = np.zeros(len(weight), bool)
    heap = [(-float(weight[c].sum()), k) for k, c in enumerate(sets)]
    heapq.heapify(heap)
    chosen, total = [], 0.0
    while heap and total < need:
        _, k = heapq.heappop(heap)
        gain = float(weight[sets[k][~covered[sets[k]]]].sum())
        if gain <= 0.0:
            continue
        if heap and gain < -heap[0][0] - 1e-9:
            heapq.heappush(heap, (-gain, k))         # stale: re-rank with the true gain
            continue
        chosen.append(k)
        covered[sets[k]] = True
        total += gain
    return chosen


def path_cell(passable, py, px):
    """Return the flat index of the passable path cell nearest (py, px)."""
    if passable[py, px]:
        return py * passable.shape[1] + px
    _, (iy, ix) = ndimage.distance_transform_edt(~passable, return_indices=True)
    return int(iy[py, px]) * passable.shape[1] + int(ix[py, px])

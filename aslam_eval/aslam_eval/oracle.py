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
   seen (99 % of what any candidate sees, when doors too narrow for the robot hide some),
   checked cell by cell at full resolution, topped up if the grouping overstated it, pruned.
4. Tour: shortest paths between the start and the chosen viewpoints on the standable cells
   (scipy.sparse.csgraph Dijkstra on a 16-connected grid, at most 0.2 m cells: one call gives
   a row of the distance matrix, knight moves keep grid paths within 3 % of the taut length),
   then an open path from the start by nearest neighbour, improved by 2-opt and Or-opt; then
   rounds of moving viewpoints to candidates with smaller detours and dropping redundant
   ones, each keeping the share seen and never lengthening the tour.

``oracle_tour`` and ``tour_length_m`` cache results on disk (ASLAM_CACHE or
~/.cache/aslam/oracle), keyed by the world's rasters, start, sensor and algorithm version.
"""

from dataclasses import asdict, dataclass, field
import hashlib
import json
import os
import pathlib
import tempfile
import time

import numpy as np
from scipy.sparse.csgraph import dijkstra

from aslam_eval.open_tour import (
    improve_order,
    nearest_neighbour_order,
    open_tour_length,
    or_opt,
    two_opt,
)
from aslam_eval.viewpoints import (
    DEFAULT_SENSOR,
    INFLATION_MARGIN_M,
    ROBOT_RADIUS_M,
    TARGET_SEEN_PCT,
    Scene,
    SensorModel,
    beam_angles,
    choose_viewpoints,
    cover,
    seen_from,
    visible_lengths,
)
from aslam_sim.world import World

__all__ = ['INFLATION_MARGIN_M', 'ROBOT_RADIUS_M', 'TARGET_SEEN_PCT', 'OracleTour', 'Scene',
           'SensorModel', 'beam_angles', 'cache_key', 'choose_viewpoints', 'compute_oracle_tour',
           'improve_order', 'nearest_neighbour_order', 'nearest_view_tour_length',
           'open_tour_length', 'or_opt', 'oracle_tour', 'seen_from', 'tour_length_m', 'two_opt',
           'visible_lengths']

ALGORITHM_VERSION = 2   # bump whenever a result can change: old cache entries then miss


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


def compute_oracle_tour(world, start_pose=None, sensor=DEFAULT_SENSOR, progress=None,
                        spacing_m=None, n_beams=None):
    """Return the OracleTour of world from start_pose (not cached: see oracle_tour)."""
    say = progress or (lambda _msg: None)
    t0, cpu0 = time.perf_counter(), time.process_time()
    scene = Scene(world, start_pose, sensor, spacing_m, n_beams, progress)
    if not scene.reach_cells:
        return OracleTour(0.0, [], [], 0.0, round(time.perf_counter() - t0, 3))
    t2 = time.perf_counter()
    chosen, seen_by, count = cover(scene)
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


def cache_key(world, start_pose, sensor=DEFAULT_SENSOR):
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


def oracle_tour(world, start_pose=None, sensor=DEFAULT_SENSOR, progress=None, use_cache=True):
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

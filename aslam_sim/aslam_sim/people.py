"""Walking people: discs that stroll between random free places of a World, never into walls.

Each person walks at its own speed (up to max_speed_mps) to a random reachable target along
a path on a coarse grid (0.2 m nodes), pauses there, and picks the next target. An edge of
that grid is usable only if every fine cell centre on it has the person's radius plus half a
cell diagonal of clearance, so a disc anywhere on the path touches no wall; a 0.8 m door
stays passable for a 0.4 m disc. Paths come from one Dijkstra search per target (scipy,
bounded by PLAN_RANGE_M), so step() is a few float operations per person.

A person yields to the robot: if its next step would touch the robot disc given to step()
it waits, and after BLOCKED_REPLAN_S it walks somewhere else. People pass through each other.
"""

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

NODE_STEP_CELLS = 4
PLAN_RANGE_M = 15.0
MIN_LEG_M = 2.0
PAUSE_S = (0.5, 3.0)
MIN_SPEED_FRACTION = 0.5
MIN_START_DISTANCE_M = 2.0
BLOCKED_REPLAN_S = 2.0
CONTACT_MARGIN_M = 0.02


class PeopleError(ValueError):
    """People cannot be placed in this world (no free space wide enough for a person)."""


class People:
    """count persons of radius_m walking in world; deterministic for a seed."""

    def __init__(self, world, count, seed=0, radius_m=0.2, max_speed_mps=1.0, avoid_xy=None):
        if count < 0:
            raise PeopleError(f'count must be >= 0, got {count}')
        if not radius_m > 0 or not max_speed_mps > 0:
            raise PeopleError('radius_m and max_speed_mps must be > 0')
        self.world = world
        self.count = int(count)
        self.radius_m = float(radius_m)
        self.max_speed_mps = float(max_speed_mps)
        self._rng = np.random.default_rng(seed)
        self._build_graph()
        avoid = world.start_pose[:2] if avoid_xy is None else avoid_xy
        # plain lists, not arrays: step() touches single values, where numpy is slow
        self.xy = self._start_positions(avoid).tolist()              # [x, y] per person, m
        self._last = [tuple(p) for p in self.xy]   # the node last passed: plans start there
        self.speed = [0.0] * self.count
        self._path = [[] for _ in range(self.count)]                 # waypoints left, (x, y)
        self._pause = self._rng.uniform(0.0, PAUSE_S[1], self.count).tolist()  # staggered
        self._blocked = [0.0] * self.count

    # ---- the walkable graph ---------------------------------------------------------------

    def _build_graph(self):
        """Nodes every NODE_STEP_CELLS fine cells; 8-connected edges that keep a disc clear."""
        world = self.world
        res = world.resolution
        clear = world.clearance_m()
        need = self.radius_m + res * math.sqrt(0.5)
        k = NODE_STEP_CELLS
        h, w = clear.shape
        o = k // 2
        ny, nx = (h - o - 1) // k + 1, (w - o - 1) // k + 1
        rows = o + k * np.arange(ny)
        cols = o + k * np.arange(nx)
        node_ok = clear[np.ix_(rows, cols)] >= need
        index = np.arange(ny * nx).reshape(ny, nx)
        src, dst, length = [], [], []
        for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
            # min clearance over the fine cells on the edge from each node to its neighbour
            ys0, ys1 = (0, ny - dy)
            xs0, xs1 = (max(0, -dx), nx - max(dx, 0))
            a_rows, a_cols = rows[ys0:ys1], cols[xs0:xs1]
            edge_min = np.full((ys1 - ys0, xs1 - xs0), np.inf)
            for s in range(k + 1):
                fy = np.clip(a_rows + dy * s, 0, h - 1)
                fx = np.clip(a_cols + dx * s, 0, w - 1)
                edge_min = np.minimum(edge_min, clear[np.ix_(fy, fx)])
            ok = (edge_min >= need) & node_ok[ys0:ys1, xs0:xs1] \
                & node_ok[ys0 + dy:ys1 + dy, xs0 + dx:xs1 + dx]
            a = index[ys0:ys1, xs0:xs1][ok]
            b = index[ys0 + dy:ys1 + dy, xs0 + dx:xs1 + dx][ok]
            src += [a, b]
            dst += [b, a]
            length.append(np.full(2 * a.size, k * res * math.hypot(dx, dy)))
        n = ny * nx
        self._graph = coo_matrix((np.concatenate(length), (np.concatenate(src),
                                                             np.concatenate(dst))),
                                 shape=(n, n)).tocsr()
        self._nx = nx
        xs, ys = world.cell_center(cols, rows)
        self._node_xy = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        degree = np.diff(self._graph.indptr)
        self._walkable = np.flatnonzero(degree > 0)
        if self.count and not self._walkable.size:
            raise PeopleError(f'no free space in world {world.name} wide enough for a '
                              f'{2 * self.radius_m:g} m person')

    def _start_positions(self, avoid_xy):
        """Random walkable nodes at least MIN_START_DISTANCE_M from avoid_xy (when any is)."""
        if not self.count:
            return np.zeros((0, 2))
        nodes = self._walkable
        d = np.hypot(*(self._node_xy[nodes] - np.asarray(avoid_xy, dtype=float)).T)
        far = nodes[d >= MIN_START_DISTANCE_M]
        pool = far if far.size else nodes[np.argsort(-d)[:max(1, nodes.size // 10)]]
        return self._node_xy[self._rng.choice(pool, self.count)].copy()

    def _nearest_node(self, xy):
        res = self.world.resolution * NODE_STEP_CELLS
        o = NODE_STEP_CELLS // 2
        x0, y0 = self.world.cell_center(o, o)
        cx = int(round((xy[0] - x0) / res))
        cy = int(round((xy[1] - y0) / res))
        return cy * self._nx + cx

    def _plan(self, i):
        """Give person i a new target and the path to it; False if it stands on no node."""
        node = self._nearest_node(self._last[i])
        if not 0 <= node < self._node_xy.shape[0] or self._graph.indptr[node] == \
                self._graph.indptr[node + 1]:
            return False
        dist, pred = dijkstra(self._graph, indices=node, return_predecessors=True,
                              limit=PLAN_RANGE_M)
        reached = np.flatnonzero(np.isfinite(dist) & (dist >= MIN_LEG_M))
        if not reached.size:
            reached = np.flatnonzero(np.isfinite(dist))
        target = int(self._rng.choice(reached))
        path = []
        while target != node and target >= 0:
            path.append(self._node_xy[target])
            target = pred[target]
        path.append(self._node_xy[node])   # back along the current edge if stopped on it
        self._path[i] = [(float(p[0]), float(p[1])) for p in reversed(path)]
        lo = MIN_SPEED_FRACTION * self.max_speed_mps
        self.speed[i] = float(self._rng.uniform(lo, self.max_speed_mps))
        return True

    # ---- stepping -------------------------------------------------------------------------

    def step(self, dt_s, robot_disc=None):
        """Advance every person by dt_s; robot_disc = (x, y, radius_m) makes them yield."""
        for i in range(self.count):
            if self._pause[i] > 0.0:
                self._pause[i] -= dt_s
                if self._pause[i] <= 0.0 and not self._plan(i):
                    self._pause[i] = PAUSE_S[1]
                continue
            path = self._path[i]
            if not path:
                self._pause[i] = float(self._rng.uniform(*PAUSE_S))
                continue
            x, y = self.xy[i]
            budget = self.speed[i] * dt_s
            nx_, ny_, k = x, y, 0
            while budget > 0.0 and k < len(path):
                tx, ty = path[k]
                d = math.hypot(tx - nx_, ty - ny_)
                if d <= budget:
                    nx_, ny_ = tx, ty
                    budget -= d
                    k += 1
                else:
                    nx_ += (tx - nx_) * budget / d
                    ny_ += (ty - ny_) * budget / d
                    budget = 0.0
            if robot_disc is not None and self._into_robot(x, y, nx_, ny_, robot_disc):
                self._blocked[i] += dt_s
                if self._blocked[i] >= BLOCKED_REPLAN_S:
                    self._blocked[i] = 0.0
                    self._path[i] = []
                    self._pause[i] = float(self._rng.uniform(*PAUSE_S))
                continue
            self._blocked[i] = 0.0
            if k:
                self._last[i] = path[k - 1]
                del path[:k]
            self.xy[i] = [nx_, ny_]

    def _into_robot(self, x, y, nx_, ny_, robot_disc):
        rx, ry, rr = robot_disc
        reach = rr + self.radius_m + CONTACT_MARGIN_M
        d_new = math.hypot(nx_ - rx, ny_ - ry)
        return d_new < reach and d_new < math.hypot(x - rx, y - ry)

    def discs(self):
        """Return the persons as an (N, 3) array of x, y, radius (m)."""
        r = self.radius_m
        return np.array([(x, y, r) for x, y in self.xy], dtype=float).reshape(-1, 3)

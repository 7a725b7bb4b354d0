"""A* implementations across the partially explored 847 x 1057 warehouse grid.

Run: ``python bench/bench_planner.py``. One table: the same queries (random start/goal pairs in
the robot's free space, unknown lethal, robot radius 0.25 m + 0.05 m margin, wall cost on) for
our A* (python-tcod, work arrays reused), tcod set up per query, a numpy + heapq A*,
pyastar2d, scikit-image's MCP_Geometric and scipy.sparse.csgraph's Dijkstra (the reference).
"cost / optimum" is each path's cost in our cost model (astar.py) over Dijkstra's optimum.
"""

import heapq
import statistics
import sys
import time

from bench_goal_selection import bench_map  # the script's folder is on sys.path
import numpy as np
from results import write as write_results

N_QUERIES = 20
N_SLOW = 4  # queries for the slow implementations


def astar_heapq(cost, start, goal):
    """Return the cell path of a plain numpy + heapq A* (same cost model), or None."""
    from aslam_planner.core.astar import CARDINAL, DIAGONAL

    h, w = cost.shape
    flat = cost.ravel()
    g = np.full(h * w, np.iinfo(np.int64).max, np.int64)
    parent = np.full(h * w, -1, np.int64)
    closed = np.zeros(h * w, bool)
    s, t = start[0] * w + start[1], goal[0] * w + goal[1]
    gy, gx = goal
    least = int(flat[flat > 0].min())
    moves = [(dy, dx, DIAGONAL if dy and dx else CARDINAL)
             for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]
    g[s] = 0
    heap = [(0, s)]
    while heap:
        _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        if u == t:
            break
        closed[u] = True
        uy, ux = divmod(u, w)
        gu = g[u]
        for dy, dx, step in moves:
            vy, vx = uy + dy, ux + dx
            if not (0 <= vy < h and 0 <= vx < w):
                continue
            v = vy * w + vx
            c = flat[v]
            if c <= 0 or closed[v]:
                continue
            nd = gu + c * step
            if nd < g[v]:
                g[v] = nd
                parent[v] = u
                ady, adx = abs(vy - gy), abs(vx - gx)
                hv = least * (DIAGONAL * min(ady, adx) + CARDINAL * abs(ady - adx))
                heapq.heappush(heap, (nd + hv, v))
    if parent[t] < 0 and s != t:
        return None
    path = [t]
    while path[-1] != s:
        path.append(parent[path[-1]])
    return np.array([divmod(int(v), w) for v in path[::-1]])


def main():
    import pyastar2d
    from scipy.sparse.csgraph import dijkstra
    from skimage.graph import MCP_Geometric
    import tcod.path

    from aslam_common.grid import GridGeometry
    from aslam_planner.core.astar import CARDINAL, DIAGONAL, GridAStar, path_cost
    from aslam_planner.core.costmap import CostmapConfig, build_costmap
    from aslam_planner.core.dijkstra import grid_graph
    from aslam_planner.core.path_planner import PathPlanner

    began = time.perf_counter()
    grid, res, origin = bench_map()
    geometry = GridGeometry(res, origin, grid.shape)
    t0 = time.perf_counter()
    costmap = build_costmap(grid, geometry, CostmapConfig())
    costmap_ms = (time.perf_counter() - t0) * 1e3
    cost = costmap.cost
    labels = costmap.labels
    biggest = np.bincount(labels.ravel())[1:].argmax() + 1
    free = np.argwhere(labels == biggest)
    rng = np.random.default_rng(7)
    queries = [tuple(map(tuple, free[rng.integers(len(free), size=2)]))
               for _ in range(N_QUERIES)]

    t0 = time.perf_counter()
    graph = grid_graph(cost)
    graph_s = time.perf_counter() - t0
    ours = GridAStar(cost)
    optimum, timings = [], {}

    def run(name, fn, n):
        times, cpu, ratios = [], [], []
        for q, (start, goal) in enumerate(queries[:n]):
            t, c = time.perf_counter(), time.process_time()
            cells = fn(start, goal)
            times.append((time.perf_counter() - t) * 1e3)
            cpu.append((time.process_time() - c) * 1e3)
            ratios.append(path_cost(cost, cells) / optimum[q])
        timings[name] = (n, statistics.median(times), statistics.median(cpu), max(cpu),
                         max(ratios))

    def reference(start, goal):
        s, t = start[0] * cost.shape[1] + start[1], goal[0] * cost.shape[1] + goal[1]
        dist, pred = dijkstra(graph, indices=s, return_predecessors=True,
                              limit=ours.plan(start, goal).cost + 1)
        path = [t]
        while path[-1] != s:
            path.append(pred[path[-1]])
        return np.array([divmod(int(v), cost.shape[1]) for v in path[::-1]])

    for start, goal in queries:
        optimum.append(dijkstra_cost_of(graph, cost, start, goal, ours))
    run('ours: tcod A*, work arrays reused', lambda s, g: ours.plan(s, g).cells, N_QUERIES)

    def tcod_fresh(start, goal):
        graph_ = tcod.path.SimpleGraph(cost=cost, cardinal=CARDINAL, diagonal=DIAGONAL,
                                       greed=int(cost[cost > 0].min()))
        finder = tcod.path.Pathfinder(graph_)
        finder.add_root(start)
        return np.asarray(finder.path_to(goal))
    run('tcod A*, set up per query', tcod_fresh, N_QUERIES)

    weights = np.where(cost > 0, cost / cost[cost > 0].min(), np.inf).astype(np.float32)
    run('pyastar2d (diagonal step = straight)',
        lambda s, g: pyastar2d.astar_path(weights, s, g, allow_diagonal=True), N_QUERIES)

    def mcp(start, goal):
        m = MCP_Geometric(np.where(cost > 0, cost, np.inf).astype(float), fully_connected=True)
        m.find_costs([start], [goal])
        return np.asarray(m.traceback(goal))
    run('scikit-image MCP_Geometric (Dijkstra)', mcp, N_SLOW)
    run('scipy csgraph Dijkstra (bounded, prebuilt)', reference, N_SLOW)
    run('numpy + heapq A*', lambda s, g: astar_heapq(cost, s, g), N_SLOW)

    planner = PathPlanner()
    planner.set_map(grid, geometry)
    planner.costmap()
    plan_times, plan_cpu = [], []
    for start, goal in queries:
        t, c = time.perf_counter(), time.process_time()
        result = planner.plan(geometry.cell_to_world(start), geometry.cell_to_world(goal))
        plan_times.append((time.perf_counter() - t) * 1e3)
        plan_cpu.append((time.process_time() - c) * 1e3)
        assert result.success, result.message

    cells = [len(ours.plan(s, g).cells) for s, g in queries]
    print(f'grid {grid.shape[1]} x {grid.shape[0]} at {res} m, {len(free)} reachable cells; '
          f'{N_QUERIES} random pairs, median path {statistics.median(cells)} cells '
          f'({statistics.median(cells) * res:.1f} m+); costmap build {costmap_ms:.0f} ms, '
          f'csgraph graph build {graph_s:.1f} s')
    print(f'\n{"A* across 847 x 1057":42s} {"queries":>7s} {"wall ms":>8s} {"CPU ms":>7s} '
          f'{"max CPU":>8s} {"cost/optimum":>12s}')
    for name, (n, median, cpu, worst, ratio) in timings.items():
        print(f'{name:42s} {n:7d} {median:8.1f} {cpu:7.1f} {worst:8.1f} {ratio:12.4f}')
    print(f'{"PathPlanner.plan (A* + shortcut + checks)":42s} {N_QUERIES:7d} '
          f'{statistics.median(plan_times):8.1f} {statistics.median(plan_cpu):7.1f} '
          f'{max(plan_cpu):8.1f} {"-":>12s}')
    print('(wall ms suffer from other load on a shared machine; CPU ms is this process alone)')
    table = [{'implementation': name, 'queries': n, 'wall ms': round(median, 1),
              'CPU ms': round(cpu, 1), 'max CPU ms': round(worst, 1),
              'cost / optimum': round(ratio, 4)}
             for name, (n, median, cpu, worst, ratio) in timings.items()]
    table.append({'implementation': 'PathPlanner.plan (A* + shortcut + checks)',
                  'queries': N_QUERIES, 'wall ms': round(statistics.median(plan_times), 1),
                  'CPU ms': round(statistics.median(plan_cpu), 1),
                  'max CPU ms': round(max(plan_cpu), 1), 'cost / optimum': '-'})
    write_results('bench_planner', table,
                  baseline={'optimum': 'scipy csgraph Dijkstra (cost / optimum = 1)'},
                  notes=f'grid {grid.shape[1]} x {grid.shape[0]} at {res} m, {N_QUERIES} random '
                        f'pairs, median path {statistics.median(cells)} cells; costmap build '
                        f'{costmap_ms:.0f} ms; target median <= 20 ms.')
    print(f'\ntotal bench time {time.perf_counter() - began:.0f} s')
    return 0


def dijkstra_cost_of(graph, cost, start, goal, ours):
    """Return Dijkstra's optimal cost between two cells (search bounded by our A* cost)."""
    from scipy.sparse.csgraph import dijkstra

    s, t = start[0] * cost.shape[1] + start[1], goal[0] * cost.shape[1] + goal[1]
    bound = ours.plan(start, goal).cost
    return float(dijkstra(graph, indices=s, limit=bound + 1)[t])


if __name__ == '__main__':
    sys.exit(main())

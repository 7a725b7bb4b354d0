"""Goal selection on a partially explored 847 x 1057 grid: vectorised vs a per-cell loop.

Run: ``python bench/bench_goal_selection.py``. One table: the paper's Algorithm 1 as a
straightforward per-cell Python implementation (the baseline, same run), our vectorised one,
the default with failure-removers, and the baseline strategies; the paper's Matlab time is
quoted for reference. The grid is the warehouse map of ../shared/data/maps cropped to
1057 rows x 847 columns and scanned by a ray caster from poses along a tour (module
functions ``bench_map`` etc., also used by bench_planner.py).
"""

import pathlib
import statistics
import sys
import time

import numpy as np
from PIL import Image
from results import write as write_results

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / 'shared'
RESOLUTION_M = 0.03
SHAPE = (1057, 847)
# scan poses along a tour through the lower aisles, in the cropped map's frame [m]
TOUR_XY = [(2.0, 1.5), (23.0, 1.5), (23.0, 6.0), (9.5, 6.0), (9.5, 14.0), (16.5, 14.0)]
SCAN_SPACING_M = 3.0
QUERY_XY = [(16.5, 14.0), (9.5, 10.0), (20.0, 1.5), (4.0, 1.5), (23.0, 6.0)]


def truth_map():
    """Return the cropped warehouse (H, W) int8 0 free / 1 occupied / -1 unknown, row 0 low y."""
    image = np.array(Image.open(SHARED / 'data' / 'maps' / 'warehouse.pgm'))[::-1]
    crop = image[:SHAPE[0], :SHAPE[1]]
    grid = np.full(SHAPE, -1, np.int8)
    grid[crop >= 250] = 0
    grid[crop <= 50] = 1
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    return grid


def scan_into(grid, truth, x, y, range_m=15.0, n_beams=720):
    """Mark what a 720-beam 2D LiDAR at (x, y) sees of truth into grid (in place)."""
    steps = np.arange(0.0, range_m, RESOLUTION_M / 2)
    angles = np.linspace(-np.pi, np.pi, n_beams, endpoint=False)
    ix = np.clip(((x + np.cos(angles)[:, None] * steps) / RESOLUTION_M).astype(int),
                 0, SHAPE[1] - 1)
    iy = np.clip(((y + np.sin(angles)[:, None] * steps) / RESOLUTION_M).astype(int),
                 0, SHAPE[0] - 1)
    blocked = truth[iy, ix] != 0
    first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), len(steps))
    seen = np.arange(len(steps))[None, :] < first[:, None]
    grid[iy[seen], ix[seen]] = 0
    rows = np.nonzero(first < len(steps))[0]
    hit_iy, hit_ix = iy[rows, first[rows]], ix[rows, first[rows]]
    grid[hit_iy, hit_ix] = np.where(truth[hit_iy, hit_ix] == 1, 1, grid[hit_iy, hit_ix])


def bench_map():
    """Return (grid int8 (H, W), resolution_m, origin_xy) explored along TOUR_XY."""
    truth = truth_map()
    grid = np.full(SHAPE, -1, np.int8)
    for (x0, y0), (x1, y1) in zip(TOUR_XY[:-1], TOUR_XY[1:]):
        n = max(1, int(np.hypot(x1 - x0, y1 - y0) / SCAN_SPACING_M))
        for t in np.arange(n) / n:
            scan_into(grid, truth, x0 + t * (x1 - x0), y0 + t * (y1 - y0))
    scan_into(grid, truth, *TOUR_XY[-1])
    return grid, RESOLUTION_M, (0.0, 0.0)


def select_goal_loop(grid, resolution, origin_xy, robot_xy, k=7, seed=0):
    """Return the paper's goal with per-cell Python loops (candidates and weights)."""
    from aslam_frontier.core.candidates import candidate_cells_loop
    from aslam_frontier.core.clustering import cluster_candidates

    mask = candidate_cells_loop(grid)
    xy = []
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            if mask[i, j]:
                xy.append((origin_xy[0] + (j + 0.5) * resolution,
                           origin_xy[1] + (i + 0.5) * resolution))
    labels, _ = cluster_candidates(np.array(xy), k, seed)
    sizes = {}
    for label in labels:
        sizes[label] = sizes.get(label, 0) + 1
    best, best_w = None, 0.0
    for (x, y), label in zip(xy, labels):
        w = sizes[label] / max(np.hypot(x - robot_xy[0], y - robot_xy[1]), 1e-3) ** 0.5
        if w > best_w:
            best, best_w = (x, y), w
    return best, len(xy)


CPU_MS = []  # CPU time of every timed call (the wall time suffers on a shared machine)


def timed(fn, repeat):
    """Return (median wall ms, last result) of repeat calls of fn(); CPU ms go to CPU_MS."""
    times, cpu, result = [], [], None
    for _ in range(repeat):
        began, began_cpu = time.perf_counter(), time.process_time()
        result = fn()
        times.append((time.perf_counter() - began) * 1e3)
        cpu.append((time.process_time() - began_cpu) * 1e3)
    CPU_MS.append(statistics.median(cpu))
    return statistics.median(times), result


def cpu_since(start):
    """Return the median of the CPU medians recorded since index start."""
    return statistics.median(CPU_MS[start:])


def main():
    from aslam_common.grid import GridGeometry
    from aslam_frontier.core.goal_selection import SelectionConfig, select_goal
    from aslam_frontier.core.reachability import FreeSpace

    began = time.perf_counter()
    grid, res, origin = bench_map()
    geometry = GridGeometry(res, origin, grid.shape)
    print(f'grid {grid.shape[1]} x {grid.shape[0]} cells at {res} m: '
          f'{(grid == -1).mean():.0%} unknown, built in {time.perf_counter() - began:.1f} s')
    rows = []
    loop_ms, (loop_goal, n_loop) = timed(lambda: select_goal_loop(grid, res, origin,
                                                                  QUERY_XY[0]), 1)
    loop_cpu = CPU_MS[-1]
    paper = SelectionConfig.paper()
    select_goal(grid, res, origin, QUERY_XY[0], config=paper)  # warm-up (imports, threads)
    mark = len(CPU_MS)
    fast = [timed(lambda q=q: select_goal(grid, res, origin, q, config=paper), 5)
            for q in QUERY_XY]
    same = np.allclose(fast[0][1].goal_xy, loop_goal)
    rows.append(('paper, per-cell Python loop (baseline)', 1, loop_ms, loop_cpu, n_loop, '-'))
    rows.append(('paper, vectorised (Algorithm 1 exactly)', 5 * len(QUERY_XY),
                 statistics.median(t for t, _ in fast), cpu_since(mark),
                 fast[0][1].candidate_count, 'yes' if same else 'NO'))
    space_ms, space = timed(lambda: FreeSpace(grid, geometry, 0.30, unknown_clearance_m=0.30), 3)
    space_cpu = CPU_MS[-1]
    mark = len(CPU_MS)
    default = [timed(lambda q=q: select_goal(grid, res, origin, q, free_space=space), 5)
               for q in QUERY_XY]
    rows.append(('default (removers on), FreeSpace reused', 5 * len(QUERY_XY),
                 statistics.median(t for t, _ in default), cpu_since(mark),
                 default[0][1].candidate_count,
                 'yes' if all(np.allclose(d[1].goal_xy, f[1].goal_xy)
                              for d, f in zip(default, fast)) else 'moved'))
    rows.append(('  + FreeSpace build (once per new map)', 3, space_ms, space_cpu, '-', '-'))
    for strategy in ('nearest', 'explore_lite', 'info_gain'):
        config = SelectionConfig(strategy=strategy)
        mark = len(CPU_MS)
        runs = [timed(lambda q=q, c=config: select_goal(grid, res, origin, q, config=c,
                                                        free_space=space), 3)
                for q in QUERY_XY]
        rows.append((f'{strategy}, FreeSpace reused', 3 * len(QUERY_XY),
                     statistics.median(t for t, _ in runs), cpu_since(mark),
                     runs[0][1].candidate_count, '-'))
    print(f'\n{"goal selection on 847 x 1057":46s} {"runs":>5s} {"wall ms":>9s} '
          f'{"CPU ms":>9s} {"cands":>6s} {"same goal":>9s}')
    for name, runs, ms, cpu, cands, same_goal in rows:
        print(f'{name:46s} {runs!s:>5s} {ms:9.1f} {cpu:9.1f} {cands!s:>6s} {same_goal:>9s}')
    print(f'{"paper, Matlab (Mihalik et al. 2022, quoted)":46s} {"-":>5s} {360.0:9.1f}')
    print(f'\nspeed-up vectorised vs per-cell loop: {loop_cpu / rows[1][3]:.0f}x (CPU); '
          f'total bench time {time.perf_counter() - began:.0f} s')
    columns = ('method', 'runs', 'wall ms', 'CPU ms', 'candidates', 'same goal')
    write_results('bench_goal_selection',
                  [dict(zip(columns, (name, runs, round(ms, 1), round(cpu, 1), cands, same)))
                   for name, runs, ms, cpu, cands, same in rows],
                  baseline={'per-cell Python loop, same run': f'{loop_cpu:.0f} ms CPU',
                            'paper, Matlab (Mihalik et al. 2022, quoted)': '360 ms',
                            'speed-up vectorised vs loop (CPU)': f'{loop_cpu / rows[1][3]:.0f}x'},
                  notes=f'grid {grid.shape[1]} x {grid.shape[0]} cells at {res} m, '
                        f'{(grid == -1).mean():.0%} unknown; target median <= 10 ms.')
    return 0


if __name__ == '__main__':
    sys.exit(main())

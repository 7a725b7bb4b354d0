"""Run metrics against the simulator's ground truth, one set for demo, explore_batch, benches.

- Reachable free space: the free cells of the true map 8-connected through free cells to the
  start cell (no robot-radius inflation: a gap one cell wide still connects).
- Coverage: the share of those cells whose centre falls on a known (free or occupied) cell of
  the built map, looked up at the same world point (the built map may have any origin, size and
  resolution; outside it = unknown). AOI coverage is the same over the free cells whose centres
  lie in the area of interest (the paper's measure, ``coverage_pct``).
- Map accuracy: of the true walls the robot could face (true occupied cells 8-adjacent to a
  reachable free cell, glass included), the share within one cell of a built occupied cell; and
  of the built occupied cells, the share within one cell of any true occupied cell. "One cell"
  is one cell of the coarser of the two grids (Chebyshev distance, in world cells).
- Path metrics from the ground-truth trajectory: path length, path until a coverage level was
  first reached (from the truth-coverage timeline), exploration path (start to the last goal),
  finished at home, and ATE (RMSE of SLAM positions against the interpolated ground truth).
"""

from dataclasses import dataclass
import math
import weakref

import numpy as np
from scipy import ndimage

_EIGHT = np.ones((3, 3), bool)
_reachable_cache = weakref.WeakKeyDictionary()     # world -> (occupied array, {cell: mask})


@dataclass(frozen=True)
class Coverage:
    aoi_pct: float                  # share of free AOI cells the map knows, 0..100
    aoi_cells: int                  # ground-truth free cells (world resolution) in the AOI
    aoi_unknown_cells: int
    reachable_pct: float            # same over the reachable free space (module docstring)
    reachable_cells: int
    reachable_unknown_cells: int
    aoi_false_occupied_cells: int = 0   # free AOI cells the map calls occupied (>= occ thresh)


def start_cell(world, start_xy):
    """Return (iy, ix) of the free cell holding start_xy, else the nearest free one within 5."""
    ix, iy = (int(v) for v in world.world_to_cell(start_xy[0], start_xy[1]))
    free = ~world.occupied
    h, w = free.shape
    if 0 <= ix < w and 0 <= iy < h and free[iy, ix]:
        return iy, ix
    n = 5
    y0, x0 = max(iy - n, 0), max(ix - n, 0)
    ys, xs = np.nonzero(free[y0:max(iy + n + 1, 0), x0:max(ix + n + 1, 0)])
    if not len(xs):
        return None
    k = int(np.argmin((xs + x0 - ix) ** 2 + (ys + y0 - iy) ** 2))
    return int(ys[k] + y0), int(xs[k] + x0)


def reachable_free_mask(world, start_xy=None):
    """Return the reachable free space (bool (H, W)): free cells 8-connected to the start cell.

    start_xy defaults to the world's start pose; empty when the start is boxed in by walls.
    Cached per world and start cell (recomputed if world.occupied is replaced).
    """
    start = world.start_pose[:2] if start_xy is None else start_xy
    cell = start_cell(world, start)
    if cell is None:
        return np.zeros(world.occupied.shape, bool)
    occ, masks = _reachable_cache.get(world, (None, None))
    if occ is not world.occupied:
        masks = {}
        _reachable_cache[world] = (world.occupied, masks)
    if cell not in masks:
        labels, _ = ndimage.label(~world.occupied, structure=_EIGHT)
        masks[cell] = labels == labels[cell]
    return masks[cell].copy()


def sample_grid(world, grid_data, width, height, resolution, origin_xy):
    """Return the map's value at every world cell centre (H, W) int16; -1 outside the map."""
    grid = np.asarray(grid_data).reshape(int(height), int(width)).astype(np.int16)
    h, w = world.occupied.shape
    xs, ys = world.cell_center(np.arange(w), np.arange(h))
    gx = np.floor((xs - origin_xy[0]) / resolution).astype(np.int64)
    gy = np.floor((ys - origin_xy[1]) / resolution).astype(np.int64)
    in_x = (gx >= 0) & (gx < width)
    in_y = (gy >= 0) & (gy < height)
    sampled = grid[np.clip(gy, 0, height - 1)[:, None], np.clip(gx, 0, width - 1)[None, :]]
    return np.where(in_y[:, None] & in_x[None, :], sampled, -1)


def _pct(part, total):
    return 100.0 * part / total if total else 0.0


def coverage(world, grid_data, width, height, resolution, origin_xy, aoi=None, start_xy=None,
             occupied_thresh=65):
    """Return Coverage of an OccupancyGrid (int8 data, row-major, row 0 = bottom) on world.

    aoi defaults to the world's own, start_xy to the world's start pose. Only -1 is unknown;
    occupied_thresh only counts the free AOI cells the map calls occupied.
    """
    sampled = sample_grid(world, grid_data, width, height, resolution, origin_xy)
    known = sampled != -1
    in_aoi = world.aoi_mask(aoi) & world.free_mask()
    reachable = reachable_free_mask(world, start_xy)
    aoi_cells, aoi_known = int(in_aoi.sum()), int((in_aoi & known).sum())
    reach_cells, reach_known = int(reachable.sum()), int((reachable & known).sum())
    return Coverage(
        aoi_pct=_pct(aoi_known, aoi_cells), aoi_cells=aoi_cells,
        aoi_unknown_cells=aoi_cells - aoi_known,
        reachable_pct=_pct(reach_known, reach_cells), reachable_cells=reach_cells,
        reachable_unknown_cells=reach_cells - reach_known,
        aoi_false_occupied_cells=int((in_aoi & (sampled >= occupied_thresh)).sum()))


def map_accuracy(world, grid_data, width, height, resolution, origin_xy, start_xy=None,
                 occupied_thresh=65):
    """Return {'true_walls_found_pct', 'built_walls_true_pct', 'true_wall_cells', ...}.

    See the module docstring; percentages are None when their denominator is empty.
    """
    grid = np.asarray(grid_data).reshape(int(height), int(width))
    built_occ = grid >= occupied_thresh
    tol = max(1, int(math.ceil(max(resolution, world.resolution) / world.resolution - 1e-9)))
    structure = np.ones((2 * tol + 1, 2 * tol + 1), bool)
    reachable = reachable_free_mask(world, start_xy)
    true_walls = world.occupied & ndimage.binary_dilation(reachable, _EIGHT)
    # built walls on the world raster: sampled at world centres, plus the world cell under each
    # built occupied cell's centre (a finer built map has walls thinner than one world cell)
    on_world = sample_grid(world, grid, width, height, resolution, origin_xy) >= occupied_thresh
    by, bx = np.nonzero(built_occ)
    cx = origin_xy[0] + (bx + 0.5) * resolution
    cy = origin_xy[1] + (by + 0.5) * resolution
    wx, wy = world.world_to_cell(cx, cy)
    inside = world.in_bounds(wx, wy)
    on_world[wy[inside], wx[inside]] = True
    found = true_walls & ndimage.binary_dilation(on_world, structure)
    near_true = ndimage.binary_dilation(world.occupied, structure)
    built_true = int(near_true[wy[inside], wx[inside]].sum())
    n_true, n_built = int(true_walls.sum()), int(len(bx))
    return {
        'true_walls_found_pct': round(_pct(int(found.sum()), n_true), 3) if n_true else None,
        'built_walls_true_pct': round(_pct(built_true, n_built), 3) if n_built else None,
        'true_wall_cells': n_true, 'built_wall_cells': n_built, 'tolerance_cells': tol}


def timeline_row(cov, stamp_s, path_m):
    """Return one truth-coverage timeline row: (t s, AOI %, true path m, reachable %)."""
    return (float(stamp_s), round(cov.aoi_pct, 3), round(float(path_m), 3),
            round(cov.reachable_pct, 3))


def path_to_coverage(timeline, pct):
    """Return the true path [m] when reachable coverage first reached pct, None if never.

    Rows are timeline_row tuples; a row of three (an older run) carries no reachable coverage
    and never counts.
    """
    for row in timeline or []:
        if len(row) >= 4 and row[3] is not None and row[3] >= pct:
            return float(row[2])
    return None


def _xy(traj):
    return np.asarray(traj, float).reshape(-1, 4)[:, 1:3]


def path_length_m(traj):
    """Return the length [m] of a (N, 4) t, x, y, yaw trajectory."""
    xy = _xy(traj)
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0


def exploration_path_m(ground_truth, goals, tolerance_m=0.5):
    """Return the true path [m] from the start until the robot was last at the last goal.

    goals: [{x, y, ...}] in dispatch order; "at" = within tolerance_m, else the closest pose.
    None without goals or trajectory.
    """
    xy = _xy(ground_truth)
    if not goals or len(xy) == 0:
        return None
    d = np.hypot(xy[:, 0] - goals[-1]['x'], xy[:, 1] - goals[-1]['y'])
    near = np.flatnonzero(d <= tolerance_m)
    end = int(near[-1]) if len(near) else int(np.argmin(d))
    return path_length_m(np.asarray(ground_truth, float).reshape(-1, 4)[:end + 1])


def finished_at_home(ground_truth, start_xy, tolerance_m=0.5):
    """Return whether the last true pose is within tolerance_m of start_xy (None if no poses)."""
    xy = _xy(ground_truth)
    if len(xy) == 0:
        return None
    return bool(math.hypot(xy[-1, 0] - start_xy[0], xy[-1, 1] - start_xy[1]) <= tolerance_m)


def trajectory_error(est, ref, max_dt_s=0.1):
    """RMSE [m] of est positions against ref interpolated at est's stamps; None if no overlap."""
    est, ref = np.asarray(est, float).reshape(-1, 4), np.asarray(ref, float).reshape(-1, 4)
    if len(est) == 0 or len(ref) < 2:
        return None
    inside = (est[:, 0] >= ref[0, 0] - max_dt_s) & (est[:, 0] <= ref[-1, 0] + max_dt_s)
    if not inside.any():
        return None
    t = est[inside, 0]
    x = np.interp(t, ref[:, 0], ref[:, 1])
    y = np.interp(t, ref[:, 0], ref[:, 2])
    err = np.hypot(est[inside, 1] - x, est[inside, 2] - y)
    return float(np.sqrt(np.mean(err ** 2)))

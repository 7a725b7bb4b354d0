"""Coverage of a map against the simulator's ground truth: the paper's success measure.

"Known" means the map cell covering a ground-truth free cell is not -1. The map may have any
resolution and origin: it is sampled at every world cell centre (outside the map = unknown).
"""

from dataclasses import dataclass

import numpy as np

from .world import DEFAULT_ROBOT_RADIUS_M


@dataclass(frozen=True)
class Coverage:
    aoi_pct: float                  # share of free AOI cells the map knows, 0..100
    aoi_cells: int                  # ground-truth free cells (world resolution) in the AOI
    aoi_unknown_cells: int
    reachable_pct: float            # same over the free floor the robot's disc can cover
    reachable_cells: int
    reachable_unknown_cells: int
    aoi_false_occupied_cells: int = 0   # free AOI cells the map calls occupied (>= occ thresh)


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


def _pct(known, total):
    return 100.0 * known / total if total else 0.0


def coverage(world, grid_data, width, height, resolution, origin_xy, aoi=None, free_thresh=25,
             occupied_thresh=65, robot_radius_m=DEFAULT_ROBOT_RADIUS_M, start_xy=None):
    """Return Coverage of an OccupancyGrid (int8 data, row-major, row 0 = bottom) on world.

    aoi defaults to the world's own; "reachable" is the floor a disc of robot_radius_m can
    cover from start_xy (default: the world's start pose). free_thresh is accepted for
    symmetry with map thresholds; only -1 counts as unknown.
    """
    del free_thresh   # any value other than -1 is "known", whether free or occupied
    sampled = sample_grid(world, grid_data, width, height, resolution, origin_xy)
    known = sampled != -1
    free = world.free_mask()
    in_aoi = world.aoi_mask(aoi) & free
    start = world.start_pose[:2] if start_xy is None else start_xy
    reachable = world.reachable_floor_mask(start, robot_radius_m)
    aoi_cells = int(in_aoi.sum())
    aoi_known = int((in_aoi & known).sum())
    reach_cells = int(reachable.sum())
    reach_known = int((reachable & known).sum())
    return Coverage(
        aoi_pct=_pct(aoi_known, aoi_cells), aoi_cells=aoi_cells,
        aoi_unknown_cells=aoi_cells - aoi_known,
        reachable_pct=_pct(reach_known, reach_cells), reachable_cells=reach_cells,
        reachable_unknown_cells=reach_cells - reach_known,
        aoi_false_occupied_cells=int((in_aoi & (sampled >= occupied_thresh)).sum()))

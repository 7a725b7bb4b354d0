"""Coverage of the area of interest as the explorer sees it: the known share of its cells.

Computed from the occupancy grid alone (no ground truth): a cell is known when it is not −1.
AOI cells beyond the grid's current extent count as unknown (the map has not grown there).
"""

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class MapCoverage:
    """Known share of the area of interest, in percent, with the cell counts behind it."""

    pct: float
    aoi_cells: int
    unknown_cells: int


def aoi_cell_ranges(aoi, resolution, origin_xy):
    """Return the (ix0, ix1, iy0, iy1) half-open cell ranges whose centres lie inside aoi."""
    x_min, x_max, y_min, y_max = aoi
    ox, oy = origin_xy
    # cell i spans [o + i r, o + (i + 1) r); inside when x_min <= o + (i + 0.5) r <= x_max
    ix0 = math.ceil((x_min - ox) / resolution - 0.5 - 1e-9)
    ix1 = math.floor((x_max - ox) / resolution - 0.5 + 1e-9) + 1
    iy0 = math.ceil((y_min - oy) / resolution - 0.5 - 1e-9)
    iy1 = math.floor((y_max - oy) / resolution - 0.5 + 1e-9) + 1
    return ix0, max(ix0, ix1), iy0, max(iy0, iy1)


def frontier_seen(grid, resolution, origin_xy, cell_xy, aoi=None, radius_m=1.0, max_unknown=5,
                  free_thresh=25):
    """Return True when at most max_unknown frontier cells lie within radius_m of cell_xy.

    cell_xy: the candidate cell a goal was chosen for (Algorithm 1 wants at least 9 unknown
    cells in its 5 x 5 window). A frontier cell is an unknown cell with a free 4-neighbour:
    unknown cells enclosed by walls (the inside of a pot or a pillar, never observable) do
    not keep a mapped frontier open. Only cells whose centres lie in aoi count (None: all);
    cells beyond the grid count as unknown (the map has not grown there yet). grid holds
    OccupancyGrid values (-1 unknown, 0..100); free is 0..free_thresh.
    """
    grid = np.asarray(grid)
    height, width = grid.shape
    r = int(math.ceil(radius_m / resolution))
    cx = math.floor((cell_xy[0] - origin_xy[0]) / resolution)
    cy = math.floor((cell_xy[1] - origin_xy[1]) / resolution)
    # the disc's window and one cell around it (neighbours), unknown beyond the grid
    ix = np.arange(cx - r - 1, cx + r + 2)
    iy = np.arange(cy - r - 1, cy + r + 2)
    inside = (ix[None, :] >= 0) & (ix[None, :] < width) & (iy[:, None] >= 0) & \
        (iy[:, None] < height)
    window = np.full(inside.shape, -1, grid.dtype)
    window[inside] = grid[np.clip(iy, 0, height - 1)[:, None],
                          np.clip(ix, 0, width - 1)[None, :]][inside]
    unknown = window < 0
    free = (window >= 0) & (window <= free_thresh)
    near_free = np.zeros(free.shape, bool)
    near_free[1:, :] |= free[:-1, :]
    near_free[:-1, :] |= free[1:, :]
    near_free[:, 1:] |= free[:, :-1]
    near_free[:, :-1] |= free[:, 1:]
    frontier = (unknown & near_free)[1:-1, 1:-1]
    xs = origin_xy[0] + (ix[1:-1] + 0.5) * resolution
    ys = origin_xy[1] + (iy[1:-1] + 0.5) * resolution
    count = np.hypot(xs[None, :] - cell_xy[0], ys[:, None] - cell_xy[1]) <= radius_m
    if aoi is not None:
        count &= ((xs >= aoi[0]) & (xs <= aoi[1]))[None, :]
        count &= ((ys >= aoi[2]) & (ys <= aoi[3]))[:, None]
    return int((frontier & count).sum()) <= max_unknown


def map_coverage(grid, resolution, origin_xy, aoi=None):
    """Known share of the AOI on grid (int8 (H, W), row 0 = lowest y, −1 unknown).

    aoi is (x_min, x_max, y_min, y_max) in metres, or None for the whole grid.
    """
    grid = np.asarray(grid)
    height, width = grid.shape
    if aoi is None:
        total = grid.size
        unknown = int(np.count_nonzero(grid < 0))
    else:
        ix0, ix1, iy0, iy1 = aoi_cell_ranges(aoi, resolution, origin_xy)
        total = (ix1 - ix0) * (iy1 - iy0)
        inside = grid[max(iy0, 0):max(min(iy1, height), 0), max(ix0, 0):max(min(ix1, width), 0)]
        known = int(np.count_nonzero(inside >= 0))
        unknown = total - known
    pct = 100.0 * (total - unknown) / total if total else 0.0
    return MapCoverage(pct, int(total), int(unknown))

"""Occupancy-grid values and cell geometry shared by the planner and goal selection.

Grids are (H, W) arrays indexed ``[iy, ix]`` with row 0 at the lowest y, as nav_msgs/OccupancyGrid
stores them; ``origin_xy`` is the world position of the lower-left corner of cell (0, 0).
"""

from dataclasses import dataclass

import numpy as np

FREE = 0
OCCUPIED = 1
UNKNOWN = -1


def ternary_grid(data, occupied_thresh=65, free_thresh=25):
    """Return OccupancyGrid values (-1, 0..100) as 0 free / 1 occupied / -1 unknown (int8).

    Values >= occupied_thresh are occupied, 0 <= value <= free_thresh are free, and everything
    else (negative, or between the thresholds) is unknown, as in nav2's trinary mode.
    """
    data = np.asarray(data)
    grid = np.full(data.shape, UNKNOWN, np.int8)
    grid[(data >= 0) & (data <= free_thresh)] = FREE
    grid[data >= occupied_thresh] = OCCUPIED
    return grid


@dataclass(frozen=True)
class GridGeometry:
    """Where a grid sits in the world: resolution (m/cell), lower-left corner, shape (H, W)."""

    resolution: float
    origin_xy: tuple
    shape: tuple

    def world_to_cell(self, xy):
        """Return integer cells (..., 2) as (iy, ix) for world points (..., 2) as (x, y) [m]."""
        xy = np.asarray(xy, float)
        ix = np.floor((xy[..., 0] - self.origin_xy[0]) / self.resolution).astype(np.int64)
        iy = np.floor((xy[..., 1] - self.origin_xy[1]) / self.resolution).astype(np.int64)
        return np.stack([iy, ix], axis=-1)

    def cell_to_world(self, cells):
        """Return cell centres (..., 2) as (x, y) [m] for cells (..., 2) as (iy, ix)."""
        cells = np.asarray(cells)
        x = self.origin_xy[0] + (cells[..., 1] + 0.5) * self.resolution
        y = self.origin_xy[1] + (cells[..., 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def contains(self, cells):
        """Return True where cells (..., 2) as (iy, ix) lie inside the grid."""
        cells = np.asarray(cells)
        return ((cells[..., 0] >= 0) & (cells[..., 0] < self.shape[0])
                & (cells[..., 1] >= 0) & (cells[..., 1] < self.shape[1]))

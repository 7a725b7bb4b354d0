"""Inflation of occupied cells by the robot radius (+ margin), from a Euclidean distance map."""

import numpy as np
from scipy import ndimage

from aslam_common.grid import OCCUPIED


def clearance_m(grid, resolution):
    """Return the distance [m] from each cell centre to the nearest occupied cell centre.

    Occupied cells have clearance 0; a grid without occupied cells has infinite clearance.
    """
    grid = np.asarray(grid)
    not_occupied = grid != OCCUPIED
    if not_occupied.all():
        return np.full(grid.shape, np.inf, np.float32)
    return (ndimage.distance_transform_edt(not_occupied) * resolution).astype(np.float32)


def inflate(grid, resolution, radius_m, clearance=None):
    """Return the lethal mask: cells closer than radius_m to an occupied cell (or occupied).

    A robot of radius radius_m whose centre is on a non-lethal cell touches no occupied cell.
    Pass a precomputed ``clearance`` (from clearance_m) to avoid recomputing the distance map.
    """
    if clearance is None:
        clearance = clearance_m(grid, resolution)
    return (clearance < radius_m) | (np.asarray(grid) == OCCUPIED)

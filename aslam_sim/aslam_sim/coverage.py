"""Former home of the coverage metric: now aslam_sim.metrics (this name forwards to it).

Kept so callers on other branches keep working until they import aslam_sim.metrics;
``robot_radius_m`` and ``free_thresh`` are accepted and ignored (reachable free space is no
longer inflated by the robot radius, and only -1 is unknown).
"""

from .metrics import Coverage, sample_grid
from .metrics import coverage as _coverage

__all__ = ['Coverage', 'coverage', 'sample_grid']


def coverage(world, grid_data, width, height, resolution, origin_xy, aoi=None, free_thresh=25,
             occupied_thresh=65, robot_radius_m=None, start_xy=None):
    """Return aslam_sim.metrics.coverage (the old signature, radius and free_thresh unused)."""
    del free_thresh, robot_radius_m
    return _coverage(world, grid_data, width, height, resolution, origin_xy, aoi=aoi,
                     start_xy=start_xy, occupied_thresh=occupied_thresh)

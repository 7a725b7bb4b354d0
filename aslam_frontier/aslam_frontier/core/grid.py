"""Grid values (0 free / 1 occupied / -1 unknown) and cell geometry, shared with the planner.

The conversion from OccupancyGrid values and the cell geometry live in aslam_planner's core so
that goal selection and planning threshold and place cells identically.
"""

from aslam_planner.core.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry, ternary_grid

__all__ = ['FREE', 'OCCUPIED', 'UNKNOWN', 'GridGeometry', 'ternary_grid']

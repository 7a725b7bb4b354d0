"""Check whether the rest of the followed path crosses a lethal cell of the latest map.

Also how far the robot is off the path it follows (distance_to_path): the base follows the
path in odom, blind to the slip drift that SLAM sees; and how far along it the robot is
(distance_along_path), the explorer's measure of progress on a path that detours.

A path planned on an older map may run next to a wall that was not mapped yet; once it is, the
remaining path is checked against the map inflated exactly as the planner inflates it (robot
radius + inflation margin, occupied cells only: unknown cells are not new evidence of a wall).
A wall mapped late may already hold the robot inside its inflation: the path ahead then still
counts as blocked where it leads nearer that wall than the robot is (three_rooms: a diagonal
wall seen at a grazing angle appeared with the robot 0.27 m from it, and the rest of the path
ran on to 0.25 m, into it).
No ROS here: the node passes plain arrays.
"""

import numpy as np

from aslam_common.grid import GridGeometry, ternary_grid
from aslam_planner.core.inflate import clearance_m

DEEPER_M = 0.01      # inside the inflation, a sample this much nearer a wall than the robot


def remaining_path(path_xy, robot_xy):
    """Return the path from the waypoint nearest the robot onward, as an (N, 2) float array."""
    path = np.asarray(path_xy, float).reshape(-1, 2)
    if len(path) == 0 or robot_xy is None:
        return path
    nearest = int(np.argmin(np.hypot(*(path - np.asarray(robot_xy, float)).T)))
    return path[nearest:]


def _nearest_on_segments(path, p):
    """Return (segment lengths, index of the segment nearest p, its parameter t, distance)."""
    a, b = path[:-1], path[1:]
    ab = b - a
    length = np.hypot(*ab.T)
    t = np.clip(((p - a) * ab).sum(axis=1) / np.where(length > 0, length * length, 1.0),
                0.0, 1.0)
    gaps = np.hypot(*(a + t[:, None] * ab - p).T)
    k = int(np.argmin(gaps))
    return length, k, float(t[k]), float(gaps[k])


def distance_to_path(path_xy, robot_xy):
    """Return the distance [m] from robot_xy to the polyline path_xy (N, 2); inf if empty."""
    path = np.asarray(path_xy, float).reshape(-1, 2)
    if len(path) == 0 or robot_xy is None:
        return float('inf')
    p = np.asarray(robot_xy, float)
    if len(path) == 1:
        return float(np.hypot(*(path[0] - p)))
    return _nearest_on_segments(path, p)[3]


def distance_along_path(path_xy, robot_xy):
    """Return how far along the polyline path_xy [m] the point nearest robot_xy lies.

    The arc length from the first waypoint to the robot's projection on the nearest segment;
    0 for an empty or one-point path.
    """
    path = np.asarray(path_xy, float).reshape(-1, 2)
    if len(path) < 2 or robot_xy is None:
        return 0.0
    length, k, t, _ = _nearest_on_segments(path, np.asarray(robot_xy, float))
    return float(length[:k].sum() + t * length[k])


def sample_polyline(path, step_m):
    """Return points along an (N, 2) polyline no farther apart than step_m (both ends kept)."""
    if len(path) < 2:
        return path
    pieces = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step_m)))
        t = np.arange(1, n + 1)[:, None] / n
        pieces.append(a + t * (b - a))
    return np.concatenate(pieces)


def _clearance_near(grid, resolution, cells, reach_m):
    """Return (clearance, (y0, x0)): clearance_m of the crop of grid around cells (in it).

    The crop holds every cell within reach_m of a cell, so each clearance there below
    reach_m is the whole grid's (its nearest occupied cell is in the crop: the same cell
    offset, the same float), and one at or above it is so in the whole grid too. The
    distance transform of a crop around the path instead of the whole map, every map.
    """
    m = int(np.ceil(reach_m / resolution)) + 1
    y0, x0 = np.maximum(cells.min(axis=0) - m, 0)
    y1, x1 = np.minimum(cells.max(axis=0) + m + 1, grid.shape)
    return clearance_m(grid[y0:y1, x0:x1], resolution), (int(y0), int(x0))


def first_blocked_point(path_xy, robot_xy, data, resolution, origin_xy, lethal_radius_m,
                        occupied_thresh=65, free_thresh=25, crop=True):
    """Return the first (x, y) of the remaining path on a lethal cell, or None when clear.

    ``data`` is an OccupancyGrid array (H, W) of -1 / 0..100. The remaining path (from the
    waypoint nearest the robot) is sampled every half cell. Samples outside the grid are not
    lethal. Lethal samples at the start of the remaining path (the robot is already in the
    inflation there: a new plan would start in it too) count only where they come nearer a
    wall than the robot is now; after the first clear sample every lethal one counts.
    crop: the distance map only around the path and the robot (_clearance_near; the same
    answer, False maps the whole grid).
    """
    path = remaining_path(path_xy, robot_xy)
    if len(path) == 0:
        return None
    grid = ternary_grid(data, occupied_thresh, free_thresh)
    geometry = GridGeometry(float(resolution), tuple(origin_xy), grid.shape)
    points = sample_polyline(path, 0.5 * geometry.resolution)
    cells = geometry.world_to_cell(points)
    inside = geometry.contains(cells)
    robot_cell = None
    if robot_xy is not None:
        robot_cell = geometry.world_to_cell(np.asarray(robot_xy, float).reshape(1, 2))
        if not geometry.contains(robot_cell)[0]:
            robot_cell = None
    used = np.concatenate([cells[inside]] + ([robot_cell] if robot_cell is not None else []))
    corner = np.zeros(2, np.int64)
    if crop and len(used):
        # clearances are compared with lethal_radius_m and (inside it) with the robot's
        # less DEEPER_M: exact below lethal_radius_m + DEEPER_M is enough
        clearance, corner = _clearance_near(grid, geometry.resolution, used,
                                            lethal_radius_m + DEEPER_M)
    else:
        clearance = clearance_m(grid, geometry.resolution)
    near = np.full(len(points), np.inf, np.float32)       # clearance of each sample [m]
    near[inside] = clearance[cells[inside, 0] - corner[0], cells[inside, 1] - corner[1]]
    hit = (near < lethal_radius_m) | (near <= 0.0)       # or on an occupied cell
    clear = np.flatnonzero(~hit)
    start = clear[0] if len(clear) else len(points)       # the robot's own inflated run
    robot_near = np.inf
    if robot_cell is not None:
        robot_near = float(clearance[robot_cell[0, 0] - corner[0],
                                     robot_cell[0, 1] - corner[1]])
    deeper = np.flatnonzero(hit[:start] & (near[:start] < robot_near - DEEPER_M))
    if len(deeper):
        return tuple(float(v) for v in points[deeper[0]])
    if len(clear) == 0:
        return None                     # the whole remaining path is where the robot is
    ahead = np.flatnonzero(hit[start:])
    if len(ahead) == 0:
        return None
    x, y = points[start + ahead[0]]
    return float(x), float(y)

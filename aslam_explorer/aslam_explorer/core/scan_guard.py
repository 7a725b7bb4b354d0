"""Check each live scan against the corridor of the path just ahead (no ROS).

The blocked-path check (blocked.py) sees only what SLAM put in the last /map, at the map
period and only after a keyframe: a person walking onto the path shows up there late, or
not at all. This check runs on every scan instead. The scan's returns are put in the map
frame from the robot's latest pose; a return counts when it lies in the corridor of the path
just ahead (within ``half_width_m`` of the remaining path, up to ``lookahead_m`` along it from
the robot, the robot's own position included as the corridor's start; its far end is round),
is not behind the robot, and is not explained by the map: no occupied /map cell within
``explained_m`` (a wall the planner already keeps the path off), unless the cell obstructed
the path lately (RecentObstacles: a person standing still gets mapped, yet is a person).
``min_returns`` such returns make an obstruction. Every path is also checked against the
last scan before it goes to the base (the wiring), so none is sent into a person.

No ROS here: the node and the batch runner pass plain arrays; watch.scan_commands feeds the
answer to the Explorer core (on_path_obstructed / on_path_clear).
"""

from dataclasses import dataclass
import math

import numpy as np

from aslam_explorer.core.blocked import distance_along_path

OCCUPIED = 65         # /map values at or above this are occupied (as the planner reads them)
FREE = 25             # /map values in [0, FREE) are free
MARK_RANGE_M = 3.0    # returns this close to the robot are watched for things that move
HEADING_M = 0.3       # the path's heading at the robot: the chord over this much of it


@dataclass(frozen=True)
class Obstruction:
    """What the scan found in the corridor: the return nearest along the path, and count."""

    where_xy: tuple        # the return first along the path (map frame)
    ahead_m: float         # its distance along the corridor from the robot
    returns: int           # returns in the corridor, not explained by the map


def scan_points(ranges, angles, pose, mount=(0.0, 0.0, 0.0), range_min_m=0.0):
    """Return the finite returns of a scan as (N, 2) map-frame points.

    pose: the robot (x, y, yaw) in the map frame; mount: the laser (x, y, yaw) on the robot.
    Non-finite ranges (no return) and ranges below range_min_m are dropped.
    """
    r = np.asarray(ranges, float).ravel()
    a = np.asarray(angles, float).ravel()
    keep = np.isfinite(r) & (r > max(range_min_m, 0.0))
    r, a = r[keep], a[keep]
    x, y, yaw = pose
    mx, my, myaw = mount
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = x + c * mx - s * my, y + s * mx + c * my
    b = a + yaw + myaw
    return np.column_stack([lx + r * np.cos(b), ly + r * np.sin(b)])


def corridor_path(path_xy, robot_xy, lookahead_m):
    """Return (line, direction): the corridor's centre line and the path's heading there.

    The line starts at the robot (which may be off the path by tracking error), goes to the
    nearest point of the path and follows the path for lookahead_m of arc length from there
    (less where the path ends): (N, 2) float, N >= 1. direction is the unit vector from that
    nearest point to the point HEADING_M further along (None for a path with no length).
    """
    robot = np.asarray(robot_xy, float).reshape(2)
    path = np.asarray(path_xy, float).reshape(-1, 2)
    if len(path) == 0:
        return robot.reshape(1, 2), None
    if len(path) == 1:
        return np.vstack([robot, path[0]]), None
    along = distance_along_path(path, robot)
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    end = along + max(lookahead_m, 0.0)

    def at(d):
        k = int(np.clip(np.searchsorted(cum, d, side='right') - 1, 0, len(seg) - 1))
        t = 0.0 if seg[k] == 0 else min(max((d - cum[k]) / seg[k], 0.0), 1.0)
        return path[k] + t * (path[k + 1] - path[k]), k
    here = at(along)[0]
    inner = path[(cum > along) & (cum < end)]
    line = np.concatenate([robot.reshape(1, 2), here.reshape(1, 2), inner.reshape(-1, 2),
                           at(min(end, cum[-1]))[0].reshape(1, 2)])
    keep = np.concatenate([[True], np.hypot(*np.diff(line, axis=0).T) > 1e-9])
    # the heading of the next HEADING_M of path (a chord: the planner's first step from the
    # start cell may point anywhere, a few centimetres long)
    chord = at(min(along + HEADING_M, cum[-1]))[0] - here
    norm = float(np.hypot(*chord))
    direction = chord / norm if norm > 1e-6 else None
    return line[keep], direction


def in_corridor(points, line, half_width_m, direction=None):
    """Return (mask, along) of points within half_width_m of the polyline line, not behind.

    along is each point's arc length to its projection on line (inf where outside). A point
    near the line's start (along <= half_width_m) and behind the robot (line[0]) with respect
    to direction, the path's heading, is outside: the robot moves away from it.
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    n = len(pts)
    if n == 0:
        return np.zeros(0, bool), np.zeros(0)
    if len(line) == 1:
        d = np.hypot(*(pts - line[0]).T)
        return d <= half_width_m, np.where(d <= half_width_m, 0.0, np.inf)
    a, b = line[:-1], line[1:]
    ab = b - a
    length2 = (ab * ab).sum(axis=1)
    rel = pts[:, None, :] - a[None, :, :]                                  # (N, M, 2)
    t = np.clip((rel * ab[None]).sum(axis=2) / np.where(length2 > 0, length2, 1.0)[None],
                0.0, 1.0)
    gap = np.hypot(*(rel - t[..., None] * ab[None]).transpose(2, 0, 1))      # (N, M)
    k = np.argmin(gap, axis=1)
    rows = np.arange(n)
    cum = np.concatenate([[0.0], np.cumsum(np.sqrt(length2))])
    along = cum[k] + t[rows, k] * np.sqrt(length2[k])
    inside = gap[rows, k] <= half_width_m
    if direction is not None:
        behind = ((pts - line[0]) @ np.asarray(direction, float)) < 0.0
        inside &= ~(behind & (along <= half_width_m))
    return inside, np.where(inside, along, np.inf)


def explained_by_map(points, data, resolution, origin_xy, near_m, occupied=OCCUPIED):
    """Return a mask of the points with an occupied /map cell within near_m (a mapped wall).

    data: OccupancyGrid values (H, W), row 0 = lowest y. The test is on the cells within k
    cells of the point's cell in x and in y (a square, clipped to the grid), k the largest
    whole number with (k - 1) cells <= near_m: cell centres at most near_m + half a cell
    diagonal from the point. A point off the grid is explained only by cells on it.

    Counted with a summed-area table over the points' bounding box, not cell by cell
    (test_scan_guard checks it gives the cell-by-cell loop's masks).
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    out = np.zeros(len(pts), bool)
    if data is None or len(pts) == 0:
        return out
    grid = np.asarray(data)
    h, w = grid.shape
    res = float(resolution)
    col = np.floor((pts[:, 0] - origin_xy[0]) / res).astype(np.int64)
    row = np.floor((pts[:, 1] - origin_xy[1]) / res).astype(np.int64)
    k = square_reach(near_m, res)
    r0, r1 = max(int(row.min()) - k, 0), min(int(row.max()) + k, h - 1)
    c0, c1 = max(int(col.min()) - k, 0), min(int(col.max()) + k, w - 1)
    if r0 > r1 or c0 > c1:
        return out
    table = np.zeros((r1 - r0 + 2, c1 - c0 + 2), np.int32)
    table[1:, 1:] = (grid[r0:r1 + 1, c0:c1 + 1] >= occupied).cumsum(0).cumsum(1)
    lo_r = np.clip(row - k - r0, 0, r1 - r0 + 1)
    hi_r = np.clip(row + k - r0 + 1, 0, r1 - r0 + 1)
    lo_c = np.clip(col - k - c0, 0, c1 - c0 + 1)
    hi_c = np.clip(col + k - c0 + 1, 0, c1 - c0 + 1)
    count = table[hi_r, hi_c] - table[lo_r, hi_c] - table[hi_r, lo_c] + table[lo_r, lo_c]
    return count > 0


def square_reach(near_m, resolution):
    """Return k, the half side in cells of the square explained_by_map looks in."""
    m = int(math.ceil(max(near_m, 0.0) / resolution))
    return max([j for j in range(m + 1) if j == 0 or (j - 1) * resolution <= near_m])


class RecentObstacles:
    """Cells where something that moves was seen lately: the /map explains no return there.

    A person who stops by the robot, or walks beside it, is mapped by SLAM within seconds
    (keyframes); the map would then "explain" the person as a wall and the robot would drive
    on into them. A return on a cell the /map holds as free, with no occupied cell near, is
    something that moved in (a wall seen for the first time lies on unknown cells, not free
    ones); so is one that obstructed the path while the map did not hold it. Cells of cell_m
    (map frame) are remembered for keep_s after they were last seen so, and never longer
    than MAX_AGE × keep_s after the first time: a static thing the map holds a little off
    (a thin wall, SLAM drift) cannot hold the robot for good. A return in one of them or in
    a neighbour is not explained by the map.
    """

    MAX_AGE = 3.0

    def __init__(self, cell_m=0.05, keep_s=10.0):
        self.cell_m, self.keep_s = float(cell_m), float(keep_s)
        self.cells = {}                   # (ix, iy) -> (first seen, last seen) so

    def _keys(self, points):
        return np.floor(np.asarray(points, float).reshape(-1, 2) / self.cell_m).astype(np.int64)

    def add(self, points, now):
        """Remember the cells of points (N, 2) as obstructing at now; forget stale ones."""
        for ix, iy in self._keys(points).tolist():
            first = self.cells.get((ix, iy), (now, now))[0]
            self.cells[(ix, iy)] = (first, now)
        stale = [k for k, v in self.cells.items() if not self._live(v, now)]
        for k in stale:
            del self.cells[k]

    def _live(self, times, now):
        first, last = times
        return now - last <= self.keep_s and now - first <= self.MAX_AGE * self.keep_s

    def contains(self, points, now):
        """Return a mask of points in (or next to) a cell remembered within keep_s of now."""
        keys = self._keys(points)
        out = np.zeros(len(keys), bool)
        live = [k for k, v in self.cells.items() if self._live(v, now)]
        if not live or not len(keys):
            return out
        live = np.asarray(live, np.int64)
        lo = keys.min(axis=0) - 1                # cells packed as one integer per cell
        span = keys.max(axis=0) - lo + 2
        near = np.all((live >= lo) & (live < lo + span), axis=1)
        packed = np.sort((live[near, 0] - lo[0]) * span[1] + (live[near, 1] - lo[1]))
        if not len(packed):
            return out
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                q = (keys[:, 0] + dx - lo[0]) * span[1] + (keys[:, 1] + dy - lo[1])
                i = np.minimum(np.searchsorted(packed, q), len(packed) - 1)
                out |= packed[i] == q
        return out

    def clear(self):
        self.cells.clear()


def on_free_cells(points, data, resolution, origin_xy):
    """Return a mask of the points on a cell the /map (H, W) holds as free (not unknown)."""
    pts = np.asarray(points, float).reshape(-1, 2)
    grid = np.asarray(data)
    col = np.floor((pts[:, 0] - origin_xy[0]) / resolution).astype(np.int64)
    row = np.floor((pts[:, 1] - origin_xy[1]) / resolution).astype(np.int64)
    ok = (row >= 0) & (row < grid.shape[0]) & (col >= 0) & (col < grid.shape[1])
    out = np.zeros(len(pts), bool)
    values = grid[row[ok], col[ok]]
    out[ok] = (values >= 0) & (values < FREE)
    return out


def find_obstruction(path_xy, robot_xy, points, half_width_m, lookahead_m, grid=None,
                     explained_m=0.1, min_returns=3, recent=None, now=0.0, near_m=0.0):
    """Return the Obstruction in the corridor of the path just ahead, or None when clear.

    points: (N, 2) scan returns in the map frame (scan_points); grid: the latest /map as
    (data, resolution, origin_xy) or None (then no return is explained by it); recent: a
    RecentObstacles whose cells the map does not explain, updated with this scan (returns
    within MARK_RANGE_M on free cells far from walls, and the obstruction's returns); near_m:
    returns this close to the robot and ahead of it count too, off the path as well, when
    they are of something that moved in (in recent): someone walking at the robot from the
    side reaches it before it can stop from anywhere nearer.
    """
    if path_xy is None or robot_xy is None:
        return None
    pts = np.asarray(points, float).reshape(-1, 2)
    robot = np.asarray(robot_xy, float)
    reach = max(lookahead_m + half_width_m, near_m) + 1e-6
    # The map tests run only on the returns they can change something for (each test is
    # per return): the free-cell ones (memory of things that moved in) and those in the
    # corridor. Most scans have neither, and the map test was most of the guard's cost.
    if len(pts) and grid is not None:
        pts = pts[np.hypot(*(pts - robot).T) <= max(reach, MARK_RANGE_M)]
        if recent is not None:
            # moved in: on a free cell with no wall within twice explained_m (a wall the
            # map holds a cell or two off is no one walking in)
            moved = pts[on_free_cells(pts, *grid)]
            recent.add(moved[~explained_by_map(moved, grid[0], grid[1], grid[2],
                                               2.0 * explained_m)], now)
    near = np.hypot(*(pts - robot).T) <= reach if len(pts) else np.zeros(0, bool)
    pts = pts[near]
    if len(pts) < min_returns:
        return None
    line, direction = corridor_path(path_xy, robot, lookahead_m)
    inside, along = in_corridor(pts, line, half_width_m, direction)
    if near_m > 0.0 and direction is not None and recent is not None and grid is not None:
        near = np.hypot(*(pts - line[0]).T)
        bubble = (near <= near_m) & ((pts - line[0]) @ direction >= 0.0) & ~inside
        bubble[bubble] = recent.contains(pts[bubble], now)
        along = np.where(bubble, near, along)
        inside |= bubble
    if inside.sum() < min_returns:
        return None
    mapped = np.zeros(len(pts), bool)                 # by the map alone
    if grid is not None:
        mapped[inside] = explained_by_map(pts[inside], grid[0], grid[1], grid[2], explained_m)
        explained = mapped.copy()                     # taking recent in
        if recent is not None:
            explained[inside] = mapped[inside] & ~recent.contains(pts[inside], now)
        inside &= ~explained
    count = int(inside.sum())
    if count < max(min_returns, 1):
        return None
    if recent is not None:
        # what the map alone does not hold; returns it holds are not refreshed, so a wall
        # mapped late (or where someone stood) is forgotten after keep_s
        recent.add(pts[inside & ~mapped], now)
    first = int(np.argmin(np.where(inside, along, np.inf)))
    return Obstruction((float(pts[first, 0]), float(pts[first, 1])), float(along[first]),
                       count)

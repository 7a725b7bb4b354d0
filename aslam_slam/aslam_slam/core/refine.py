"""Point-to-line refinement of a registered scan against the local map points.

KISS-ICP is point-to-point: in a corridor the new scan's wall points that reach past the
end of the map are drawn back to the map's last points, so every scan is pulled back a
little (the reported 30 m → 9–12 m). Residuals measured along the scan's own surface
normals do not pull along a wall, so a few Gauss–Newton steps of point-to-line ICP from
the KISS-ICP pose remove that bias while keeping what the walls and features constrain.
"""

from dataclasses import dataclass
import math

from kiss_icp.pybind import kiss_icp_pybind as kiss
import numba
import numpy as np
from scipy.spatial import cKDTree

from aslam_common import se2
from aslam_slam.core.scan_points import to_xyz


@dataclass(frozen=True)
class Refinement:
    pose: tuple
    information: np.ndarray    # 3 × 3 (x, y, yaw), body frame, of the final correspondences
    inlier_fraction: float
    iterations: int


# sliding-midpoint splits without node shrinking build the tree ~40 % faster than scipy's
# default (median splits, compact nodes); a query still returns the nearest point (only an
# exact tie of two distances could name another), so the refinement is the same
TREE_OPTIONS = {'balanced_tree': False, 'compact_nodes': False}


class MapIndexReference:
    """A k-d tree over map points, thinned to one point per cell (the reference of MapIndex).

    KISS-ICP's voxel down-sampling keeps the first point of each cell; scipy's k-d tree
    answers the nearest-point queries.
    """

    def __init__(self, points_xy, cell_m=0.05):
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        if len(pts):
            thin = kiss._voxel_down_sample(kiss._Vector3dVector(to_xyz(pts)), cell_m)
            pts = np.asarray(thin)[:, :2]
        self.points = pts
        self.tree = cKDTree(pts, **TREE_OPTIONS) if len(pts) else None

    def __len__(self):
        return len(self.points)

    def query(self, world, max_distance_m):
        """Return (distance, index) of each point's nearest map point closer than the bound.

        Beyond it: distance inf and index len(self), as cKDTree.query gives.
        """
        return self.tree.query(world, distance_upper_bound=max_distance_m)


class MapIndex:
    """Map points thinned to one per cell, with a bucket grid for nearest-point queries.

    The same points as MapIndexReference (the first of each cell, in the order given) and
    the same nearest point for every query (exact distances; only an exact tie of two could
    name another), built and queried by compiled kernels: on MIT CSAIL the reference's k-d
    tree build was the largest part of the refinement. The grid is built per query bound
    (buckets of that side: the nearest point within it lies in the 3 × 3 buckets around).
    """

    def __init__(self, points_xy, cell_m=0.05):
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        self.points = _thin_first_per_cell(np.ascontiguousarray(pts), float(cell_m)) \
            if len(pts) else pts
        self._grids = {}

    def __len__(self):
        return len(self.points)

    def query(self, world, max_distance_m):
        """Return (distance, index) of each point's nearest map point closer than the bound.

        Beyond it: distance inf and index len(self), as cKDTree.query gives.
        """
        bound = float(max_distance_m)
        world = np.ascontiguousarray(world, dtype=float).reshape(-1, 2)
        if len(self.points) == 0:
            return np.full(len(world), np.inf), np.zeros(len(world), np.int64)
        return _nearest_within(self.points, *self.grid(bound), world, bound)

    def grid(self, bound):
        """Return the bucket grid for queries closer than bound (built once per bound)."""
        grid = self._grids.get(bound)
        if grid is None:
            # a hair wider than the bound: a point within it is never two buckets away
            grid = self._grids[bound] = _bucket_grid(self.points, bound * (1.0 + 1e-9))
        return grid


@numba.njit(cache=True)
def _thin_first_per_cell(pts, cell_m):
    """Return the first point (in input order) of every cell_m cell, sorted by cell.

    The points KISS-ICP's voxel down-sampling keeps (cells floor(x / cell_m), floor(y /
    cell_m)); only their order differs.
    """
    n = pts.shape[0]
    ix = np.empty(n, np.int64)
    iy = np.empty(n, np.int64)
    for k in range(n):
        ix[k] = np.int64(np.floor(pts[k, 0] / cell_m))
        iy[k] = np.int64(np.floor(pts[k, 1] / cell_m))
    x0, y0 = ix.min(), iy.min()
    ny = iy.max() - y0 + 1
    key = (ix - x0) * ny + (iy - y0)
    order = np.argsort(key, kind='mergesort')          # stable: the first of a cell leads
    out = np.empty((n, 2))
    m = 0
    last = -1
    for k in range(n):
        j = order[k]
        if key[j] != last:
            last = key[j]
            out[m, 0] = pts[j, 0]
            out[m, 1] = pts[j, 1]
            m += 1
    return out[:m].copy()


@numba.njit(cache=True)
def _bucket_grid(pts, side):
    """Return (x0, y0, nx, ny, side, start, members): points in side × side buckets.

    Bucket b = by · nx + bx holds members[start[b]:start[b + 1]] (indices into pts).
    """
    n = pts.shape[0]
    x0 = pts[:, 0].min()
    y0 = pts[:, 1].min()
    bx = np.empty(n, np.int64)
    by = np.empty(n, np.int64)
    for k in range(n):
        bx[k] = np.int64((pts[k, 0] - x0) / side)
        by[k] = np.int64((pts[k, 1] - y0) / side)
    nx = bx.max() + 1
    ny = by.max() + 1
    count = np.zeros(nx * ny + 1, np.int64)
    for k in range(n):
        count[by[k] * nx + bx[k] + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    members = np.empty(n, np.int64)
    for k in range(n):
        b = by[k] * nx + bx[k]
        members[fill[b]] = k
        fill[b] += 1
    return x0, y0, nx, ny, side, start, members


@numba.njit(cache=True)
def _nearest_within(pts, x0, y0, nx, ny, side, start, members, query, bound):
    """Return (distance, index) of each query's nearest point closer than bound.

    Misses: inf and len(pts). Ties of equal distance go to the lower index.
    """
    m = query.shape[0]
    dist = np.full(m, np.inf)
    idx = np.full(m, pts.shape[0], np.int64)
    bound2 = bound * bound
    for q in range(m):
        qx, qy = query[q, 0], query[q, 1]
        fx = (qx - x0) / side
        fy = (qy - y0) / side
        if not (fx > -2.0 and fy > -2.0 and fx < nx + 1.0 and fy < ny + 1.0):
            continue                                    # (also NaN): no bucket in reach
        cx = int(np.floor(fx))
        cy = int(np.floor(fy))
        best = np.inf
        bi = pts.shape[0]
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                b = gy * nx + gx
                for t in range(start[b], start[b + 1]):
                    k = members[t]
                    dx = pts[k, 0] - qx
                    dy = pts[k, 1] - qy
                    d2 = dx * dx + dy * dy
                    if d2 < best or (d2 == best and k < bi):
                        best = d2
                        bi = k
        if best < bound2:
            dist[q] = np.sqrt(best)
            idx[q] = bi
    return dist, idx


def point_to_line(index, points_xy, normals_xy, pose, iterations=6, max_distance_m=0.3,
                  kernel_m=0.05, sigma_m=0.05, damping=0.01):
    """Refine pose (map frame) so body-frame points lie on the map along their normals.

    The scans refined here are the weakly constrained ones, so the normal equations are
    damped (Levenberg–Marquardt, ``damping`` × correspondences on the diagonal): along a
    direction nothing constrains, the step stays ~0 instead of following the noise.
    index: a MapIndex (a MapIndexReference gives the same result).
    """
    if len(index) == 0 or len(points_xy) < 10:
        return Refinement(tuple(pose), np.zeros((3, 3)), 0.0, 0)
    q = np.asarray(points_xy, dtype=float)
    nb = np.asarray(normals_xy, dtype=float)
    x, y, th = pose
    done = 0
    info = np.zeros((3, 3))
    inliers = 0.0
    for it in range(1, iterations + 1):
        done = it
        c, s = math.cos(th), math.sin(th)
        world = q @ np.array([[c, s], [-s, c]]) + (x, y)
        dist, idx = index.query(world, max_distance_m)
        ok = np.isfinite(dist)
        inliers = float(ok.mean())
        if ok.sum() < 10:
            break
        target = index.points[idx[ok]]
        nw = nb[ok] @ np.array([[c, s], [-s, c]])                 # normals in the map frame
        r = np.einsum('ij,ij->i', world[ok] - target, nw)
        # d(world)/dθ = R' q = perp(world − t)
        arm = world[ok] - (x, y)
        jac = np.column_stack((nw[:, 0], nw[:, 1], -arm[:, 1] * nw[:, 0] + arm[:, 0] * nw[:, 1]))
        w = 1.0 / (1.0 + (r / kernel_m) ** 2)                     # Cauchy
        h = jac.T @ (jac * w[:, None])
        g = jac.T @ (w * r)
        try:
            step = -np.linalg.solve(h + damping * w.sum() * np.eye(3), g)
        except np.linalg.LinAlgError:
            break
        x, y, th = x + step[0], y + step[1], float(se2.wrap_angle(th + step[2]))
        info = h
        if abs(step[0]) + abs(step[1]) < 1e-4 and abs(step[2]) < 1e-5:
            break
    # Express the information in the body frame (translation rotated by −θ).
    c, s = math.cos(th), math.sin(th)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    body = rot.T @ info @ rot / (sigma_m * sigma_m)
    return Refinement((x, y, th), body, inliers, done)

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


class MapIndex:
    """A k-d tree over map points, thinned to one point per cell for speed."""

    def __init__(self, points_xy, cell_m=0.05):
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        if len(pts):
            thin = kiss._voxel_down_sample(kiss._Vector3dVector(to_xyz(pts)), cell_m)
            pts = np.asarray(thin)[:, :2]
        self.points = pts
        self.tree = cKDTree(pts, **TREE_OPTIONS) if len(pts) else None

    def __len__(self):
        return len(self.points)


def point_to_line(index, points_xy, normals_xy, pose, iterations=6, max_distance_m=0.3,
                  kernel_m=0.05, sigma_m=0.05, damping=0.01):
    """Refine pose (map frame) so body-frame points lie on the map along their normals.

    The scans refined here are the weakly constrained ones, so the normal equations are
    damped (Levenberg–Marquardt, ``damping`` × correspondences on the diagonal): along a
    direction nothing constrains, the step stays ~0 instead of following the noise.
    """
    if index.tree is None or len(points_xy) < 10:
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
        dist, idx = index.tree.query(world, distance_upper_bound=max_distance_m)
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

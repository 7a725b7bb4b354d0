"""Which directions does a scan constrain? Point-to-line information of a 2D scan.

Each scan point with a well-defined wall direction constrains the pose along its normal:
the 3 × 3 information is ``H = Σ J Jᵀ`` with ``J = [n_x, n_y, q × n]`` (q the point in the
base frame). A long featureless corridor gives normals all across it, so the translational
part of H (θ marginalised out) is nearly singular along the corridor: scan matching cannot
see that motion, and the odometry prior must carry it.
"""

from dataclasses import dataclass

import numpy as np


def scan_normals(points_xy, half_window=3, max_span_m=0.6, max_flatness=0.15):
    """Estimate unit normals of an ordered scan by PCA over ±half_window neighbours.

    Returns (indices, normals): only points whose window is short (no depth jump: span ≤
    max_span_m) and line-like (small/large covariance eigenvalue ≤ max_flatness).
    """
    p = np.asarray(points_xy, dtype=float)
    k = int(half_window)
    n = len(p)
    if n < 2 * k + 1:
        return np.zeros(0, np.int64), np.zeros((0, 2))
    w = 2 * k + 1
    zero = np.zeros((1,))

    def window_sum(v):
        c = np.concatenate((zero, np.cumsum(v)))
        return c[w:] - c[:-w]

    x, y = p[:, 0], p[:, 1]
    sx, sy = window_sum(x) / w, window_sum(y) / w
    sxx = window_sum(x * x) / w - sx * sx
    syy = window_sum(y * y) / w - sy * sy
    sxy = window_sum(x * y) / w - sx * sy
    centre = np.arange(k, n - k)
    span = np.hypot(*(p[2 * k:] - p[:n - 2 * k]).T)
    half_tr = 0.5 * (sxx + syy)
    root = np.sqrt(np.maximum(0.25 * (sxx - syy) ** 2 + sxy * sxy, 0.0))
    big, small = half_tr + root, half_tr - root
    ok = (span <= max_span_m) & (big > 1e-12) & (small <= max_flatness * np.maximum(big, 1e-12))
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)          # direction of the wall
    normals = np.column_stack((-np.sin(theta), np.cos(theta)))
    return centre[ok], normals[ok]


def point_to_line_information(points_xy, normals_xy, sigma_m=0.05):
    """Return the 3 × 3 information (x, y, yaw) of point-to-line residuals in the base frame."""
    q = np.asarray(points_xy, dtype=float)
    nrm = np.asarray(normals_xy, dtype=float)
    if len(q) == 0:
        return np.zeros((3, 3))
    jac = np.column_stack((nrm[:, 0], nrm[:, 1], q[:, 0] * nrm[:, 1] - q[:, 1] * nrm[:, 0]))
    return jac.T @ jac / (sigma_m * sigma_m)


@dataclass(frozen=True)
class Constraint:
    """How well a scan fixes translation: weakest direction and its strength ratio."""

    information: np.ndarray     # 3 × 3 (x, y, yaw), base frame
    ratio: float                # λ_min / λ_max of the translational information (0..1)
    weak_direction: np.ndarray  # unit (2,) base-frame direction of λ_min


def translation_constraint(information):
    """Marginalise yaw out of H and return the translational constraint's weakest direction."""
    h = np.asarray(information, dtype=float)
    if h[2, 2] > 1e-9:
        s = h[:2, :2] - np.outer(h[:2, 2], h[2, :2]) / h[2, 2]
    else:
        s = h[:2, :2]
    vals, vecs = np.linalg.eigh(s)
    ratio = float(vals[0] / vals[1]) if vals[1] > 1e-9 else 0.0
    return Constraint(information=h, ratio=max(ratio, 0.0), weak_direction=vecs[:, 0])


def scan_constraint(points_xy, sigma_m=0.05, half_window=3):
    """Return the Constraint of an ordered scan (points in beam order, base frame)."""
    idx, normals = scan_normals(points_xy, half_window=half_window)
    h = point_to_line_information(np.asarray(points_xy)[idx], normals, sigma_m)
    return translation_constraint(h)

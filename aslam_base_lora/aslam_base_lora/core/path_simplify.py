"""Thin a planner path before it goes over the radio (fewer waypoints = fewer PATH chunks).

Douglas-Peucker keeps every point the polyline deviates from by more than ``tolerance_m``;
an A* path on a 5 cm grid shrinks to its corners, while the path the base follows stays
within the tolerance of the planned one.
"""

import numpy as np


def _point_segment_distance(points, a, b):
    ab = b - a
    denom = float(np.dot(ab, ab))
    if denom <= 0.0:
        return np.hypot(*(points - a).T)
    t = np.clip((points - a) @ ab / denom, 0.0, 1.0)
    return np.hypot(*(points - (a + t[:, None] * ab)).T)


def simplify_path(points_xy, tolerance_m):
    """Return the path (N, 2) without points within tolerance_m of the simplified polyline.

    Consecutive duplicates are dropped first; the first and last points are always kept.
    ``tolerance_m <= 0`` only drops duplicates.
    """
    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    if len(pts) > 1:
        keep = np.ones(len(pts), bool)
        keep[1:] = np.any(np.abs(np.diff(pts, axis=0)) > 1e-9, axis=1)
        pts = pts[keep]
    if tolerance_m <= 0.0 or len(pts) <= 2:
        return pts
    keep = np.zeros(len(pts), bool)
    keep[[0, -1]] = True
    stack = [(0, len(pts) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        d = _point_segment_distance(pts[i + 1:j], pts[i], pts[j])
        k = int(np.argmax(d))
        if d[k] > tolerance_m:
            k += i + 1
            keep[k] = True
            stack += [(i, k), (k, j)]
    return pts[keep]

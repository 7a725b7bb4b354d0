"""Synthetic walls for the SLAM tests: box outlines, segments sampled every 5 cm, a room scan."""

import math

import numpy as np


def box(x0, y0, x1, y1):
    """Return the four sides of the axis-aligned box (x0, y0)-(x1, y1) as segments."""
    return [((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)),
            ((x0, y1), (x0, y0))]


def sample(segments, step_m=0.05):
    """Return (N, 2) points along each segment, no farther apart than step_m, ends kept."""
    pts = []
    for a, b in segments:
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(2, int(np.hypot(*(b - a)) / step_m))
        pts.append(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a))
    return np.concatenate(pts)


def room_scan(pose, n=360):
    """Ray-cast a 10 m × 6 m room with a round pillar from pose; return (ranges, angles)."""
    x, y, yaw = pose
    a = -math.pi + np.arange(n) * 2 * math.pi / n
    dx, dy = np.cos(a + yaw), np.sin(a + yaw)
    with np.errstate(divide='ignore'):
        tx = np.where(dx > 0, (5.013 - x) / dx, (-5.013 - x) / dx)
        ty = np.where(dy > 0, (3.021 - y) / dy, (-3.021 - y) / dy)
    r = np.minimum(np.abs(tx), np.abs(ty))
    ox, oy = x - 1.0, y - 1.5
    b = ox * dx + oy * dy
    disc = b * b - (ox * ox + oy * oy - 0.09)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc > 0) & (t > 0) & (t < r), t, r).astype(np.float32), a

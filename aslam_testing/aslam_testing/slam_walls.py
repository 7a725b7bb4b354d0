"""Synthetic wall points for the SLAM tests: box outlines and segments sampled every 5 cm."""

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

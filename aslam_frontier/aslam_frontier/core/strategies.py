"""Selectable goal-scoring strategies: the paper's weight and three baselines for comparison.

Every strategy scores each candidate (higher is better) over the same candidates and k-means
clusters, so a comparison isolates the scoring rule:

- ``paper``: w = C_k / sqrt(d) (weights.cluster_weights).
- ``nearest``: minus the path length to the candidate: the closest frontier cluster wins, at
  its closest cell.
- ``explore_lite``: m-explore's cost = potential_scale * d_k - gain_scale * size_k (metres; d_k
  the Euclidean distance to the cluster's closest cell, size_k = C_k * resolution); lowest
  cost wins, at the cluster cell nearest its centroid (explore_lite drives to the centroid).
- ``info_gain``: unknown cells within info_radius_m x exp(-info_lambda * path length).
"""

import numpy as np

from aslam_common.grid import UNKNOWN
from aslam_frontier.core.weights import cluster_weights

STRATEGIES = ('paper', 'nearest', 'explore_lite', 'info_gain')
NEEDS_PATHS = ('nearest', 'info_gain')
_CENTROID_TIE = 1e-6  # per metre: prefers the cell nearest the centroid within a cluster


def paper_scores(xy, labels, robot_xy):
    """Return the paper's weights (N,) (the area of interest is applied by the caller)."""
    return cluster_weights(xy, labels, robot_xy)


def nearest_scores(path_m):
    """Return -path length (N,): the nearest reachable candidate scores highest."""
    return -np.asarray(path_m, float)


def explore_lite_scores(xy, labels, centres, robot_xy, resolution, potential_scale=3.0,
                        gain_scale=1.0):
    """Return -(potential * d_k - gain * size_k) per candidate, ties broken toward centroids."""
    xy = np.asarray(xy, float)
    d = np.hypot(xy[:, 0] - robot_xy[0], xy[:, 1] - robot_xy[1])
    k = len(centres)
    min_d = np.full(k, np.inf)
    np.minimum.at(min_d, labels, d)
    size_m = np.bincount(labels, minlength=k) * resolution
    cost = potential_scale * min_d - gain_scale * size_m
    to_centre = np.hypot(*(xy - np.asarray(centres)[labels]).T)
    return -cost[labels] - _CENTROID_TIE * to_centre


def unknown_within(grid, cells, resolution, radius_m):
    """Return the count of unknown cells within radius_m of each cell (N, 2) (a disc sum)."""
    from scipy.signal import fftconvolve  # heavy import, only this baseline needs it

    r = max(0, int(round(radius_m / resolution)))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    disc = (yy * yy + xx * xx <= r * r).astype(np.float32)
    counts = fftconvolve((np.asarray(grid) == UNKNOWN).astype(np.float32), disc, mode='same')
    cells = np.asarray(cells)
    return np.rint(counts[cells[:, 0], cells[:, 1]])


def info_gain_scores(grid, cells, path_m, resolution, info_radius_m=3.0, info_lambda=0.2):
    """Return unknown-within-range x exp(-lambda * path length) per candidate."""
    gain = unknown_within(grid, cells, resolution, info_radius_m)
    return gain * np.exp(-info_lambda * np.asarray(path_m, float))

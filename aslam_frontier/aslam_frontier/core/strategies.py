"""Selectable goal-scoring strategies: the paper's weight, three baselines and ``aslam``.

Every strategy scores each candidate (higher is better) over the same candidates and k-means
clusters, so a comparison isolates the scoring rule:

- ``paper``: w = C_k / sqrt(d) (weights.cluster_weights).
- ``nearest``: minus the path length to the candidate: the closest frontier cluster wins, at
  its closest cell.
- ``explore_lite``: m-explore's cost = potential_scale * d_k - gain_scale * size_k (metres; d_k
  the Euclidean distance to the cluster's closest cell, size_k = C_k * resolution); lowest
  cost wins, at the cluster cell nearest its centroid (explore_lite drives to the centroid).
- ``info_gain``: unknown cells within info_radius_m x exp(-info_lambda * path length).
- ``aslam``: the paper's k-means clusters, each represented by its candidate with the best
  info_gain score; the tour_k clusters with the most unknown cells visible from that candidate
  (x exp(-info_lambda * path length)) form a look-ahead tour; every cluster scores
  1 / (length of the shortest open tour robot -> it -> all of those clusters), on path lengths
  (Dijkstra on the robot's free space), so the first cluster of the best tour wins.
"""

from itertools import permutations

import numpy as np

from aslam_common.grid import OCCUPIED, UNKNOWN
from aslam_frontier.core.weights import cluster_weights

STRATEGIES = ('paper', 'nearest', 'explore_lite', 'info_gain', 'aslam')
NEEDS_PATHS = ('nearest', 'info_gain', 'aslam')
MAX_TOUR_K = 5          # exhaustive tours: at most 5! orders per first cluster
MIN_TOUR_M = 0.1        # a tour shorter than this scores as this (robot on the frontier)
VISIBILITY_BEAMS = 180  # rays cast from a cluster's representative to count visible unknown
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


def visible_unknown(grid, cells, resolution, range_m, beams=VISIBILITY_BEAMS):
    """Return the count of unknown cells a range sensor at each cell (M, 2) would see (M,).

    Rays (``beams`` over 360 degrees, half-cell steps, up to range_m) pass free and unknown
    cells and stop at the first occupied cell or the map's edge: unknown space is taken as
    see-through, the optimistic guess about what is not mapped yet. Meant for a few cells (a
    cluster's representative each), not for every candidate.
    """
    grid = np.asarray(grid)
    cells = np.asarray(cells, float).reshape(-1, 2)
    out = np.zeros(len(cells))
    steps = max(1, int(np.ceil(2.0 * range_m / resolution)))
    if not len(cells) or range_m <= 0.0:
        return out
    angles = np.arange(beams) * (2.0 * np.pi / beams)
    t = np.arange(1, steps + 1) * 0.5                       # cells along each ray
    dy = np.sin(angles)[:, None] * t[None, :]
    dx = np.cos(angles)[:, None] * t[None, :]
    h, w = grid.shape
    for i, (cy, cx) in enumerate(cells):
        iy = np.rint(cy + dy).astype(np.int64)
        ix = np.rint(cx + dx).astype(np.int64)
        inside = (iy >= 0) & (iy < h) & (ix >= 0) & (ix < w)
        values = np.where(inside, grid[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)], OCCUPIED)
        seen = np.cumsum(values == OCCUPIED, axis=1) == 0   # before the first wall on the ray
        hit = seen & (values == UNKNOWN)
        out[i] = len(np.unique(iy[hit] * w + ix[hit]))
    return out


def tour_lengths(start_m, pair_m, tour):
    """Return (L (K,), order): the shortest open tour robot -> cluster j -> all of ``tour``.

    start_m (K,): path length robot -> cluster; pair_m (K, K): path lengths between clusters;
    tour: indices of the look-ahead clusters (at most MAX_TOUR_K, every order tried). For a
    cluster j in the tour, L_j visits the rest of the tour after j; for one outside it, all of
    the tour. order: the cluster indices of the best tour overall (its first one has min L).
    """
    start_m = np.asarray(start_m, float)
    pair_m = np.asarray(pair_m, float)
    tour = [int(j) for j in tour]
    if len(tour) > MAX_TOUR_K:
        raise ValueError(f'a tour of at most {MAX_TOUR_K} clusters, got {len(tour)}')
    lengths = np.full(len(start_m), np.inf)
    best_order, best = [], np.inf
    for j in range(len(start_m)):
        rest = [c for c in tour if c != j]
        tail, tail_order = (0.0, ()) if not rest else min(
            (sum(pair_m[a, b] for a, b in zip((j,) + p, p)), p) for p in permutations(rest))
        lengths[j] = start_m[j] + tail
        if lengths[j] < best:
            best, best_order = lengths[j], [j, *tail_order]
    return lengths, best_order


def aslam_scores(grid, cells, labels, path_m, resolution, allowed, distances_from,
                 info_radius_m=3.0, info_lambda=0.2, tour_k=MAX_TOUR_K):
    """Return (scores (N,), tour): clustered weights with path costs, information, look-ahead.

    cells (N, 2) (iy, ix) with k-means labels (N,); path_m (N,): path length robot ->
    candidate [m] (inf: unreachable); allowed (N,): candidates that may be chosen (in the area
    of interest, not blacklisted); distances_from(cell, cells) -> path lengths [m] from one
    candidate to others (one Dijkstra). Per cluster, the representative is its allowed
    candidate with the best unknown-within-info_radius_m x exp(-info_lambda * path); the
    cluster's information is the unknown visible from it (visible_unknown). The tour_k
    clusters with the highest information x exp(-info_lambda * path) form the look-ahead tour;
    a cluster scores 1 / L (tour_lengths, at least MIN_TOUR_M), its other candidates that times
    their info_gain score relative to the representative's; unreachable or disallowed ones 0.
    tour: the labels of the best tour, in order.
    """
    path_m = np.asarray(path_m, float)
    labels = np.asarray(labels)
    scores = np.zeros(len(path_m))
    gain = unknown_within(grid, cells, resolution, info_radius_m)
    local = gain * np.exp(-info_lambda * path_m)
    usable = np.asarray(allowed, bool) & np.isfinite(path_m) & (local > 0)
    reps = []
    for k in np.unique(labels[usable]):
        members = np.flatnonzero(usable & (labels == k))
        reps.append(int(members[np.argmax(local[members])]))
    if not reps:
        return scores, []
    reps = np.asarray(reps)
    seen = visible_unknown(grid, cells[reps], resolution, info_radius_m)
    value = np.maximum(seen, 1.0) * np.exp(-info_lambda * path_m[reps])
    tour = np.argsort(-value, kind='stable')[:max(1, min(tour_k, MAX_TOUR_K))]
    pair = np.stack([distances_from(cells[r], cells[reps]) for r in reps])
    pair = 0.5 * (pair + pair.T)                  # both Dijkstras measure the same path
    lengths, order = tour_lengths(path_m[reps], pair, tour)
    for j, r in enumerate(reps):
        if np.isfinite(lengths[j]):
            members = np.flatnonzero(usable & (labels == labels[r]))
            scores[members] = local[members] / local[r] / max(lengths[j], MIN_TOUR_M)
    return scores, [int(labels[reps[j]]) for j in order]

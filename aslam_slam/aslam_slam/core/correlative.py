"""Correlative scan matching (Olson 2009 style): exhaustive search over a pose window.

A likelihood field, exp(−d²/2σ²) of the distance d to the nearest reference point, scores
each candidate pose by the mean field value under the scan's points. The field is a
max-product "dilation" of the point image with a Gaussian, which is separable (two 1-D
passes) and exact, and here 4× faster than a Euclidean distance transform. Two levels make it
exact and fast: a coarse field holding the maximum of each k × k block of the fine field
bounds every fine translation inside the block, so blocks are refined best-first and the
search stops when no block's bound beats the best fine score (branch and bound).
Used where the prior is poor: scans without odometry and loop-closure candidates.
"""

from dataclasses import dataclass
from functools import lru_cache
import math
import threading

import numba
import numpy as np

from aslam_common import se2
from aslam_slam.core.block_search import (
    BlockQueue,
    bound_levels,
    gather_means,
    grow_box,
    nonzero_box,
)


@dataclass(frozen=True)
class MatchResult:
    """Best pose found (in the field's frame), its score (0..1) and the search effort."""

    pose: tuple
    score: float
    evaluated: int
    alternative: tuple = None    # best pose at least alternative_m from pose (if asked)
    alternative_score: float = 0.0


def gaussian_dilation(image, sigma_cells, truncate=3.0, support=None, binary=False):
    """Return max over cells c' of image[c'] · exp(−|c − c'|²/2σ²), truncated at truncate·σ.

    The Gaussian factorises over x and y, so the max-product runs as two 1-D passes; only
    cells within reach of a nonzero one can be nonzero, so the passes run on that crop (a
    field's margin is most of it: the global pass's 7.5 m at 0.1 m), the rest stays 0.
    support ((y0, y1), (x0, x1)) holds every nonzero cell if the caller knows it.
    binary: every cell is 0 or 1 (a hit image): the first pass then writes each cell's w of
    its nearest hit along y, without products (the same floats).
    """
    reach = int(math.ceil(truncate * sigma_cells))
    out = np.zeros(image.shape, np.float32)
    box = nonzero_box(image, reach, reach) if support is None \
        else grow_box(support, reach, reach, image.shape)
    if box is None:
        return out
    (y0, y1), (x0, x1) = box
    out[y0:y1, x0:x1] = _dilate(image[y0:y1, x0:x1], sigma_cells, reach, binary)
    return out


def _dilate(image, sigma_cells, reach, binary=False):
    """Two 1-D max-product passes of the truncated Gaussian (one w · src per shift ±d).

    Both passes run along axis 0 (whole rows at a time), the second on the transposed copy:
    with the binary first pass a field builds ~14 % faster on Intel's fields (single large
    crops vary either way). The same products and maxima: the same floats.
    """
    weights = _weights(sigma_cells, reach)
    if binary:
        first = _first_pass_binary(image, weights)
    else:
        src = image.astype(np.float32, copy=False)
        first = _pass_rows(src, src.copy(), weights)
    src = np.ascontiguousarray(first.T)
    return _pass_rows(src, src.copy(), weights).T


def _weights(sigma_cells, reach):
    """Return the float32 Gaussian weights w_d of shifts d = 1 … reach (as _dilate has them)."""
    return np.exp(-0.5 * (np.arange(1, reach + 1) / sigma_cells) ** 2).astype(np.float32)


_SCRATCH = threading.local()      # _hit_field's zeroed work arrays, kept between calls


def _scratch(size, name='hits'):
    """Return this thread's (float32, bool) zeroed work arrays ``name`` of at least size cells.

    Kept between calls: fresh arrays of a field's size cost a page fault per 4 KiB on
    first touch (~600 per MIT CSAIL field, more than the kernel's own work). 'hits' are
    left zeroed by their user (_hit_field); 'row' holds garbage.
    """
    buf = getattr(_SCRATCH, name, None)
    if buf is None or len(buf[0]) < size:
        buf = (np.zeros(size, np.float32), np.zeros(size, np.bool_))
        setattr(_SCRATCH, name, buf)
    return buf


class FieldArena:
    """Reusable zeroed arrays for fields built one after another, each valid until the next.

    A fresh field's arrays cost a page fault per 4 KiB on first touch: MIT CSAIL's coarse
    search builds a fine field, its block-max level and two bound levels of ~0.7 MB every
    scan. Handing the same memory out again costs a memset instead (the field and match
    together ~1.4 ms less per scan, the same floats). Only for a field dropped before the
    next is built on the arena (Slam's per-scan coarse search), not for kept ones.
    """

    def __init__(self):
        self._buffers = {}

    def zeros(self, shape, slot):
        """Return a zeroed float32 array of shape, the memory of slot's previous one."""
        n = int(shape[0]) * int(shape[1])
        buf = self._buffers.get(slot)
        if buf is None or len(buf) < n:
            buf = self._buffers[slot] = np.zeros(n + n // 4, np.float32)   # room to grow
            return buf[:n].reshape(shape)
        out = buf[:n].reshape(shape)
        out.fill(0.0)
        return out


def _hit_field(iy, ix, h, w, weights, arena=None):
    """Return the (h, w) gaussian_dilation(hits, binary=True) of hit cells (iy, ix).

    Two kernels give the same floats: a sparse one writing each distinct hit's
    (2·reach + 1)² products (_hit_field_scatter; a local map's hits are a few thousand
    cells of a field of ~200,000, MIT CSAIL's coarse-search fields build ~5× faster) and
    the two passes over every row a hit reaches (_hit_field_kernel), for hits so dense
    that the squares overlap more than the rows cost.
    """
    # numpy's zeros (calloc): pages the field never writes stay the shared zero page, as
    # before; the kernel's own zeros would write them all (measured ~15 % slower matches)
    out = np.zeros((h, w), np.float32) if arena is None else arena.zeros((h, w), 'fine')
    reach = len(weights)
    if len(iy) * (2 * reach + 1) < h * w:
        _hit_field_scatter(iy, ix, h, w, weights, _scratch(h * w)[1], out)
    else:
        _hit_field_kernel(iy, ix, h, w, weights, _scratch(h * w)[0], out)
    return out


@numba.njit(cache=True)
def _hit_field_scatter(iy, ix, h, w, weights, seen, out):
    """Write _hit_field's field into out (zeros) hit by hit; seen: zeroed flags (left so).

    The two passes leave in a cell the largest product w_dx · w_dy (float32, w_0 = 1) of
    a hit (dy, dx) cells away (a float32 product grows with either factor: the maximum
    of the passes' maxima is the maximum of the products), so each distinct hit's square
    of products is maxed in, clipped at the edges as the passes' shifts are.
    """
    reach = len(weights)
    full = np.empty(reach + 1, np.float32)
    full[0] = 1.0
    full[1:] = weights
    side = 2 * reach + 1
    ker = np.empty((side, side), np.float32)
    for a in range(side):
        for b in range(side):
            ker[a, b] = full[abs(a - reach)] * full[abs(b - reach)]
    n = len(iy)
    for k in range(n):
        i, j = iy[k], ix[k]
        if seen[i * w + j]:
            continue
        seen[i * w + j] = True
        r0, r1 = max(i - reach, 0), min(i + reach + 1, h)
        c0, c1 = max(j - reach, 0), min(j + reach + 1, w)
        for r in range(r0, r1):
            krow = ker[r - i + reach]
            dst = out[r]
            for c in range(c0, c1):
                v = krow[c - j + reach]
                if dst[c] < v:
                    dst[c] = v
    for k in range(n):
        seen[iy[k] * w + ix[k]] = False


@numba.njit(cache=True)
def _hit_field_kernel(iy, ix, h, w, weights, first, out):
    """Write _hit_field's field into out (zeros); first: a zeroed flat work array (left so).

    The same two passes as gaussian_dilation: along axis 0 every cell gets the largest w_d
    of a hit d rows away (the nearest's; 1 on a hit), written from the hits only; along
    axis 1 out = max over d of w_d · first d columns away, the same float32 products, on
    the rows first reaches. Shifts stop at the edges, as the crop's do (it holds every cell
    within reach of a hit).
    """
    reach = len(weights)
    used = np.zeros(h, np.bool_)
    for k in range(len(iy)):
        i, j = iy[k], ix[k]
        first[i * w + j] = 1.0
        used[i] = True
        for d in range(1, reach + 1):
            v = weights[d - 1]
            for r in (i - d, i + d):
                if 0 <= r < h:
                    used[r] = True
                    if first[r * w + j] < v:
                        first[r * w + j] = v
    rx = min(reach, w - 1)
    for i in range(h):
        if not used[i]:
            continue
        src = first[i * w:(i + 1) * w]
        dst = out[i]
        for j in range(w):
            dst[j] = src[j]
        for d in range(1, rx + 1):
            wd = weights[d - 1]
            for j in range(w - d):
                dst[j] = max(dst[j], wd * src[j + d])
            for j in range(d, w):
                dst[j] = max(dst[j], wd * src[j - d])
        for j in range(w):
            src[j] = 0.0                     # leave the work array zeroed


def _pass_rows(src, out, weights):
    """Return out maxed in place with w_d · src shifted ±d rows, d = 1 … len(weights)."""
    n = src.shape[0]
    scaled = np.empty_like(src)
    for d, w in zip(range(1, min(len(weights), n - 1) + 1), weights):
        np.multiply(src, w, out=scaled)
        np.maximum(out[:n - d], scaled[d:], out=out[:n - d])
        np.maximum(out[d:], scaled[:n - d], out=out[d:])
    return out


def _first_pass_binary(image, weights):
    """Return _pass_rows of a 0 / 1 image: w of the nearest hit along axis 0 (0 if none).

    With hits of 1, the maxima leave every cell the largest w_d of a hit d rows away
    (w falls with d; w_0 = 1): each hit's column is written at ±d, farthest first, so the
    nearest hit's w stays; no products and only the hits' cells (the same floats).
    """
    reach = len(weights)
    n, w = image.shape
    hy, hx = np.nonzero(image > 0)
    out = np.zeros((n + 2 * reach, w), np.float32)          # reach spare rows each side
    flat = out.reshape(-1)
    at = (hy + reach) * w + hx
    for d in range(min(reach, n - 1), 0, -1):
        flat[at + d * w] = weights[d - 1]
        flat[at - d * w] = weights[d - 1]
    flat[at] = 1.0
    return out[reach:reach + n]


class LikelihoodField:
    """A smoothed occupancy likelihood of reference points, plus a block-max coarse level."""

    def __init__(self, points_xy, resolution_m=0.05, sigma_m=0.08, margin_m=2.0, block=4,
                 bounds=None, arena=None):
        """Build the field of points_xy (map frame; only those inside bounds, if given).

        arena: a FieldArena whose memory the field's arrays reuse (valid until the next
        field built on it).
        """
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        self._arena = arena
        if bounds is not None:
            (x0, y0), (x1, y1) = bounds
            keep = (pts[:, 0] >= x0) & (pts[:, 0] <= x1) & (pts[:, 1] >= y0) & (pts[:, 1] <= y1)
            pts = pts[keep]
        self.resolution = resolution_m
        self.block = int(block)
        self.n_points = len(pts)
        self.outside_value = 0.0         # what a point outside the field scores
        self._padded = {}                # (reach, levels) → padded flat fine, bound levels
        if len(pts) == 0:
            self.origin = np.zeros(2)
            self.fine = np.zeros((1, 1), np.float32)
            self.coarse = self.fine
            self._coarse_support = ((0, 0), (0, 0))
            return
        lo = pts.min(axis=0) - margin_m
        hi = pts.max(axis=0) + margin_m
        self.origin = lo
        shape = np.ceil((hi - lo) / resolution_m).astype(int) + 1
        ij = ((pts - lo) / resolution_m).astype(int)
        box = ((int(ij[:, 1].min()), int(ij[:, 1].max()) + 1),
               (int(ij[:, 0].min()), int(ij[:, 0].max()) + 1))
        sigma_cells = sigma_m / resolution_m
        reach = int(math.ceil(3.0 * sigma_cells))
        # = gaussian_dilation(hits, sigma_cells, support=box, binary=True) of the hit image
        # (hits[iy, ix] = 1), built from the hits in one compiled kernel (the same floats)
        self.fine = _hit_field(np.ascontiguousarray(ij[:, 1]), np.ascontiguousarray(ij[:, 0]),
                               int(shape[1]), int(shape[0]), _weights(sigma_cells, reach),
                               arena)
        self._fine_support = grow_box(box, reach, reach, self.fine.shape)   # 0 outside
        self._build_coarse()

    def set_unknown(self, unknown_mask, value):
        """Score at least value in cells never observed ([iy, ix] mask of the fine shape).

        A point that lands where the map knows nothing is no evidence against the pose: a
        plain field scores it 0, which pulls scans back into the mapped part of a corridor.
        """
        np.maximum(self.fine, np.float32(value) * unknown_mask, out=self.fine)
        self.outside_value = float(value)
        self._fine_support = None
        self._build_coarse()

    def _build_coarse(self):
        """Rebuild the block-max level from the fine field."""
        # coarse[i, j] = max(fine[i:i+k, j:j+k]) bounds every offset 0..k-1 in both axes;
        # it is 0 wherever that block of fine is, so only the crop around fine's nonzero
        # cells (k − 1 more towards lower indices) is computed.
        k = self.block
        self.coarse = np.zeros(self.fine.shape, np.float32) if self._arena is None \
            else self._arena.zeros(self.fine.shape, 'coarse')
        self._padded = {}
        box = nonzero_box(self.fine, k - 1, 0) if self._fine_support is None \
            else grow_box(self._fine_support, k - 1, 0, self.fine.shape)
        self._coarse_support = box or ((0, 0), (0, 0))   # coarse is 0 outside it
        if box is None:
            return
        (y0, y1), (x0, x1) = box
        # the crop, zero-padded by k − 1 (coarse_reference), in one compiled kernel
        _block_max(self.fine, y0, y1, x0, x1, k, self.coarse,
                   _scratch((y1 - y0) * (x1 - x0), 'row')[0])

    def coarse_reference(self):
        """Return the block-max level as numpy computes it (the reference of _block_max)."""
        k = self.block
        coarse = np.zeros(self.fine.shape, np.float32)
        box = nonzero_box(self.fine, k - 1, 0) if self._fine_support is None \
            else grow_box(self._fine_support, k - 1, 0, self.fine.shape)
        if box is None:
            return coarse
        (y0, y1), (x0, x1) = box
        fine = self.fine[y0:y1, x0:x1]
        h, w = fine.shape
        pad = np.zeros((h + k - 1, w + k - 1), np.float32)
        pad[:h, :w] = fine
        row = _window_max(pad, k, 1)             # row[i, j] = max(pad[i, j:j+k])
        coarse[y0:y1, x0:x1] = _window_max(row, k, 0)   # … then max(row[i:i+k, j])
        return coarse

    def release(self):
        """Drop the cached padded arrays (padded() builds them again when asked)."""
        self._padded = {}

    def padded(self, reach, levels=0):
        """Return (fine, [coarse, B1, …]) padded by reach cells, flattened; cached.

        A field is searched many times with the same window (the global pass tries many
        scans against one submap); only the last window's arrays are kept.
        """
        key = (reach, levels)
        if key not in self._padded:
            fine, coarse = self.fine, self.coarse      # reach 0: the arrays themselves
            if reach:
                fine = _padded(self.fine, reach, self.outside_value)
                coarse = _padded(self.coarse, reach, self.outside_value)
            support = None                             # not known against another fill
            if self.outside_value == 0.0:
                (y0, y1), (x0, x1) = self._coarse_support
                support = ((y0 + reach, y1 + reach), (x0 + reach, x1 + reach))
            zeros = None if self._arena is None or reach else self._arena.zeros
            bounds = bound_levels(coarse, self.block, levels, self.outside_value, support,
                                  zeros)
            self._padded = {key: (fine.ravel(), [b.ravel() for b in bounds])}
        return self._padded[key]

    def score(self, points_xy):
        """Mean fine-field value of map-frame points (points outside score 0)."""
        return float(self._lookup(self.fine, np.asarray(points_xy)).mean()) if len(points_xy) \
            else 0.0

    def _lookup(self, field, pts):
        ij = np.floor((pts - self.origin) / self.resolution).astype(np.int64)
        h, w = field.shape
        ok = (ij[..., 0] >= 0) & (ij[..., 0] < w) & (ij[..., 1] >= 0) & (ij[..., 1] < h)
        vals = np.full(ij.shape[:-1], self.outside_value, np.float32)
        vals[ok] = field[ij[..., 1][ok], ij[..., 0][ok]]
        return vals


@numba.njit(cache=True)
def _block_max(fine, y0, y1, x0, x1, k, out, row):
    """Write out[i, j] = max(fine[i:i+k, j:j+k]) for the crop [y0:y1, x0:x1].

    Cells past the crop count as 0 (the zero padding of LikelihoodField.coarse_reference;
    the crop holds every nonzero cell). row: a work array of at least the crop's cells.
    Maxima are exact in any order: the same floats.
    """
    h, w = y1 - y0, x1 - x0
    r = row[:h * w].reshape(h, w)
    zero = np.float32(0.0)
    for i in range(h):                       # r[i, j] = max(fine[i, j:j+k]), 0 past the crop
        src = fine[y0 + i, x0:x1]
        dst = r[i]
        for j in range(w):
            dst[j] = src[j]
        for c in range(1, k):
            for j in range(max(w - c, 0)):
                dst[j] = max(dst[j], src[j + c])
            for j in range(max(w - c, 0), w):
                dst[j] = max(dst[j], zero)
    for i in range(h):                       # out[i, j] = max(r[i:i+k, j])
        dst = out[y0 + i, x0:x1]
        for j in range(w):
            dst[j] = r[i, j]
        for c in range(1, k):
            if i + c < h:
                for j in range(w):
                    dst[j] = max(dst[j], r[i + c, j])
            else:
                for j in range(w):
                    dst[j] = max(dst[j], zero)


def _window_max(a, k, axis):
    """Return out[j] = max(a[j:j+k]) along axis (n − k + 1 of them), by doubling spans.

    Maxima of spans 1, 2, 4, … then two overlapping ones: ~log2 k passes instead of k − 1,
    the same values (a maximum is exact in any order).
    """
    def cut(x, lo, hi):
        sl = [slice(None)] * x.ndim
        sl[axis] = slice(lo, hi)
        return x[tuple(sl)]
    n = a.shape[axis]
    cur, span = a, 1
    while 2 * span <= k:
        m = cur.shape[axis]
        cur = np.maximum(cut(cur, 0, m - span), cut(cur, span, m))
        span *= 2
    out = n - k + 1
    if span == k:
        return cut(cur, 0, out) if cur.shape[axis] != out else cur
    return np.maximum(cut(cur, 0, out), cut(cur, k - span, k - span + out))


def _padded(grid, pad, fill=0.0):
    """Return grid with pad cells of value fill added on every side."""
    out = np.full((grid.shape[0] + 2 * pad, grid.shape[1] + 2 * pad), fill, grid.dtype)
    out[pad:pad + grid.shape[0], pad:pad + grid.shape[1]] = grid
    return out


def percentile_90(values):
    """Return np.percentile(values, 90) (its linear method, the same float), 10× faster.

    match picks its yaw step from it on every call; numpy's general quantile code costs
    more than the partition.
    """
    n = len(values)
    if n == 1:
        return float(values[0])
    at = (n - 1) * 0.9                 # numpy's virtual index, float64
    lo = math.floor(at)
    part = np.partition(values, (lo, lo + 1))
    a, b = float(part[lo]), float(part[lo + 1])
    g = at - lo
    diff = b - a
    return b - diff * (1.0 - g) if g >= 0.5 else a + diff * g   # numpy's _lerp


@lru_cache(maxsize=32)
def _block_corners(n_blk, k):
    """Return (offs, ox, oy): block corner offsets (fine cells) and every (x, y) pair."""
    offs = (k * np.arange(-n_blk, n_blk + 1) - k // 2).astype(np.int32)
    ox, oy = np.meshgrid(offs, offs, indexing='ij')
    out = offs, ox.ravel(), oy.ravel()
    for v in out:
        v.flags.writeable = False
    return out


@lru_cache(maxsize=8)
def _block_cells(k):
    """Return (fx, fy): the k² fine offsets inside a block."""
    fx, fy = np.meshgrid(np.arange(k, dtype=np.int32), np.arange(k, dtype=np.int32),
                         indexing='ij')
    out = fx.ravel(), fy.ravel()
    for v in out:
        v.flags.writeable = False
    return out


def match(field, points_xy, guess, window_xy_m=1.0, window_yaw_rad=0.35, yaw_step_rad=None,
          max_points=120, batch=16, max_batches=8, alternative_m=0.0, rank_all=True,
          max_levels=2, min_score=0.0, lookahead=3):
    """Search poses around guess for the best fit of body-frame points to the field.

    Returns MatchResult with the best pose (field frame) and its mean fine score. Blocks
    are refined best-first in batches; the search ends when the best fine score reaches
    the bound of the next unrefined block (exact) or after max_batches batches.
    With alternative_m > 0 the best-bounded blocks at least that far from the winner are
    refined too: a close runner-up means the scan fits two places (a repetitive corridor).
    Windows of at least 4 blocks each way find the blocks in that order by branch and bound
    over max_levels levels of block bounds (block_search.BlockQueue) instead of scoring every
    block: the same result (ties aside; when nothing fits at all, the full sort's pose), 2–4×
    faster; blocks bounded below min_score are then not searched at all (the result is only
    right if it reaches min_score: a caller discarding weaker ones loses nothing). Smaller
    windows (or max_levels 0) score every block: rank_all=True sorts them all,
    rank_all=False only the best batch · max_batches + 1 (ties may then be refined in
    another order, so the online front end keeps the full sort).
    """
    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    if field.n_points == 0 or len(pts) == 0:
        return MatchResult(tuple(guess), 0.0, 0)
    if len(pts) > max_points:
        pts = pts[np.linspace(0, len(pts) - 1, max_points).round().astype(int)]
    res, k = field.resolution, field.block
    if yaw_step_rad is None:
        reach = max(percentile_90(np.hypot(pts[:, 0], pts[:, 1])), 1.0)
        yaw_step_rad = min(res / reach * 2.0, math.radians(2.0))
    n_yaw = int(math.ceil(window_yaw_rad / yaw_step_rad))
    yaws = guess[2] + yaw_step_rad * np.arange(-n_yaw, n_yaw + 1)
    c, s = np.cos(yaws), np.sin(yaws)
    # (Y, N) cells of the scan points rotated by each yaw, placed at the guess translation.
    rx = c[:, None] * pts[None, :, 0] - s[:, None] * pts[None, :, 1] + guess[0]
    ry = s[:, None] * pts[None, :, 0] + c[:, None] * pts[None, :, 1] + guess[1]
    base_ix = np.floor((rx - field.origin[0]) / res).astype(np.int32)
    base_iy = np.floor((ry - field.origin[1]) / res).astype(np.int32)
    n_blk = int(math.ceil(window_xy_m / (k * res)))
    offs, ox, oy = _block_corners(n_blk, k)                 # (T,) block corners, fine cells
    n_t = len(ox)
    h, w = field.fine.shape
    # Keep every gathered cell inside the arrays: clamp the points' cells by the search
    # reach. A clamped point lands in the field's empty margin and scores as "outside".
    reach = n_blk * k + k
    base_ix = np.clip(base_ix, reach, max(w - 1 - reach, reach))
    base_iy = np.clip(base_iy, reach, max(h - 1 - reach, reach))
    # Every offset then stays inside the field itself (no row wraps), unless the field is
    # narrower than the window: only then are the arrays padded (by reach, with the
    # outside value), which reads the same values at the cost of two copies.
    pad = 0 if min(w, h) >= 2 * reach + 1 else reach
    wp = w + 2 * pad
    base = ((base_iy + pad) * wp + (base_ix + pad)).astype(np.int64)   # (Y, N) flat index
    n_keep = batch * max_batches + 1
    queue = None
    if max_levels > 0 and n_blk >= 4 and n_t * len(yaws) > 4 * n_keep:
        levels = min(max_levels, int(math.log2((2 * n_blk + 1) / 2)))
        fine, bounds = field.padded(pad, levels)
        queue = BlockQueue(bounds, base, offs.astype(np.int64), wp,
                            min_score)
        evaluated = 0
    else:
        fine, (coarse,) = field.padded(pad)
        toff = (oy * wp + ox).astype(np.int64)               # (T,)
        scores = gather_means(coarse, base, np.repeat(np.arange(len(yaws)), n_t),
                              np.tile(toff, len(yaws))).reshape(len(yaws), n_t)
        if rank_all or alternative_m > 0.0 or scores.size <= n_keep:
            order = np.argsort(scores, axis=None)[::-1]
        else:
            flat_all = scores.ravel()
            top = np.argpartition(flat_all, flat_all.size - n_keep)[flat_all.size - n_keep:]
            order = top[np.argsort(flat_all[top])[::-1]]
        flat_scores = scores.ravel()[order]
        evaluated = scores.size
    fx, fy = _block_cells(k)

    def refine(blocks):
        # (B, k², N) fine cells of every offset inside each block: (best score, its pose, size)
        a, t = np.divmod(blocks, n_t)
        off = (oy[t][:, None] + fy[None, :]) * wp + (ox[t][:, None] + fx[None, :])
        sc = gather_means(fine, base, np.repeat(a, off.shape[1]), off.ravel()).reshape(off.shape)
        bi, fi = np.unravel_index(int(np.argmax(sc)), sc.shape)
        pose = (guess[0] + float(ox[t[bi]] + fx[fi]) * res,
                guess[1] + float(oy[t[bi]] + fy[fi]) * res, float(se2.wrap_angle(yaws[a[bi]])))
        return float(sc[bi, fi]), pose, sc.size

    best, best_score = tuple(guess), -1.0
    ahead = (np.zeros(0, np.int64), np.zeros(0, np.float32))   # popped, not yet refined
    popped = []                  # every block the queue gave, in order
    for b in range(max_batches):
        if queue is not None:
            if len(ahead[0]) < batch:    # a few batches at a time: fewer, larger rounds
                # (an alternative may lie in a block weaker than the best: keep them all)
                more = queue.pop(lookahead * batch,
                                 best_score if alternative_m <= 0.0 else -np.inf)
                ahead = (np.concatenate((ahead[0], more[0])), np.concatenate((ahead[1], more[1])))
                popped.append(more[0])
            sel, sel_scores = ahead[0][:batch], ahead[1][:batch]
            ahead = (ahead[0][batch:], ahead[1][batch:])
        else:
            sel, sel_scores = order[b * batch:(b + 1) * batch], flat_scores[b * batch:]
        if len(sel) == 0 or sel_scores[0] <= best_score:
            break
        score, pose, size = refine(sel)
        evaluated += size
        if score > best_score:
            best_score, best = score, pose
    if queue is not None:
        evaluated = queue.evaluated + evaluated
    if queue is not None and best_score <= 0.0 and min_score <= 0.0:
        # Nothing fits at all: every block ties at 0, and which pose comes back is up to the
        # full sort's order of ties; return that one (callers may still use it as a guess).
        return match(field, points_xy, guess, window_xy_m, window_yaw_rad, yaw_step_rad,
                     max_points, batch, max_batches, alternative_m, rank_all=True,
                     max_levels=0)
    alt, alt_score = None, 0.0
    if alternative_m > 0.0 and best_score > 0.0:
        bx, by = (best[0] - guess[0]) / res, (best[1] - guess[1]) / res     # cells
        far = np.hypot(ox + k / 2 - bx, oy + k / 2 - by) >= alternative_m / res + k / 2
        if queue is None:
            flat = order[far[order % n_t]][:batch]
        else:
            flat = np.concatenate(popped) if popped else np.zeros(0, np.int64)
            flat = flat[far[flat % n_t]][:batch]
            if len(flat) < batch:      # the best far blocks the queue still holds
                reach_cells = alternative_m / res + k / 2
                cx, cy = offs + k / 2 - bx, offs + k / 2 - by
                near = np.hypot(cx[:, None], cy[None, :]) < reach_cells   # [ix, iy] blocks

                def wanted(x0, y0, x1, y1):
                    # a node is all near only if its four corner blocks are (a disk is convex)
                    return ~(near[x0, y0] & near[x0, y1] & near[x1, y0] & near[x1, y1])
                more = queue.pop(batch - len(flat), -np.inf, wanted)[0]
                flat = np.concatenate((flat, more))
        if len(flat):
            alt_score, alt, size = refine(flat)
            evaluated += size
    return MatchResult(best, max(best_score, 0.0), evaluated, alt, alt_score)


def icp_inliers(tree, ref, points, pose, inlier_m, iterations=8, max_distance_m=0.3):
    """Return (share of points within inlier_m of ref, pose) after point-to-point ICP.

    tree is a cKDTree over ref (map-frame points); points are body-frame, pose the start.
    """
    x, y, th = pose
    for _ in range(iterations):
        world = se2.transform_points((x, y, th), points)
        dist, idx = tree.query(world, distance_upper_bound=max_distance_m)
        ok = np.isfinite(dist)
        if ok.sum() < 10:
            break
        p, q = world[ok], ref[idx[ok]]
        pm, qm = p.mean(axis=0), q.mean(axis=0)
        h = (p - pm).T @ (q - qm)
        dth = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
        c, s = math.cos(dth), math.sin(dth)
        t = qm - np.array([c * pm[0] - s * pm[1], s * pm[0] + c * pm[1]])
        x, y = c * x - s * y + t[0], s * x + c * y + t[1]
        th = float(se2.wrap_angle(th + dth))
        if abs(dth) < 1e-5 and math.hypot(t[0], t[1]) < 1e-4:
            break
    dist, _ = tree.query(se2.transform_points((x, y, th), points),
                         distance_upper_bound=inlier_m)
    return float(np.mean(np.isfinite(dist))), (float(x), float(y), th)

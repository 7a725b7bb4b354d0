"""Branch and bound over the correlative matcher's blocks: bound levels and the block queue.

A block is a yaw and a square of block × block fine translations; its coarse score bounds
every fine score inside it. Bound level B_l bounds a square of 2^l × 2^l blocks, so the
queue finds the best-bounded blocks without scoring all of them (correlative.match).
"""

from functools import lru_cache

import numba
import numpy as np


def nonzero_box(image, below=0, above=0):
    """Return the ((y0, y1), (x0, x1)) slices holding image's nonzero cells ± reach, or None.

    below / above cells are added towards lower / higher indices, clipped to the image.
    """
    rows = np.flatnonzero(image.any(axis=1))
    if len(rows) == 0:
        return None
    cols = np.flatnonzero(image.any(axis=0))
    box = ((int(rows[0]), int(rows[-1]) + 1), (int(cols[0]), int(cols[-1]) + 1))
    return grow_box(box, below, above, image.shape)


def grow_box(box, below, above, shape):
    """Return box ((y0, y1), (x0, x1)) grown by below / above cells, clipped to shape."""
    (y0, y1), (x0, x1) = box
    return ((max(y0 - below, 0), min(y1 + above, shape[0])),
            (max(x0 - below, 0), min(x1 + above, shape[1])))


def bound_levels(coarse, block, levels, fill, support=None, zeros=None):
    """Return [coarse, B1, …]: B_l[c] = max of B_(l−1) at c + block·2^(l−1)·(0|1, 0|1).

    B_l bounds the fine score of every translation in a square of block·2^l fine cells, so
    whole squares of blocks can be skipped when their bound is below the blocks kept.
    Only the crop around the cells not equal to fill is computed (the rest is fill: a
    field's margin and padding are most of it); support ((y0, y1), (x0, x1)) bounds those
    cells if the caller knows it (else they are looked for). Each level is one compiled
    pass (_bound_level) over the crop: the maxima bound_levels_reference takes with numpy
    (the same floats: a maximum is exact), without its four temporaries per level.
    zeros(shape, slot), if given, makes the zeroed level arrays (fill 0 only; a FieldArena's).
    """
    out = [coarse]
    if levels == 0:
        return out
    h, w = coarse.shape
    if support is None:
        support = nonzero_box(coarse != fill)
        if support is None:
            return out + [coarse.copy() for _ in range(levels)]
    (y0, y1), (x0, x1) = support
    ext = block * ((1 << levels) - 1)        # how far the levels reach towards lower indices
    y0, x0 = max(y0 - ext, 0), max(x0 - ext, 0)
    prev = np.ascontiguousarray(coarse[y0:y1, x0:x1])
    fill32 = coarse.dtype.type(fill)
    for level in range(1, levels + 1):
        cur = np.empty_like(prev)         # contiguous: a strided view is ~5× slower to read
        _bound_level(prev, block << (level - 1), fill32, cur)
        # (zeros: untouched pages stay unwritten, most of a field is its margin)
        if fill != 0.0:
            full = np.full((h, w), fill, coarse.dtype)
        elif zeros is None or coarse.dtype != np.float32:
            full = np.zeros((h, w), coarse.dtype)
        else:
            full = zeros((h, w), f'bound {level}')
        full[y0:y1, x0:x1] = cur
        out.append(full)
        prev = cur
    return out


@numba.njit(cache=True)
def _bound_level(prev, s, fill, out):
    """Write out[i, j] = max of prev at (i, j) + s·(0|1, 0|1), the fill past the crop."""
    ch, cw = prev.shape
    for i in range(ch):
        row = out[i]
        for j in range(cw):
            a = prev[i, j]
            b = prev[i, j + s] if j + s < cw else fill
            v = a if a >= b else b
            if i + s < ch:
                c = prev[i + s, j]
                d = prev[i + s, j + s] if j + s < cw else fill
                u = c if c >= d else d
            else:
                u = fill
            row[j] = v if v >= u else u


def bound_levels_reference(coarse, block, levels, fill, support=None):
    """Return bound_levels(...) computed with numpy (the reference of _bound_level).

    [coarse, B1, …]: B_l[c] = max of B_(l−1) at c + block·2^(l−1)·(0|1, 0|1).

    B_l bounds the fine score of every translation in a square of block·2^l fine cells, so
    whole squares of blocks can be skipped when their bound is below the blocks kept.
    Only the crop around the cells not equal to fill is computed (the rest is fill: a
    field's margin and padding are most of it); support ((y0, y1), (x0, x1)) bounds those
    cells if the caller knows it (else they are looked for).
    """
    out = [coarse]
    if levels == 0:
        return out
    h, w = coarse.shape
    if support is None:
        support = nonzero_box(coarse != fill)
        if support is None:
            return out + [coarse.copy() for _ in range(levels)]
    (y0, y1), (x0, x1) = support
    ext = block * ((1 << levels) - 1)        # how far the levels reach towards lower indices
    y0, x0 = max(y0 - ext, 0), max(x0 - ext, 0)
    prev = coarse[y0:y1, x0:x1]
    ch, cw = prev.shape
    for level in range(1, levels + 1):
        s = block << (level - 1)
        # row[c] = max(prev[c], prev[c + s] or the fill past the crop), then the same down
        # the columns (a crop narrower than s has only the fill past it: guarded slices)
        row = np.empty((ch, cw), coarse.dtype)
        m = max(cw - s, 0)
        np.maximum(prev[:, cw - m:], prev[:, :m], out=row[:, :m])
        np.maximum(prev[:, m:], fill, out=row[:, m:])
        col = np.empty((ch, cw), coarse.dtype)
        m = max(ch - s, 0)
        np.maximum(row[ch - m:], row[:m], out=col[:m])
        np.maximum(row[m:], fill, out=col[m:])
        # (zeros: untouched pages stay unwritten, most of a field is its margin)
        full = np.zeros((h, w), coarse.dtype) if fill == 0.0 \
            else np.full((h, w), fill, coarse.dtype)
        full[y0:y1, x0:x1] = col
        out.append(full)
        prev = col
    return out


def gather_means(flat, base, rows, offs):
    """Return out[m] = mean of flat at cells base[rows[m]] + offs[m] (clipped into flat).

    The score of every candidate of the correlative search: base (Y, N) holds each rotated
    point's flat cell, offs the candidates' translations. One compiled kernel without the
    (M, N) temporaries of gather_means_reference and the same float32 values: numpy's
    pairwise summation (_pairwise_sum) in float32, then / N.
    """
    return _gather_means(flat, np.ascontiguousarray(base, dtype=np.int64),
                         np.ascontiguousarray(rows, dtype=np.int64),
                         np.ascontiguousarray(offs, dtype=np.int64))


def gather_means_reference(flat, base, rows, offs):
    """Return gather_means(...) computed with numpy (take, sum along the points, / N)."""
    cells = base.take(rows, axis=0) + offs[:, None]
    return flat.take(cells, mode='clip').sum(axis=1) / base.shape[1]


@numba.njit(cache=True)
def _gather_means(flat, base, rows, offs):
    n = base.shape[1]
    last = flat.shape[0] - 1
    out = np.empty(len(rows), np.float32)
    buf = np.empty(n, np.float32)
    nf = np.float32(n)
    for m in range(len(rows)):
        r, o = rows[m], offs[m]
        for i in range(n):
            c = min(max(base[r, i] + o, 0), last)
            buf[i] = flat[c]
        out[m] = (np.float32(0.0) + _pairwise_sum(buf, 0, n)) / nf
    return out


@numba.njit(cache=True)
def _block_sum(a, lo, n):
    """Return numpy's pairwise float32 sum of a[lo:lo + n] for n <= 128 (one block).

    Plain below 8 values; else 8 running sums, combined pairwise, then the rest one by one.
    """
    if n < 8:
        res = np.float32(0.0)
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def _pairwise_sum(a, lo, n):
    """Return the float32 sum of a[lo:lo + n] in the order numpy's add.reduce takes it.

    numpy's pairwise summation: blocks of up to 128 (_block_sum); a longer run is split at
    a multiple of 8 near its half, left sum + right sum. The split runs on an explicit
    stack (a recursive kernel loaded from numba's cache crashes).
    """
    if n <= 128:
        return _block_sum(a, lo, n)
    depth = 64
    los = np.empty(depth, np.int64)
    ns = np.empty(depth, np.int64)
    halves = np.empty(depth, np.int64)
    stage = np.zeros(depth, np.int64)       # 0 new, 1 left pending, 2 right pending
    left = np.empty(depth, np.float32)
    top = 0
    los[0], ns[0], stage[0] = lo, n, 0
    value = np.float32(0.0)
    have = False                            # value holds a finished child's sum
    while True:
        if have:
            if top < 0:
                return value
            if stage[top] == 1:
                left[top] = value
                stage[top] = 2
                have = False
                top += 1
                los[top], ns[top], stage[top] = los[top - 1] + halves[top - 1], \
                    ns[top - 1] - halves[top - 1], 0
            else:
                value = left[top] + value
                top -= 1
            continue
        m = ns[top]
        if m <= 128:
            value = _block_sum(a, los[top], m)
            have = True
            top -= 1
            continue
        n2 = m // 2
        n2 -= n2 % 8
        halves[top] = n2
        stage[top] = 1
        top += 1
        los[top], ns[top], stage[top] = los[top - 1], n2, 0


def best_first(values):
    """Return the indices of values, largest first, ties in index order.

    A stable sort: numpy's default one may order ties by where the array lies in memory
    (vectorised kernels), and a tie refined first can decide the pose.
    """
    return np.argsort(-values, kind='stable')


def top_first(values, count):
    """Return best_first(values)[:count] without sorting the rest.

    Every index among the first count has a value at least the count-th largest; those
    indices, taken in index order and sorted stably, come out as the full sort has them.
    """
    n = len(values)
    if count >= n or n <= 64:
        return best_first(values)[:count]
    kth = np.partition(values, n - count)[n - count]       # the count-th largest value
    cand = np.flatnonzero(values >= kth)
    return cand[best_first(values[cand])][:count]


@lru_cache(maxsize=32)
def _top_nodes(n_yaw, nb, level):
    """Return the (M, 4) y, ix, iy, level nodes covering every block at the top level."""
    top = np.arange(0, nb, 1 << level)
    ix, iy = (v.ravel() for v in np.meshgrid(top, top, indexing='ij'))
    nodes = np.column_stack((np.repeat(np.arange(n_yaw), len(ix)), np.tile(ix, n_yaw),
                             np.tile(iy, n_yaw), np.full(n_yaw * len(ix), level)))
    nodes.flags.writeable = False
    return nodes


@lru_cache(maxsize=16)
def _children(level):
    """Return the (4, 4) steps from a level node to its four children (x, y: 0|1 each)."""
    h = 1 << (level - 1)
    steps = np.array([[0, 0, 0, -1], [0, 0, h, -1], [0, h, 0, -1], [0, h, h, -1]])
    steps.flags.writeable = False
    return steps


@lru_cache(maxsize=64)
def _children_tiled(level, count):
    """Return _children(level) repeated count times: the steps of count nodes' children."""
    steps = np.tile(_children(level), (count, 1))
    steps.flags.writeable = False
    return steps


class BlockQueue:
    """Search blocks in descending coarse score, found lazily by branch and bound.

    bounds = [coarse, B1, …] (padded, flat): a node at level l is a square of 2^l × 2^l
    blocks of one yaw, bounded by its B_l score; nodes are split only while they may hold
    one of the next blocks asked for, and dropped once they cannot beat the best fine score
    (the refinement stops at such a block anyway). The blocks come out in the order a full
    sort of every block's coarse score gives (ties aside), at a fraction of the cost.
    base is the (Y, N) flat cell of every rotated point; a block is y · nb² + ix · nb + iy
    with its corner offs[ix], offs[iy] cells from the guess. Inner nodes (y, ix, iy, level)
    and blocks (y, ix, iy) are kept apart, each in the order a single list of both would
    hold them (ties between equal bounds go the same way).
    """

    def __init__(self, bounds, base, offs, wp, floor=0.0, grow=256):
        self.bounds, self.base = bounds, base
        self.cell_off = offs[None, :] * wp + offs[:, None]     # [ix, iy] → flat offset
        self.floor = floor               # blocks scoring below it are of no use
        self.nb, self.grow = len(offs), grow
        self.n_points = base.shape[1]
        level = len(bounds) - 1
        self.evaluated = 0               # nodes scored
        nodes = _top_nodes(base.shape[0], self.nb, level)
        value = self._score(level, nodes)
        if level == 0:
            self.inner, self.inner_value = np.zeros((0, 4), np.int64), np.zeros(0, np.float32)
            self.leaves, self.leaf_value = nodes[:, :3].copy(), value
        else:
            self.inner, self.inner_value = nodes, value
            self.leaves, self.leaf_value = np.zeros((0, 3), np.int64), np.zeros(0, np.float32)

    def _score(self, level, nodes):
        # (take along an axis, and take without its bounds check, are ~40 % faster than
        # fancy indexing and the checked take: every cell is inside by construction)
        self.evaluated += len(nodes)
        return gather_means(self.bounds[level], self.base, nodes[:, 0],
                            self.cell_off[nodes[:, 1], nodes[:, 2]])

    def _split(self, grow):
        """Replace the inner nodes grow (indices) by their up to four children."""
        # (row selections by take / compress: 3-5x faster than fancy or boolean indexing
        # of these (n, 4) arrays, the same rows in the same order)
        inner, inner_value = [None], [None]
        grown = self.inner.take(grow, axis=0)
        levels = grown[:, 3]
        top = int(levels.max())
        for level in range(top, 0, -1):
            sel = grown if top == 1 else grown.compress(levels == level, axis=0)
            if len(sel) == 0:
                continue
            kids = np.repeat(sel, 4, axis=0)       # each node's four children, in order
            kids += _children_tiled(level, 1 << (len(sel) - 1).bit_length())[:len(kids)]
            kids = kids.compress((kids[:, 1] < self.nb) & (kids[:, 2] < self.nb), axis=0)
            value = self._score(level - 1, kids)
            if level > 1:
                inner.append(kids)
                inner_value.append(value)
            else:
                self.leaves = np.concatenate((self.leaves, kids[:, :3]))
                self.leaf_value = np.concatenate((self.leaf_value, value))
        keep = np.ones(len(self.inner), bool)
        keep[grow] = False
        inner[0], inner_value[0] = self.inner.compress(keep, axis=0), self.inner_value[keep]
        self.inner, self.inner_value = np.concatenate(inner), np.concatenate(inner_value)

    def _drop(self, above, wanted):
        """Drop the nodes that cannot hold a block scoring above `above` the caller wants."""
        keep = (self.inner_value > above) & (self.inner_value >= self.floor)
        if wanted is not None:
            span = (1 << self.inner[:, 3]) - 1
            keep &= wanted(self.inner[:, 1], self.inner[:, 2],
                           np.minimum(self.inner[:, 1] + span, self.nb - 1),
                           np.minimum(self.inner[:, 2] + span, self.nb - 1))
        if not keep.all():
            self.inner, self.inner_value = self.inner.compress(keep, axis=0), \
                self.inner_value[keep]
        keep = (self.leaf_value > above) & (self.leaf_value >= self.floor)
        if wanted is not None:
            keep &= wanted(self.leaves[:, 1], self.leaves[:, 2], self.leaves[:, 1],
                           self.leaves[:, 2])
        if not keep.all():
            self.leaves, self.leaf_value = self.leaves.compress(keep, axis=0), \
                self.leaf_value[keep]

    def pop(self, count, above=-np.inf, wanted=None):
        """Return (blocks, scores) of the next count blocks scoring above `above`, best first.

        wanted(ix_lo, iy_lo, ix_hi, iy_hi) → mask: the nodes spanning those block-index
        corners that may hold a block the caller wants (None: every block).
        """
        while True:
            self._drop(above, wanted)
            n_leaf = len(self.leaf_value)
            if n_leaf >= count:
                kth = np.partition(self.leaf_value, n_leaf - count)[n_leaf - count]
                grow = np.nonzero(self.inner_value > kth)[0]
            else:
                grow = top_first(self.inner_value, self.grow)
            if len(grow) == 0:
                break
            self._split(grow)
        top = top_first(self.leaf_value, count)
        y, ix, iy = self.leaves.take(top, axis=0).T
        scores = self.leaf_value[top]
        keep = np.ones(len(self.leaves), bool)
        keep[top] = False
        self.leaves, self.leaf_value = self.leaves.compress(keep, axis=0), self.leaf_value[keep]
        return (y * self.nb + ix) * self.nb + iy, scores

"""The compiled traversal behind cast_rays: the same crossings as raycast._Rays, per beam in C.

``first_stop(...)`` answers what ``raycast._Rays.first_stop`` answers, for the same inputs:
per beam the first distance >= t_start at which the ray is in a cell whose code is not
``passable`` (the cell holding the point at t_start counts, at distance t_start), inf if
none up to t_end. The crossings are the same floats (t0 + k * dt for the same k), each
entered cell is computed with the same expressions, and empty space is skipped on the same
free_skip raster, so the numpy implementation (kept as the reference, tests compare the two
beam for beam) and this kernel give equal ranges and leave the glass draws unchanged.

One beam at a time: merge the x-line and y-line crossings in order (Amanatides-Woo), and
where the current cell is far from any non-free cell jump ahead by its skip distance,
re-entering the crossing sequence at the first crossing past the jump.
"""

import math

import numba
import numpy as np

EPS_M = 1e-9                 # raycast._EPS_M: the start point is taken just past t_start
MIN_JUMP_CELLS = 2.0         # jump only when the skip saves at least this many cells


@numba.njit(cache=True, inline='always')
def _flat(ix, iy, w, h):
    ix = min(max(ix, 0), w - 1)
    iy = min(max(iy, 0), h - 1)
    return iy * w + ix


@numba.njit(cache=True, inline='always')
def _k_after(t, t0, dt):
    """Return the first k >= 0 with t0 + k * dt > t (a float, as numpy's k is)."""
    k = max(math.floor((t - t0) / dt), 0.0)
    while t0 + k * dt <= t:
        k += 1.0
    return k


@numba.njit(cache=True)
def first_stop(flat, skip, w, h, gx, gy, res, c, s, x_line0, y_line0, tx0, ty0, dtx, dty,
               idx, t_start, t_end, passable, out):
    """Fill out[j] with the first stop of beam idx[j] in [t_start[j], t_end[j]] (see above).

    skip: per-cell skip distance (m), or an empty array for none; only used when passable
    is FREE (0), as in the numpy implementation.
    """
    use_skip = skip.size > 0 and passable == 0
    min_jump = MIN_JUMP_CELLS * res
    for j in range(idx.size):
        b = idx[j]
        lo, te = t_start[j], t_end[j]
        cb, sb = c[b], s[b]
        ix = int(math.floor(gx + cb * (lo + EPS_M) / res))
        iy = int(math.floor(gy + sb * (lo + EPS_M) / res))
        cell = _flat(ix, iy, w, h)
        if flat[cell] != passable:
            out[j] = lo
            continue
        out[j] = np.inf
        if not lo < te:
            continue
        x_ok, y_ok = math.isfinite(dtx[b]), math.isfinite(dty[b])
        kx = _k_after(lo, tx0[b], dtx[b]) if x_ok else 0.0
        ky = _k_after(lo, ty0[b], dty[b]) if y_ok else 0.0
        sx = 1 if cb > 0 else -1
        sy = 1 if sb > 0 else -1
        while True:
            if use_skip:
                e = skip[cell]
                if e >= min_jump:
                    # the point at lo lies in this cell: every crossing up to lo + e enters
                    # a free cell, so the first stop is past them
                    lo = min(lo + e, te)
                    if x_ok:
                        kx = max(kx, _k_after(lo, tx0[b], dtx[b]))
                    if y_ok:
                        ky = max(ky, _k_after(lo, ty0[b], dty[b]))
            tx = tx0[b] + kx * dtx[b] if x_ok else np.inf
            ty = ty0[b] + ky * dty[b] if y_ok else np.inf
            if tx <= ty:
                t = tx
                if not t <= te:
                    break
                line = x_line0[b] + sx * int(kx)
                cx = line if sx > 0 else line - 1
                cy = int(math.floor(gy + sb * t / res))
                kx += 1.0
            else:
                t = ty
                if not t <= te:
                    break
                line = y_line0[b] + sy * int(ky)
                cy = line if sy > 0 else line - 1
                cx = int(math.floor(gx + cb * t / res))
                ky += 1.0
            cell = _flat(cx, cy, w, h)
            if flat[cell] != passable:
                out[j] = t
                break
            lo = t


def warm_up():
    """Compile (or load from numba's cache) first_stop now, with the dtypes cast_rays uses.

    The first call in a process costs 0.4-0.7 s even with a warm cache (1-2 s without):
    Scanner calls this when it is built, so no scan a node serves waits for it.
    """
    f8, i8 = np.zeros(1), np.zeros(1, np.int64)
    first_stop(np.zeros(1, np.uint8), f8, 1, 1, 0.5, 0.5, 1.0, f8 + 1.0, f8, i8, i8,
               f8, f8, f8 + 1.0, f8 + 1.0, i8, f8, f8 + 1.0, 0, np.empty(1))

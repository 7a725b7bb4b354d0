"""Vectorised ray casting on a World's occupancy raster, and a planar 360° scanner model.

Exact grid traversal (the cells a ray visits are the start cell plus one new cell at every
vertical and every horizontal grid line it crosses), computed for all beams at once: per
distance window, numpy evaluates every x-line and y-line crossing of every beam still in
flight and looks up the cell each crossing enters. The range is the distance to the first
crossing that enters a wall, so it is exact, never a sampled approximation, and no ray leaks
through a diagonal one-cell wall. Glass cells pass a beam through with a given probability
(the beam then continues past the whole panel); anything else stops it.

Empty space is skipped first (sphere tracing): a point in a cell whose square is e cells
from the nearest non-free cell's square (a Euclidean distance transform, cached on the
world) can move on almost e cells before the exact crossings are enumerated again (a window
of EXACT_WINDOW_CELLS, growing). No crossing that enters a non-free cell lies in a skipped
stretch, so the first one found is the one the full enumeration finds: the same floats
(t0 + k * dt for the same k), the same hits and glass draws, for a fraction of the work.

By default the traversal runs compiled, one beam at a time (raycast_kernel.first_stop: the
same crossings, cells and skips in numba); ``compiled=False`` runs the numpy version above,
the reference the tests and bench_raycast compare it with.
"""

import math

import numpy as np

from . import raycast_kernel

FREE, WALL, GLASS = 0, 1, 2
MAX_GLASS_CROSSINGS = 4
_EPS_M = 1e-9
SKIP_STEPS = 6              # sphere-tracing steps between two exact windows
SKIP_ROUNDS = 100
WINDOW_GROWTH = 2
EXACT_WINDOW_CELLS = 8      # exact window after skipping (the hit is usually in it)
_NO_SKIP = np.zeros(0)


def cell_codes(world):
    """Return the world's raster as uint8 codes FREE / WALL / GLASS (cached on the world)."""
    codes = getattr(world, '_raycast_codes', None)
    if codes is None or codes.shape != world.occupied.shape:
        codes = np.where(world.occupied, WALL, FREE).astype(np.uint8)
        codes[world.glass] = GLASS
        world._raycast_codes = codes
    return codes


def free_skip(world):
    """Return per cell how far (m) a beam may move from any point in it, meeting no wall.

    The distance between the cell's square and the nearest non-free cell's square: a
    non-free cell dx, dy cells away is hypot(max(|dx| - 1, 0), max(|dy| - 1, 0)) cells off,
    which is the centre distance to the non-free cells grown by one cell (3 x 3), less
    world.CLEARANCE_MARGIN_CELLS for rounding. 0 in non-free cells and next to them; it is
    World.disc_clearance (cached on the world).
    """
    # glass cells are occupied too (World keeps glass & occupied): codes != FREE is
    # world.occupied, whose clearance map the body's collision test uses as well
    return world.disc_clearance()


class _Rays:
    """Per-beam constants of the traversal, in cell units relative to the raster origin."""

    def __init__(self, world, x, y, angles, skip_empty=True, compiled=True):
        res = world.resolution
        self.compiled = compiled
        self.codes = cell_codes(world)
        self.skip = free_skip(world).ravel() if skip_empty else None
        self.flat = self.codes.ravel()
        self.h, self.w = self.codes.shape
        self.res = res
        self.gx = (x - world.origin_xy[0]) / res      # ray origin in cell units
        self.gy = (y - world.origin_xy[1]) / res
        self.c = np.cos(angles)
        self.s = np.sin(angles)
        with np.errstate(divide='ignore'):
            # distance (m) between successive crossings of x lines / y lines; inf if parallel
            self.dtx = np.where(self.c != 0, res / np.abs(self.c), np.inf)
            self.dty = np.where(self.s != 0, res / np.abs(self.s), np.inf)
        # distance to the first x line / y line crossed, and that line's index
        fx, fy = math.floor(self.gx), math.floor(self.gy)
        self.x_line0 = np.where(self.c > 0, fx + 1, fx).astype(np.int64)
        self.y_line0 = np.where(self.s > 0, fy + 1, fy).astype(np.int64)
        with np.errstate(divide='ignore', invalid='ignore'):
            self.tx0 = np.where(self.c != 0, (self.x_line0 - self.gx) * res / self.c, np.inf)
            self.ty0 = np.where(self.s != 0, (self.y_line0 - self.gy) * res / self.s, np.inf)
        self.sx = np.where(self.c > 0, 1, -1)
        self.sy = np.where(self.s > 0, 1, -1)

    def flat_index(self, ix, iy):
        """Return the flat raster index of cells (ix, iy), clipped onto the raster (in place).

        Cells outside the raster clip onto its border, which World keeps as wall (minimum
        and maximum: the same as np.clip, without its per-call overhead).
        """
        np.minimum(np.maximum(ix, 0, out=ix), self.w - 1, out=ix)
        np.minimum(np.maximum(iy, 0, out=iy), self.h - 1, out=iy)
        iy *= self.w
        iy += ix
        return iy

    def code_at(self, ix, iy):
        return self.flat[self.flat_index(np.array(ix, np.int64), np.array(iy, np.int64))]

    def cell_of_point(self, idx, t):
        px = self.gx + self.c[idx] * t / self.res
        py = self.gy + self.s[idx] * t / self.res
        return np.floor(px).astype(np.int64), np.floor(py).astype(np.int64)

    def first_stop(self, idx, t_start, t_end, passable):
        """Return per beam (of idx) the first distance >= t_start in a cell != passable.

        The cell containing the point at t_start counts too (distance t_start); inf if the
        ray stays in passable cells up to t_end.
        """
        if self.compiled:
            first = np.empty(idx.size)
            raycast_kernel.first_stop(
                self.flat, _NO_SKIP if self.skip is None else self.skip, self.w, self.h,
                self.gx, self.gy, self.res, self.c, self.s, self.x_line0, self.y_line0,
                self.tx0, self.ty0, self.dtx, self.dty, np.asarray(idx, np.int64),
                np.asarray(t_start, np.float64), np.asarray(t_end, np.float64),
                int(passable), first)
            return first
        first = np.full(idx.size, np.inf)
        ix, iy = self.cell_of_point(idx, t_start + _EPS_M)
        stop0 = self.code_at(ix, iy) != passable
        first[stop0] = t_start[stop0]
        active = np.flatnonzero(~stop0 & (t_start < t_end))
        lo = t_start.copy()
        if self.skip is not None and passable == FREE:
            return self._first_stop_skipping(idx, lo, t_end, active, first)
        window = 16 * self.res
        while active.size:
            b = idx[active]
            hi = np.minimum(lo[active] + window, t_end[active])
            n = int(math.ceil(window / self.res)) + 2
            t_hit = np.minimum(
                self._crossings(b, lo[active], hi, n, self.tx0, self.dtx, True, passable),
                self._crossings(b, lo[active], hi, n, self.ty0, self.dty, False, passable))
            found = np.isfinite(t_hit)
            first[active[found]] = t_hit[found]
            lo[active] = hi
            active = active[~found & (hi < t_end[active])]
            window = min(window * 2, 256 * self.res)
        return first

    def _first_stop_skipping(self, idx, lo, t_end, active, first):
        """first_stop's search for FREE: skip empty space, then exact windows, repeat."""
        skip, res = self.skip, self.res
        window = EXACT_WINDOW_CELLS * res
        rounds = 0
        gx, gy = self.gx, self.gy
        while active.size:
            if rounds < SKIP_ROUNDS:
                # sphere tracing, SKIP_STEPS steps of every beam in flight (0 at a wall)
                b = idx[active]
                cx, sy = self.c[b] / res, self.s[b] / res
                t, te = lo[active], t_end[active]
                for _ in range(SKIP_STEPS):
                    ix = np.floor(cx * t + gx).astype(np.int64)
                    iy = np.floor(sy * t + gy).astype(np.int64)
                    t = np.minimum(t + skip[self.flat_index(ix, iy)], te)
                lo[active] = t
            rounds += 1
            active = active[lo[active] < t_end[active]]   # free up to the end: no hit
            if not active.size:
                break
            b = idx[active]
            hi = np.minimum(lo[active] + window, t_end[active])
            n = int(math.ceil(window / res)) + 2
            t_hit = np.minimum(
                self._crossings(b, lo[active], hi, n, self.tx0, self.dtx, True, FREE),
                self._crossings(b, lo[active], hi, n, self.ty0, self.dty, False, FREE))
            found = np.isfinite(t_hit)
            first[active[found]] = t_hit[found]
            lo[active] = hi
            active = active[~found & (hi < t_end[active])]
            window = min(window * WINDOW_GROWTH, 256 * res)
        return first

    def _crossings(self, b, lo, hi, n, t0, dt, along_x, passable):
        """Return the first crossing in (lo, hi] entering a cell != passable, inf if none."""
        t0, dt = t0[b], dt[b]
        with np.errstate(invalid='ignore'):
            # a ray parallel to these lines has t0 = dt = inf: t is inf or nan, never valid
            k0 = np.where(np.isfinite(dt), np.maximum(np.floor((lo - t0) / dt), 0), 0)
            k = k0[:, None] + np.arange(n)[None, :]
            t = t0[:, None] + k * dt[:, None]
            valid = (t > lo[:, None]) & (t <= hi[:, None])
        if along_x:
            line = self.x_line0[b][:, None] + self.sx[b][:, None] * k.astype(np.int64)
            ix = np.where(self.sx[b][:, None] > 0, line, line - 1)
            iy = np.floor(self.gy + self.s[b][:, None] * np.where(valid, t, 0.0) / self.res)
            iy = iy.astype(np.int64)
        else:
            line = self.y_line0[b][:, None] + self.sy[b][:, None] * k.astype(np.int64)
            iy = np.where(self.sy[b][:, None] > 0, line, line - 1)
            ix = np.floor(self.gx + self.c[b][:, None] * np.where(valid, t, 0.0) / self.res)
            ix = ix.astype(np.int64)
        stop = valid & (self.flat[self.flat_index(ix, iy)] != passable)   # fresh ix, iy
        any_stop = stop.any(axis=1)
        out = np.full(b.size, np.inf)
        j = np.argmax(stop, axis=1)
        out[any_stop] = t[any_stop, j[any_stop]]
        return out


def cast_rays(world, x, y, world_angles_rad, max_range_m, glass_transmit_prob=0.0, rng=None,
              skip_empty=True, compiled=True):
    """Return the distance (m) to the first wall along each world-frame angle, inf if none.

    A ray that meets glass passes through it with glass_transmit_prob (drawn from rng per
    crossing, at most MAX_GLASS_CROSSINGS times) and otherwise returns from the glass.
    skip_empty=False enumerates every crossing; compiled=False runs the numpy traversal (both
    kept as references for checks and benches).
    """
    angles = np.asarray(world_angles_rad, dtype=np.float64).ravel()
    rays = _Rays(world, float(x), float(y), angles, skip_empty, compiled)
    all_idx = np.arange(angles.size)
    t_end = np.full(angles.size, float(max_range_m))
    ranges = rays.first_stop(all_idx, np.zeros(angles.size), t_end, FREE)
    if glass_transmit_prob > 0.0 and world.glass.any():
        rng = rng if rng is not None else np.random.default_rng()
        pending = all_idx[np.isfinite(ranges)]
        for _ in range(MAX_GLASS_CROSSINGS):
            if not pending.size:
                break
            ix, iy = rays.cell_of_point(pending, ranges[pending] + _EPS_M)
            pending = pending[rays.code_at(ix, iy) == GLASS]
            pending = pending[rng.random(pending.size) < glass_transmit_prob]
            if not pending.size:
                break
            # leave the panel, then look for the next obstacle beyond it
            t_out = rays.first_stop(pending, ranges[pending], t_end[pending], GLASS)
            left = np.isfinite(t_out)
            t_next = np.full(pending.size, np.inf)
            t_next[left] = rays.first_stop(pending[left], t_out[left], t_end[pending[left]],
                                           FREE)
            ranges[pending] = t_next
            pending = pending[np.isfinite(t_next)]
    ranges[ranges > max_range_m] = np.inf
    return ranges


def cast_discs(x, y, world_angles_rad, discs):
    """Return per angle the distance (m) from (x, y) to the nearest disc it hits, inf if none.

    discs: (N, 3) x, y, radius. A ray starting inside a disc hits it at distance 0.
    """
    angles = np.asarray(world_angles_rad, dtype=np.float64).ravel()
    discs = np.asarray(discs, dtype=np.float64).reshape(-1, 3)
    out = np.full(angles.size, np.inf)
    if not discs.size:
        return out
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    px, py = discs[:, 0] - x, discs[:, 1] - y
    along = c * px[None, :] + s * py[None, :]                   # (beams, discs)
    # squared distance from each disc centre to each ray's line, against the radius squared
    gap2 = discs[:, 2] ** 2 - (px * px + py * py)[None, :] + along * along
    with np.errstate(invalid='ignore'):
        half = np.sqrt(gap2)
    t = np.where(gap2 >= 0.0, along - half, np.inf)
    far = along + half
    t = np.where(t < 0.0, np.where(far >= 0.0, 0.0, np.inf), t)
    return np.min(t, axis=1, initial=np.inf)


def cast_rays_naive(world, x, y, world_angles_rad, max_range_m):
    """Per-beam Python grid traversal (Amanatides-Woo), no glass: the benchmark baseline."""
    res = world.resolution
    h, w = world.occupied.shape
    gx = (x - world.origin_xy[0]) / res
    gy = (y - world.origin_xy[1]) / res
    out = []
    for a in np.asarray(world_angles_rad, dtype=float).ravel():
        c, s = math.cos(a), math.sin(a)
        ix, iy = math.floor(gx), math.floor(gy)
        step_x, step_y = (1 if c > 0 else -1), (1 if s > 0 else -1)
        tx = ((ix + (c > 0)) - gx) * res / c if c != 0 else math.inf
        ty = ((iy + (s > 0)) - gy) * res / s if s != 0 else math.inf
        dtx = res / abs(c) if c != 0 else math.inf
        dty = res / abs(s) if s != 0 else math.inf
        t = 0.0
        r = math.inf
        while t <= max_range_m:
            if world.occupied[min(max(iy, 0), h - 1), min(max(ix, 0), w - 1)]:
                r = t
                break
            if tx <= ty:
                t, tx, ix = tx, tx + dtx, ix + step_x
            else:
                t, ty, iy = ty, ty + dty, iy + step_y
        out.append(r if r <= max_range_m else math.inf)
    return np.array(out)


class Scanner:
    """A planar 360° range scanner at a pose in a World (angles CCW from the sensor's x axis)."""

    def __init__(self, world, n_beams=720, range_min_m=0.05, range_max_m=30.0, noise_std_m=0.0,
                 dropout_prob=0.0, glass_transmit_prob=0.5, seed=0):
        if n_beams < 1:
            raise ValueError(f'n_beams must be >= 1, got {n_beams}')
        if not 0.0 <= range_min_m < range_max_m:
            raise ValueError(f'need 0 <= range_min_m < range_max_m, got {range_min_m}, '
                             f'{range_max_m}')
        for name, p in (('dropout_prob', dropout_prob),
                        ('glass_transmit_prob', glass_transmit_prob)):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {p}')
        if noise_std_m < 0:
            raise ValueError(f'noise_std_m must be >= 0, got {noise_std_m}')
        self.world = world
        self.n_beams = int(n_beams)
        self.range_min_m = float(range_min_m)
        self.range_max_m = float(range_max_m)
        self.noise_std_m = float(noise_std_m)
        self.dropout_prob = float(dropout_prob)
        self.glass_transmit_prob = float(glass_transmit_prob)
        self.rng = np.random.default_rng(seed)
        raycast_kernel.warm_up()     # the kernel's one-off load, before the first scan
        # default beams: n_beams evenly over a full turn starting at -pi (LaserScan angle_min)
        self.angles_rad = -math.pi + np.arange(self.n_beams) * (2.0 * math.pi / self.n_beams)

    def scan(self, x, y, yaw, angles_rad=None, discs=None):
        """Return ranges (m) seen from sensor pose (x, y, yaw); np.inf where nothing returns.

        discs: optional (N, 3) x, y, radius of round bodies (walking people) that a beam
        hits like a wall: each beam returns the nearer of its wall and its disc hit.
        """
        angles = self.angles_rad if angles_rad is None else np.asarray(angles_rad, dtype=float)
        ranges = cast_rays(self.world, x, y, angles + yaw, self.range_max_m,
                           self.glass_transmit_prob, self.rng)
        if discs is not None and len(discs):
            ranges = np.minimum(ranges, cast_discs(x, y, angles + yaw, discs))
        if self.noise_std_m > 0:
            finite = np.isfinite(ranges)
            ranges[finite] += self.rng.normal(0.0, self.noise_std_m, int(finite.sum()))
        if self.dropout_prob > 0:
            ranges[self.rng.random(ranges.shape) < self.dropout_prob] = np.inf
        ranges[(ranges < self.range_min_m) | (ranges > self.range_max_m)] = np.inf
        return ranges

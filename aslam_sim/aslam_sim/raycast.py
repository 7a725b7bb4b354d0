"""Vectorised ray casting on a World's occupancy raster, and a planar 360° scanner model.

All beams march together in steps of resolution/2 through the raster (in growing chunks, only
the beams still in flight), then each hit is refined to the exact distance at which the ray
enters the hit cell's square. Glass cells pass a beam through with a given probability (the
beam then continues past the whole panel); anything else stops it.
"""

import math

import numpy as np

FREE, WALL, GLASS = 0, 1, 2
MAX_GLASS_CROSSINGS = 4


def cell_codes(world):
    """Return the world's raster as uint8 codes FREE / WALL / GLASS (cached on the world)."""
    codes = getattr(world, '_raycast_codes', None)
    if codes is None or codes.shape != world.occupied.shape:
        codes = np.where(world.occupied, WALL, FREE).astype(np.uint8)
        codes[world.glass] = GLASS
        world._raycast_codes = codes
    return codes


def _march(codes, origin_xy, res, x, y, c, s, t_start, t_end, passable):
    """Return per beam the first sample distance whose cell code != passable, else inf.

    Samples are t_start + k * res / 2; cells outside the raster clip onto its border, which is
    always wall. Only beams not yet stopped are advanced in each chunk.
    """
    h, w = codes.shape
    flat = codes.ravel()
    step = 0.5 * res
    n = len(c)
    first = np.full(n, np.inf)
    active = np.flatnonzero(t_start <= t_end)
    k0 = 0
    chunk = 32
    while active.size:
        k = (k0 + np.arange(chunk)) * step
        ts = t_start[active, None] + k[None, :]
        px = (x - origin_xy[0]) / res + (c[active, None] / res) * ts
        py = (y - origin_xy[1]) / res + (s[active, None] / res) * ts
        # truncation maps (-1, 0) to cell 0 as well: harmless, the border is wall
        ix = np.clip(px.astype(np.int64), 0, w - 1)
        iy = np.clip(py.astype(np.int64), 0, h - 1)
        stop = flat[iy * w + ix] != passable
        stop &= ts <= t_end[active, None]
        hit = stop.any(axis=1)
        idx = np.argmax(stop, axis=1)
        first[active[hit]] = ts[hit, idx[hit]]
        k0 += chunk
        active = active[~hit & (t_start[active] + k0 * step <= t_end[active])]
        chunk = min(chunk * 2, 512)
    return first


def _entry_distance(origin_xy, res, x, y, c, s, t_hit):
    """Return the distance at which each ray enters the cell sampled at t_hit (slab method)."""
    px = x + c * t_hit
    py = y + s * t_hit
    cx0 = origin_xy[0] + np.floor((px - origin_xy[0]) / res) * res
    cy0 = origin_xy[1] + np.floor((py - origin_xy[1]) / res) * res
    with np.errstate(divide='ignore', invalid='ignore'):
        tx1 = (cx0 - x) / c
        tx2 = (cx0 + res - x) / c
        ty1 = (cy0 - y) / s
        ty2 = (cy0 + res - y) / s
    tx = np.where(np.abs(c) > 1e-12, np.minimum(tx1, tx2), -np.inf)
    ty = np.where(np.abs(s) > 1e-12, np.minimum(ty1, ty2), -np.inf)
    t_enter = np.maximum(tx, ty)
    # the sample lies inside the cell, so the entry is at most t_hit and at least one step back
    return np.clip(t_enter, np.maximum(t_hit - res, 0.0), t_hit)


def cast_rays(world, x, y, world_angles_rad, max_range_m, glass_transmit_prob=0.0, rng=None):
    """Return the distance (m) to the first wall along each world-frame angle, inf if none.

    A ray that meets glass passes through it with glass_transmit_prob (drawn from rng per
    crossing, at most MAX_GLASS_CROSSINGS times) and otherwise returns from the glass.
    """
    angles = np.asarray(world_angles_rad, dtype=np.float64).ravel()
    codes = cell_codes(world)
    res = world.resolution
    c, s = np.cos(angles), np.sin(angles)
    t_end = np.full(angles.shape, float(max_range_m))
    t_hit = _march(codes, world.origin_xy, res, x, y, c, s, np.zeros_like(angles), t_end, FREE)
    ranges = np.full(angles.shape, np.inf)
    hit = np.isfinite(t_hit)
    ranges[hit] = _entry_distance(world.origin_xy, res, x, y, c[hit], s[hit], t_hit[hit])
    if glass_transmit_prob <= 0.0 or not world.glass.any():
        return _limit(ranges, max_range_m)
    rng = rng if rng is not None else np.random.default_rng()
    h, w = codes.shape
    for _ in range(MAX_GLASS_CROSSINGS):
        hit_idx = np.flatnonzero(np.isfinite(t_hit))
        if not hit_idx.size:
            break
        ix, iy = _cells_at(world, x + c[hit_idx] * t_hit[hit_idx], y + s[hit_idx] * t_hit[hit_idx])
        on_glass = codes[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)] == GLASS
        through = hit_idx[on_glass]
        through = through[rng.random(through.size) < glass_transmit_prob]
        if not through.size:
            break
        # leave the panel, then look for the next obstacle beyond it
        t_out = _march(codes, world.origin_xy, res, x, y, c[through], s[through],
                       t_hit[through], t_end[through], GLASS)
        t_next = np.full(through.size, np.inf)
        left = np.isfinite(t_out)
        if left.any():
            t_next[left] = _march(codes, world.origin_xy, res, x, y, c[through][left],
                                  s[through][left], t_out[left], t_end[through][left], FREE)
        t_hit = np.full(angles.shape, np.inf)
        t_hit[through] = t_next
        new = through[np.isfinite(t_next)]
        ranges[through] = np.inf
        ranges[new] = _entry_distance(world.origin_xy, res, x, y, c[new], s[new], t_hit[new])
    return _limit(ranges, max_range_m)


def _cells_at(world, px, py):
    ix = np.floor((px - world.origin_xy[0]) / world.resolution).astype(np.int64)
    iy = np.floor((py - world.origin_xy[1]) / world.resolution).astype(np.int64)
    return ix, iy


def _limit(ranges, max_range_m):
    ranges[ranges > max_range_m] = np.inf
    return ranges


def cast_rays_naive(world, x, y, world_angles_rad, max_range_m):
    """Per-beam Python loop with the same sampling as cast_rays (benchmark baseline, no glass)."""
    res = world.resolution
    step = 0.5 * res
    h, w = world.occupied.shape
    out = []
    for a in np.asarray(world_angles_rad, dtype=float).ravel():
        c, s = math.cos(a), math.sin(a)
        r = math.inf
        k = 0
        while k * step <= max_range_m:
            t = k * step
            k += 1
            fx = (x - world.origin_xy[0]) / res + c / res * t
            fy = (y - world.origin_xy[1]) / res + s / res * t
            ix = min(max(int(fx), 0), w - 1) if fx >= 0 else 0
            iy = min(max(int(fy), 0), h - 1) if fy >= 0 else 0
            if world.occupied[iy, ix]:
                cx0 = world.origin_xy[0] + math.floor((x + c * t - world.origin_xy[0]) / res) * res
                cy0 = world.origin_xy[1] + math.floor((y + s * t - world.origin_xy[1]) / res) * res
                tx = min((cx0 - x) / c, (cx0 + res - x) / c) if abs(c) > 1e-12 else -math.inf
                ty = min((cy0 - y) / s, (cy0 + res - y) / s) if abs(s) > 1e-12 else -math.inf
                r = min(max(max(tx, ty), max(t - res, 0.0)), t)
                break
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
        # default beams: n_beams evenly over a full turn starting at -pi (LaserScan angle_min)
        self.angles_rad = -math.pi + np.arange(self.n_beams) * (2.0 * math.pi / self.n_beams)

    def scan(self, x, y, yaw, angles_rad=None):
        """Return ranges (m) seen from sensor pose (x, y, yaw); np.inf where nothing returns."""
        angles = self.angles_rad if angles_rad is None else np.asarray(angles_rad, dtype=float)
        ranges = cast_rays(self.world, x, y, angles + yaw, self.range_max_m,
                           self.glass_transmit_prob, self.rng)
        if self.noise_std_m > 0:
            finite = np.isfinite(ranges)
            ranges[finite] += self.rng.normal(0.0, self.noise_std_m, int(finite.sum()))
        if self.dropout_prob > 0:
            ranges[self.rng.random(ranges.shape) < self.dropout_prob] = np.inf
        ranges[(ranges < self.range_min_m) | (ranges > self.range_max_m)] = np.inf
        return ranges

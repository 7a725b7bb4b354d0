"""Procedural buildings for evaluation: offices, warehouses, open halls and mixes of them.

``generate(kind, seed, size=None)`` returns an aslam_sim World (0.05 m cells, closed outer
walls, glass on some walls, a free start pose) that passed ``checks.check``; the same
(kind, seed, size) always gives the same world. ``world.meta`` holds kind, seed, size, the
generator version and the figures of checks.check; ``write`` saves it as a nav2 map YAML +
PGM that World.load reads back with its start pose and meta.
"""

import math
import pathlib

import numpy as np

from aslam_sim.world import World

from . import checks, hall, mixed, office, warehouse
from .plan import Plan, Rect

GENERATOR_VERSION = 1
RESOLUTION_M = 0.05
OUTER_WALL_M = 0.3          # border ring included
MIN_SIZE_M = (10.0, 10.0)
MAX_SIZE_M = (80.0, 60.0)
MAX_ATTEMPTS = 8
START_CLEARANCE_M = (0.6, 0.45, checks.INFLATED_RADIUS_M)
KINDS = {'office': office.build, 'warehouse': warehouse.build, 'hall': hall.build,
         'mixed': mixed.build}
# per kind: (w_min, w_max), (h_min, h_max) in metres of the sizes drawn from the seed
SIZE_RANGES_M = {'office': ((12.0, 60.0), (10.0, 45.0)),
                 'warehouse': ((20.0, 80.0), (15.0, 60.0)),
                 'hall': ((10.0, 50.0), (10.0, 40.0)),
                 'mixed': ((30.0, 80.0), (20.0, 60.0))}
CIRCULATION = ('corridor', 'hall')


class WorldGenError(ValueError):
    """A kind, seed or size the generator cannot build."""


def pick_size(kind, seed):
    """Return the (width, height) in metres drawn for (kind, seed): log-uniform, 0.5 m steps."""
    rng = np.random.default_rng([GENERATOR_VERSION, list(KINDS).index(kind), int(seed), 99])
    out = []
    for lo, hi in SIZE_RANGES_M[kind]:
        v = math.exp(rng.uniform(math.log(lo), math.log(hi)))
        out.append(round(v * 2.0) / 2.0)
    return tuple(out)


def _checked_size(size):
    try:
        w, h = (float(v) for v in size)
    except (TypeError, ValueError):
        raise WorldGenError(f'size must be two numbers (width, height) in m, got {size!r}') \
            from None
    if not (MIN_SIZE_M[0] <= w <= MAX_SIZE_M[0] and MIN_SIZE_M[1] <= h <= MAX_SIZE_M[1]):
        raise WorldGenError(f'size {w:g} x {h:g} m is outside {MIN_SIZE_M[0]:g} x '
                            f'{MIN_SIZE_M[1]:g} .. {MAX_SIZE_M[0]:g} x {MAX_SIZE_M[1]:g} m')
    return w, h


def generate(kind, seed, size=None):
    """Return a checked World of this kind; deterministic for (kind, seed, size)."""
    if kind not in KINDS:
        raise WorldGenError(f'unknown kind {kind!r}; have {", ".join(KINDS)}')
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise WorldGenError(f'seed must be an integer >= 0, got {seed!r}')
    w_m, h_m = _checked_size(pick_size(kind, seed) if size is None else size)
    problems = []
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng([GENERATOR_VERSION, list(KINDS).index(kind), int(seed),
                                     attempt])
        plan = _draw(kind, w_m, h_m, rng)
        spaces = [(s.rect, s.kind) for s in plan.spaces]
        world = World(plan.occupied, RESOLUTION_M, (0.0, 0.0), start_pose=(0.0, 0.0, 0.0),
                      glass=plan.glass, name=f'{kind}_{seed}')
        world.start_pose = _start_pose(plan, world)
        problems, stats = checks.check(world, spaces)
        if not problems:
            world.meta = {'kind': kind, 'seed': int(seed), 'size_m': [w_m, h_m],
                          'generator_version': GENERATOR_VERSION, 'attempt': attempt,
                          'doors': len(plan.doors), 'loops': plan.loops(),
                          'door_width_m': _span(plan.door_widths_m()),
                          'opening_width_m': _span(plan.door_widths_m(between_halls=True)),
                          **stats}
            return world
    raise WorldGenError(f'{kind} seed {seed} size {w_m:g} x {h_m:g} m: no valid building in '
                        f'{MAX_ATTEMPTS} attempts; last: {"; ".join(problems)}')


def _span(values):
    """Return [min, max] of values, [] if there are none."""
    return [min(values), max(values)] if values else []


def _draw(kind, w_m, h_m, rng):
    """Draw one building (spaces, doors, then furnishing) on a new Plan; return the Plan."""
    plan = Plan(int(round(w_m / RESOLUTION_M)), int(round(h_m / RESOLUTION_M)), RESOLUTION_M,
                rng)
    b = plan.cells(OUTER_WALL_M)
    h, w = plan.occupied.shape
    furnishing = KINDS[kind](plan, Rect(b, b, w - b, h - b))
    plan.connect_all()
    for furnish in furnishing:
        furnish()
    return plan


def _start_pose(plan, world):
    """Return a random pose in a corridor or hall with room around it (rooms if none)."""
    clearance = world.clearance_m()
    mask = np.zeros_like(plan.occupied)
    for s in plan.spaces:
        if s.kind in CIRCULATION:
            mask[s.rect.slices] = True
    if not mask.any():
        mask[:] = True
    for need in START_CLEARANCE_M:
        iys, ixs = np.nonzero(mask & (clearance >= need))
        if len(ixs):
            break
    else:
        iys, ixs = np.nonzero(clearance == clearance.max())
    k = int(plan.rng.integers(len(ixs)))
    x, y = world.cell_center(ixs[k], iys[k])
    yaw = round(float(plan.rng.uniform(-math.pi, math.pi)), 4)
    return (round(float(x), 4), round(float(y), 4), yaw)


def write(world, out_dir, name):
    """Save world as <out_dir>/<name>.yaml + .pgm (+ _glass map); return the YAML path."""
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return world.save_yaml(out_dir / f'{name}.yaml')

"""Office floors: corridors that split the floor recursively, rooms off them, some glass.

A region longer than a block gets a corridor across it; each corridor opens into the
corridor its first end meets and, with LOOP_PROB, into the one at its other end too (a loop),
else it stops at a wall (a dead end). Blocks are split into rooms by walls (binary space
partition); some stay one open-plan room. Doors (0.8-1.2 m) come from Plan.connect_all:
rooms open onto corridors first, then onto each other. Some corridor walls are glass.
"""

from .plan import Rect

WALL_M = 0.15
CORRIDOR_M = (1.5, 2.4)
BLOCK_M = (9.0, 15.0)        # a region longer than this gets a corridor
ROOM_MIN_M = 2.6
ROOM_MAX_M = (3.5, 6.5)
LOOP_PROB = 0.6
OPEN_PLAN_PROB = 0.15
GLASS_PROB = 0.2
EXTRA_CORRIDOR_DOOR_PROB = 0.6


def build(plan, rect, zone='office'):
    """Lay out an office in rect (cells, inside the outer walls); return deferred furnishing."""
    rng = plan.rng
    t = plan.cells(WALL_M)
    leaves = []
    _split_corridors(plan, rect, t, zone, leaves, first=True)
    rooms = []
    for leaf in leaves:
        if rng.random() < OPEN_PLAN_PROB and leaf.w * leaf.h * plan.resolution ** 2 < 150.0:
            rooms.append(plan.add_space(leaf, 'room', zone))
        else:
            _split_rooms(plan, leaf, t, zone, rooms)
    corridors = [i for i, s in enumerate(plan.spaces) if s.zone == zone and s.kind == 'corridor']
    door = (plan.cells(1.2), plan.cells(0.2))
    for r in rooms:
        for c in corridors:
            if plan.door_fits(r, c, *door) is not None:
                if rng.random() < GLASS_PROB:
                    plan.glass_wall(r, c)
                if rng.random() < EXTRA_CORRIDOR_DOOR_PROB:
                    plan.door(r, c, plan.uniform_cells(0.8, 1.2))
    return []


def _split_corridors(plan, region, t, zone, leaves, first=False):
    """Recursively put corridors across regions longer than a block; collect the blocks."""
    rng = plan.rng
    res = plan.resolution
    along_x = region.w >= region.h
    length = region.w if along_x else region.h
    width = region.h if along_x else region.w
    cw = plan.uniform_cells(*CORRIDOR_M)
    part = plan.cells(ROOM_MIN_M + 0.4)
    block = plan.uniform_cells(*BLOCK_M)
    big_enough = width * res >= 2 * ROOM_MIN_M and length >= 2 * part + cw + 2 * t
    if not big_enough or (length <= block and not first):
        leaves.append(region)
        return
    lo, hi = region.x0 if along_x else region.y0, (region.x1 if along_x else region.y1)
    p = int(rng.integers(lo + part + t, hi - part - t - cw + 1))
    # the corridor runs across the long side; its ends may open into corridors beyond
    if along_x:
        corridor = Rect(p, region.y0, p + cw, region.y1)
        ends = _open_ends(plan, corridor, t, 'y')
        sides = (Rect(region.x0, region.y0, p - t, region.y1),
                 Rect(p + cw + t, region.y0, region.x1, region.y1))
    else:
        corridor = Rect(region.x0, p, region.x1, p + cw)
        ends = _open_ends(plan, corridor, t, 'x')
        sides = (Rect(region.x0, region.y0, region.x1, p - t),
                 Rect(region.x0, p + cw + t, region.x1, region.y1))
    plan.add_space(ends, 'corridor', zone)
    for side in sides:
        _split_corridors(plan, side, t, zone, leaves)


def _open_ends(plan, corridor, t, axis):
    """Return the corridor extended through the end walls that have a corridor behind them.

    The first such end always opens; a second one opens with LOOP_PROB (else a dead end).
    """
    rng = plan.rng
    h, w = plan.occupied.shape
    c = corridor
    if axis == 'y':
        low = c.y0 - t - 1 >= 0 and not plan.occupied[c.y0 - t - 1, c.x0:c.x1].any()
        high = c.y1 + t < h and not plan.occupied[c.y1 + t, c.x0:c.x1].any()
    else:
        low = c.x0 - t - 1 >= 0 and not plan.occupied[c.y0:c.y1, c.x0 - t - 1].any()
        high = c.x1 + t < w and not plan.occupied[c.y0:c.y1, c.x1 + t].any()
    if low and high and rng.random() >= LOOP_PROB:
        if rng.random() < 0.5:
            low = False
        else:
            high = False
    x0, y0, x1, y1 = c.x0, c.y0, c.x1, c.y1
    if axis == 'y':
        y0, y1 = (y0 - t if low else y0), (y1 + t if high else y1)
    else:
        x0, x1 = (x0 - t if low else x0), (x1 + t if high else x1)
    return Rect(x0, y0, x1, y1)


def _split_rooms(plan, region, t, zone, rooms):
    """Split a block into rooms by walls (binary space partition)."""
    rng = plan.rng
    room_max = plan.uniform_cells(*ROOM_MAX_M)
    room_min = plan.cells(ROOM_MIN_M)
    along_x = region.w >= region.h
    length = region.w if along_x else region.h
    if length <= room_max or length < 2 * room_min + t:
        rooms.append(plan.add_space(region, 'room', zone))
        return
    lo = region.x0 if along_x else region.y0
    p = int(rng.integers(lo + room_min, lo + length - room_min - t + 1))
    if along_x:
        parts = (Rect(region.x0, region.y0, p, region.y1),
                 Rect(p + t, region.y0, region.x1, region.y1))
    else:
        parts = (Rect(region.x0, region.y0, region.x1, p),
                 Rect(region.x0, p + t, region.x1, region.y1))
    for part in parts:
        _split_rooms(plan, part, t, zone, rooms)

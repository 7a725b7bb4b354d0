"""Warehouses: one storage hall with rack rows, cross aisles and a loading area, offices aside.

Rack rows (single or back-to-back) run along one axis with aisles between them and cross
aisles cut through them; a perimeter aisle keeps them off the walls (and off every door); a
few aisles are closed at one end (dead ends). A loading area along one side holds pallets.
Some rack segments are open shelving, modelled as glass (a beam passes them at times). A
strip of small offices with a glass front may sit at one end.
"""

from .plan import Rect

WALL_M = 0.2
OFFICE_PROB = 0.7
OFFICE_DEPTH_M = (3.5, 5.5)
RACK_DEPTH_M = ((0.9, 1.2), (1.9, 2.4))   # single, back-to-back
AISLE_M = (1.6, 3.0)
CROSS_EVERY_M = (7.0, 15.0)
CROSS_AISLE_M = (1.8, 3.0)
PERIMETER_M = (1.6, 2.6)
LOADING_M = (4.0, 8.0)
DEAD_END_PROB = 0.15
OPEN_SHELF_PROB = 0.1
GAP_M = 0.9


def build(plan, rect, zone='warehouse'):
    """Lay out a warehouse in rect; return the furnishing (racks, pallets) to run after doors."""
    rng = plan.rng
    t = plan.cells(WALL_M)
    hall = rect
    along_x = rect.w >= rect.h
    min_hall = plan.cells(8.0)
    depth = plan.uniform_cells(*OFFICE_DEPTH_M)
    if rng.random() < OFFICE_PROB and (rect.w if along_x else rect.h) - depth - t >= min_hall:
        offices, hall = _office_strip(plan, rect, depth, t, along_x, zone)
    else:
        offices = []
    hall_index = plan.add_space(hall, 'hall', zone)
    for r in offices:
        plan.glass_wall(r, hall_index)
    return [lambda: _furnish(plan, hall, not along_x)]


def _office_strip(plan, rect, depth, t, along_x, zone):
    """Carve 1-4 small offices at the low or high end of rect; return them and the hall."""
    rng = plan.rng
    at_low = rng.random() < 0.5
    if along_x:
        strip = (Rect(rect.x0, rect.y0, rect.x0 + depth, rect.y1) if at_low
                 else Rect(rect.x1 - depth, rect.y0, rect.x1, rect.y1))
        hall = (Rect(strip.x1 + t, rect.y0, rect.x1, rect.y1) if at_low
                else Rect(rect.x0, rect.y0, strip.x0 - t, rect.y1))
        span = strip.h
    else:
        strip = (Rect(rect.x0, rect.y0, rect.x1, rect.y0 + depth) if at_low
                 else Rect(rect.x0, rect.y1 - depth, rect.x1, rect.y1))
        hall = (Rect(rect.x0, strip.y1 + t, rect.x1, rect.y1) if at_low
                else Rect(rect.x0, rect.y0, rect.x1, strip.y0 - t))
        span = strip.w
    n = int(min(4, max(1, span // plan.cells(3.5))))
    n = int(rng.integers(1, n + 1))
    edges = [(span - (n - 1) * t) * k // n + k * t for k in range(n + 1)]
    rooms = []
    for k in range(n):
        a, b = edges[k], edges[k + 1] - (t if k < n - 1 else 0)
        if along_x:
            room = Rect(strip.x0, strip.y0 + a, strip.x1, strip.y0 + b)
        else:
            room = Rect(strip.x0 + a, strip.y0, strip.x0 + b, strip.y1)
        rooms.append(plan.add_space(room, 'room', zone))
    return rooms, hall


def _furnish(plan, hall, rows_along_x):
    """Racks with aisles, cross aisles and dead ends; a loading area with pallets."""
    rng = plan.rng
    gap = plan.cells(GAP_M)
    perimeter = plan.uniform_cells(*PERIMETER_M)
    loading = plan.uniform_cells(*LOADING_M)
    zone = hall.grown(-perimeter)
    if not zone.valid():
        return
    # the loading area takes one long side of the rack zone
    low = rng.random() < 0.5
    if rows_along_x:
        load = (Rect(zone.x0, zone.y0, zone.x1, zone.y0 + loading) if low
                else Rect(zone.x0, zone.y1 - loading, zone.x1, zone.y1))
        zone = (Rect(zone.x0, load.y1, zone.x1, zone.y1) if low
                else Rect(zone.x0, zone.y0, zone.x1, load.y0))
    else:
        load = (Rect(zone.x0, zone.y0, zone.x0 + loading, zone.y1) if low
                else Rect(zone.x1 - loading, zone.y0, zone.x1, zone.y1))
        zone = (Rect(load.x1, zone.y0, zone.x1, zone.y1) if low
                else Rect(zone.x0, zone.y0, load.x0, zone.y1))
    if zone.valid():
        _racks(plan, zone, rows_along_x)
    pallet = plan.cells(1.2)
    for _ in range(int(load.w * load.h * plan.resolution ** 2 / 25.0)):
        x = int(rng.integers(load.x0, max(load.x0 + 1, load.x1 - pallet)))
        y = int(rng.integers(load.y0, max(load.y0 + 1, load.y1 - pallet)))
        plan.place_clear(Rect(x, y, x + pallet, y + plan.cells(1.0)), gap)


def _racks(plan, zone, rows_along_x):
    rng = plan.rng
    rack = plan.uniform_cells(*RACK_DEPTH_M[int(rng.random() < 0.5)])
    aisle = plan.uniform_cells(*AISLE_M)
    cross_every = plan.uniform_cells(*CROSS_EVERY_M)
    cross = plan.uniform_cells(*CROSS_AISLE_M)
    length = zone.w if rows_along_x else zone.h
    breaks = []                     # (start, end) of rack segments along a row
    a = 0
    while a < length:
        b = min(a + cross_every, length)
        if b - a >= plan.cells(2.0):
            breaks.append((a, b))
        a = b + cross
    across0, across1 = (zone.y0, zone.y1) if rows_along_x else (zone.x0, zone.x1)
    c = across0
    rows = []
    while c + rack <= across1:
        rows.append(c)
        c += rack + aisle
    for k, c in enumerate(rows):
        for a, b in breaks:
            if rows_along_x:
                r = Rect(zone.x0 + a, c, zone.x0 + b, c + rack)
            else:
                r = Rect(c, zone.y0 + a, c + rack, zone.y0 + b)
            plan.solid(r, glass=bool(rng.random() < OPEN_SHELF_PROB))
        # close the aisle above this row at one end (a dead end) now and then
        if k + 1 < len(rows) and breaks and rng.random() < DEAD_END_PROB:
            a, b = breaks[0] if rng.random() < 0.5 else breaks[-1]
            end = a if a == breaks[0][0] else b - rack
            if rows_along_x:
                plan.solid(Rect(zone.x0 + end, c + rack, zone.x0 + end + rack, rows[k + 1]))
            else:
                plan.solid(Rect(c + rack, zone.y0 + end, rows[k + 1], zone.y0 + end + rack))

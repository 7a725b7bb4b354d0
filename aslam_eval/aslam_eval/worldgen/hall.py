"""Open halls with clutter: 1-3 halls joined by wide openings, pillars, tables, partitions.

Pillars stand on a grid, tables and partitions (some of glass) are scattered. Every piece
keeps GAP_M of free floor to everything else, so the inflated robot passes around each one
and no piece closes off a corner. Halls are joined by openings 2-4 m wide.
"""

from .plan import Rect

WALL_M = 0.2
HALL_MIN_M = 8.0
PILLAR_PROB = 0.7
PILLAR_M = (0.3, 0.6)
PILLAR_SPACING_M = (4.0, 8.0)
TABLE_M = ((1.2, 2.0), (0.6, 1.0))
PARTITION_M = ((1.5, 4.0), (0.1, 0.15))
GLASS_PARTITION_PROB = 0.4
GAP_M = 0.8
CLUTTER_PER_100M2 = (3.0, 7.0)


def build(plan, rect, zone='hall'):
    """Lay out 1-3 halls in rect; return the furnishing to run after the doors."""
    rng = plan.rng
    t = plan.cells(WALL_M)
    halls = [rect]
    n = int(rng.integers(1, 4))
    for _ in range(n - 1):
        big = max(halls, key=lambda r: max(r.w, r.h))
        along_x = big.w >= big.h
        length = big.w if along_x else big.h
        least = plan.cells(HALL_MIN_M)
        if length < 2 * least + t:
            break
        halls.remove(big)
        lo = big.x0 if along_x else big.y0
        p = int(rng.integers(lo + least, lo + length - least - t + 1))
        if along_x:
            halls += [Rect(big.x0, big.y0, p, big.y1), Rect(p + t, big.y0, big.x1, big.y1)]
        else:
            halls += [Rect(big.x0, big.y0, big.x1, p), Rect(big.x0, p + t, big.x1, big.y1)]
    indices = [plan.add_space(h, 'hall', zone) for h in halls]
    for i, a in enumerate(indices):
        for b in indices[i + 1:]:
            if rng.random() < 0.3:
                plan.glass_wall(a, b)
    return [lambda h=h: furnish(plan, h) for h in halls]


def furnish(plan, hall):
    """Place pillars on a grid, then tables and partitions, each GAP_M clear of the rest."""
    rng = plan.rng
    gap = plan.cells(GAP_M)
    if rng.random() < PILLAR_PROB:
        size = plan.uniform_cells(*PILLAR_M)
        step = plan.uniform_cells(*PILLAR_SPACING_M)
        for y in range(hall.y0 + step // 2, hall.y1 - size, step):
            for x in range(hall.x0 + step // 2, hall.x1 - size, step):
                plan.place_clear(Rect(x, y, x + size, y + size), gap)
    area_m2 = hall.w * hall.h * plan.resolution ** 2
    count = int(area_m2 / 100.0 * rng.uniform(*CLUTTER_PER_100M2))
    for _ in range(count):
        if rng.random() < 0.6:
            (l0, l1), (w0, w1) = TABLE_M
            glass = False
        else:
            (l0, l1), (w0, w1) = PARTITION_M
            glass = bool(rng.random() < GLASS_PARTITION_PROB)
        a, b = plan.uniform_cells(l0, l1), plan.uniform_cells(w0, w1)
        if rng.random() < 0.5:
            a, b = b, a
        if hall.w <= a + 2 * gap or hall.h <= b + 2 * gap:
            continue
        x = int(rng.integers(hall.x0 + gap, hall.x1 - gap - a))
        y = int(rng.integers(hall.y0 + gap, hall.y1 - gap - b))
        plan.place_clear(Rect(x, y, x + a, y + b), gap, glass=glass)

"""Mixed buildings: 2-3 zones side by side, each an office, a warehouse or a hall.

The zones share walls; Plan.connect_all then cuts the doors between them like any other, so
the office corridors, the storage hall and the open halls form one building.
"""

from . import hall, office, warehouse
from .plan import Rect

WALL_M = 0.2
ZONE_MIN_M = 8.0
ZONE_KINDS = (('office', office.build), ('warehouse', warehouse.build), ('hall', hall.build))


def build(plan, rect, zone='mixed'):
    """Split rect into zones along its long side and build each; return their furnishing."""
    rng = plan.rng
    t = plan.cells(WALL_M)
    along_x = rect.w >= rect.h
    length = rect.w if along_x else rect.h
    least = plan.cells(ZONE_MIN_M)
    n = int(max(1, min(3, (length + t) // (least + t))))
    n = int(rng.integers(min(2, n), n + 1))
    # cut points at random, each zone at least ZONE_MIN_M long
    slack = length - n * least - (n - 1) * t
    extra = sorted(int(v) for v in rng.integers(0, slack + 1, size=n - 1))
    lo = rect.x0 if along_x else rect.y0
    zones, start = [], lo
    for k in range(n):
        end = (lo + (k + 1) * least + k * t + extra[k]) if k < n - 1 else lo + length
        zones.append((start, end))
        start = end + t
    # every kind at most once
    kinds = [ZONE_KINDS[i] for i in rng.permutation(len(ZONE_KINDS))[:n]]
    furnishing = []
    for k, ((a, b), (name, build_zone)) in enumerate(zip(zones, kinds)):
        sub = Rect(a, rect.y0, b, rect.y1) if along_x else Rect(rect.x0, a, rect.x1, b)
        furnishing += build_zone(plan, sub, zone=f'{name}{k}')
    return furnishing

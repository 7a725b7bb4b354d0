"""A building being drawn on a raster: named free spaces, walls between them, doors, clutter.

Everything is in cells (``Rect`` is half-open, ``x`` = column, ``y`` = row with row 0 at the
lowest y). The raster starts solid; ``add_space`` carves a room, corridor or hall and the wall
left between two spaces is what ``door`` cuts through. A union-find over the spaces tracks
which ones are joined (touching spaces, doors), so ``connect_all`` can add the doors that make
the building one piece. Clutter (``place_clear``) only goes where it leaves a gap around it.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Rect:
    """Cells x0 <= x < x1, y0 <= y < y1."""

    x0: int
    y0: int
    x1: int
    y1: int

    @property
    def w(self):
        return self.x1 - self.x0

    @property
    def h(self):
        return self.y1 - self.y0

    @property
    def slices(self):
        """Return the (rows, columns) slices of this rect for indexing a raster."""
        return slice(self.y0, self.y1), slice(self.x0, self.x1)

    def grown(self, n):
        return Rect(self.x0 - n, self.y0 - n, self.x1 + n, self.y1 + n)

    def valid(self):
        return self.x1 > self.x0 and self.y1 > self.y0


@dataclass
class Space:
    """A free rectangle of the building: kind is 'room', 'corridor', 'hall' or 'aisle'."""

    rect: Rect
    kind: str
    zone: str = ''


class Plan:
    """The raster, its spaces and their connections (see the module docstring)."""

    def __init__(self, w_cells, h_cells, resolution_m, rng):
        self.occupied = np.ones((h_cells, w_cells), dtype=bool)
        self.glass = np.zeros((h_cells, w_cells), dtype=bool)
        self.resolution = float(resolution_m)
        self.rng = rng
        self.spaces = []
        self.doors = []            # (space a, space b, Rect of the opening)
        self.joins = 0             # pairs of spaces joined by touching (no door between)
        self._parent = []

    def cells(self, metres):
        """Return a length in whole cells (at least 1)."""
        return max(1, int(round(metres / self.resolution)))

    def uniform_cells(self, lo_m, hi_m):
        """Return a random length in cells, uniform in [lo_m, hi_m]."""
        return self.cells(self.rng.uniform(lo_m, hi_m))

    # ---- union-find ---------------------------------------------------------------------

    def find(self, i):
        while self._parent[i] != i:
            self._parent[i] = self._parent[self._parent[i]]
            i = self._parent[i]
        return i

    def union(self, a, b):
        self._parent[self.find(a)] = self.find(b)

    # ---- drawing ------------------------------------------------------------------------

    def add_space(self, rect, kind, zone='', open_min_cells=None):
        """Carve rect free; join it to the spaces it overlaps or touches along >= a door."""
        open_min = self.cells(0.8) if open_min_cells is None else open_min_cells
        self.occupied[rect.slices] = False
        self.glass[rect.slices] = False
        index = len(self.spaces)
        self.spaces.append(Space(rect, kind, zone))
        self._parent.append(index)
        for j, other in enumerate(self.spaces[:-1]):
            o = other.rect
            ox = min(rect.x1, o.x1) - max(rect.x0, o.x0)
            oy = min(rect.y1, o.y1) - max(rect.y0, o.y0)
            if ox >= 0 and oy >= 0 and max(ox, oy) >= open_min:
                self.union(index, j)
                self.joins += 1
        return index

    def solid(self, rect, glass=False):
        """Fill rect as wall (glass walls return a beam only sometimes; see aslam_sim.raycast)."""
        self.occupied[rect.slices] = True
        self.glass[rect.slices] = glass

    def place_clear(self, rect, gap_cells, glass=False):
        """Fill rect if it and a gap_cells margin around it are free; return whether it did."""
        g = rect.grown(gap_cells)
        h, w = self.occupied.shape
        if g.x0 < 0 or g.y0 < 0 or g.x1 > w or g.y1 > h or self.occupied[g.slices].any():
            return False
        self.solid(rect, glass)
        return True

    # ---- walls and doors ----------------------------------------------------------------

    def shared_wall(self, a, b, max_wall_cells=8):
        """Return (axis, wall Rect) of the pure wall between spaces a and b, or None.

        axis 'x' means a and b sit side by side in x (the wall is vertical). The wall Rect
        spans the whole overlap of their extents; None unless every cell of it is wall.
        """
        ra, rb = self.spaces[a].rect, self.spaces[b].rect
        if ra.x1 > rb.x1:
            ra, rb = rb, ra
        lo_y, hi_y = max(ra.y0, rb.y0), min(ra.y1, rb.y1)
        if 0 < rb.x0 - ra.x1 <= max_wall_cells and hi_y > lo_y:
            wall = Rect(ra.x1, lo_y, rb.x0, hi_y)
            if self.occupied[wall.slices].all():
                return 'x', wall
        ra, rb = self.spaces[a].rect, self.spaces[b].rect
        if ra.y1 > rb.y1:
            ra, rb = rb, ra
        lo_x, hi_x = max(ra.x0, rb.x0), min(ra.x1, rb.x1)
        if 0 < rb.y0 - ra.y1 <= max_wall_cells and hi_x > lo_x:
            wall = Rect(lo_x, ra.y1, hi_x, rb.y0)
            if self.occupied[wall.slices].all():
                return 'y', wall
        return None

    def door_fits(self, a, b, width_cells, corner_cells):
        """Return the shared wall if a door of width_cells fits corner_cells from its ends."""
        shared = self.shared_wall(a, b)
        if shared is None:
            return None
        axis, wall = shared
        length = wall.h if axis == 'x' else wall.w
        return shared if length >= width_cells + 2 * corner_cells else None

    def door(self, a, b, width_cells, corner_cells=None):
        """Cut a door of width_cells through the wall between a and b; False if none fits."""
        corner = self.cells(0.2) if corner_cells is None else corner_cells
        shared = self.door_fits(a, b, width_cells, corner)
        if shared is None:
            return False
        axis, wall = shared
        if axis == 'x':
            p = int(self.rng.integers(wall.y0 + corner, wall.y1 - corner - width_cells + 1))
            opening = Rect(wall.x0, p, wall.x1, p + width_cells)
        else:
            p = int(self.rng.integers(wall.x0 + corner, wall.x1 - corner - width_cells + 1))
            opening = Rect(p, wall.y0, p + width_cells, wall.y1)
        self.occupied[opening.slices] = False
        self.glass[opening.slices] = False
        self.doors.append((a, b, opening))
        self.union(a, b)
        return True

    def glass_wall(self, a, b):
        """Make the wall between a and b glass (doors cut later stay open)."""
        shared = self.shared_wall(a, b)
        if shared is not None:
            self.glass[shared[1].slices] = True

    def neighbours(self, min_cells, max_wall_cells=8):
        """Return the pairs (a, b), a < b, whose shared wall is at least min_cells long."""
        if len(self.spaces) < 2:
            return []
        r = np.array([(s.rect.x0, s.rect.y0, s.rect.x1, s.rect.y1) for s in self.spaces])
        x0, y0, x1, y1 = (r[:, k] for k in range(4))
        # gaps and overlaps of every pair, both orders: a quick filter before shared_wall
        gap_x = np.maximum(x0[None, :] - x1[:, None], x0[:, None] - x1[None, :])
        gap_y = np.maximum(y0[None, :] - y1[:, None], y0[:, None] - y1[None, :])
        over_x = np.minimum(x1[:, None], x1[None, :]) - np.maximum(x0[:, None], x0[None, :])
        over_y = np.minimum(y1[:, None], y1[None, :]) - np.maximum(y0[:, None], y0[None, :])
        near = (((gap_x > 0) & (gap_x <= max_wall_cells) & (over_y >= min_cells))
                | ((gap_y > 0) & (gap_y <= max_wall_cells) & (over_x >= min_cells)))
        pairs = []
        for a, b in zip(*np.nonzero(np.triu(near, 1))):
            if self.door_fits(int(a), int(b), min_cells, 0) is not None:
                pairs.append((int(a), int(b)))
        return pairs

    def connect_all(self, door_width_m=(0.8, 1.2), open_width_m=(2.0, 4.0), extra_prob=0.1,
                    pairs=None):
        """Add doors until every space is joined; then extra doors with extra_prob (loops).

        Pairs with a corridor, hall or aisle come first, so rooms open onto circulation
        before onto each other. Between two halls the opening is wide (open_width_m).
        """
        pairs = self.neighbours(self.cells(door_width_m[1]) + 2 * self.cells(0.2)) \
            if pairs is None else pairs
        order = self.rng.permutation(len(pairs))
        rank = {'room': 1}
        ranked = sorted((pairs[k] for k in order),
                        key=lambda p: rank.get(self.spaces[p[0]].kind, 0)
                        + rank.get(self.spaces[p[1]].kind, 0))
        joined = set()
        for a, b in ranked:
            if self.find(a) != self.find(b) and self._door_between(a, b, door_width_m,
                                                                   open_width_m):
                joined.add((a, b))
        for a, b in ranked:
            if (a, b) not in joined and self.rng.random() < extra_prob:
                self._door_between(a, b, door_width_m, open_width_m)

    def _door_between(self, a, b, door_width_m, open_width_m):
        wide = self.spaces[a].kind == self.spaces[b].kind == 'hall'
        lo, hi = open_width_m if wide else door_width_m
        for width in (self.uniform_cells(lo, hi), self.cells(lo)):
            if self.door(a, b, width):
                return True
        return False

    def components(self):
        """Return the number of separate groups of spaces."""
        return len({self.find(i) for i in range(len(self.spaces))})

    def loops(self):
        """Return the independent cycles of the space graph (edges - nodes + components)."""
        return len(self.doors) + self.joins - len(self.spaces) + self.components()

    def door_widths_m(self, between_halls=False):
        """Return the widths (m) of the doors (or, between_halls, of the hall openings)."""
        out = []
        for a, b, r in self.doors:
            halls = self.spaces[a].kind == self.spaces[b].kind == 'hall'
            if halls == between_halls:
                out.append(round(max(r.w, r.h) * self.resolution, 3))   # along the wall
        return out

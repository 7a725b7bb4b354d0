"""Built-in worlds, drawn procedurally with numpy at 0.05 m/cell.

- ``paper_corridor``: modelled on the test site of Mihálik et al. 2022: a straight 31 m x 2.5 m
  corridor (free y in [-0.5, 2.0] for x in [-1, 30]) with office doorways (0.9 m) into side
  rooms above and below, 8.8 m x 31.3 m overall, glass panels and plant pots. Start (0, 0)
  facing +x; area of interest x in [0, 30], y in [-0.5, 2.0], as in the paper.
- ``small_rooms``: 8 m x 6 m, three rooms joined by 1.1 m doorways; the CI end-to-end world.

Each builder returns a WorldSpec; aslam_sim.world.World turns it into a World.
"""

from dataclasses import dataclass

import numpy as np

RESOLUTION_M = 0.05


@dataclass
class WorldSpec:
    occupied: np.ndarray
    glass: np.ndarray
    resolution: float
    origin_xy: tuple
    start_pose: tuple
    aoi: tuple


class Canvas:
    """A raster being drawn: rectangles and discs in world metres, solid by default."""

    def __init__(self, x_min, x_max, y_min, y_max, resolution=RESOLUTION_M):
        self.resolution = resolution
        self.origin_xy = (x_min, y_min)
        w = int(round((x_max - x_min) / resolution))
        h = int(round((y_max - y_min) / resolution))
        self.occupied = np.ones((h, w), dtype=bool)
        self.glass = np.zeros((h, w), dtype=bool)
        self.xs = x_min + (np.arange(w) + 0.5) * resolution
        self.ys = y_min + (np.arange(h) + 0.5) * resolution

    def _rect(self, x0, x1, y0, y1):
        in_x = (self.xs > x0) & (self.xs < x1)
        in_y = (self.ys > y0) & (self.ys < y1)
        return in_y[:, None] & in_x[None, :]

    def free(self, x0, x1, y0, y1):
        """Carve free space (cells whose centres are inside the rectangle)."""
        mask = self._rect(x0, x1, y0, y1)
        self.occupied[mask] = False
        self.glass[mask] = False

    def wall(self, x0, x1, y0, y1, glass=False):
        """Draw a solid (or glass) rectangle."""
        mask = self._rect(x0, x1, y0, y1)
        self.occupied[mask] = True
        self.glass[mask] = glass

    def disc(self, cx, cy, radius):
        """Draw a round solid obstacle (a plant pot)."""
        mask = ((self.xs[None, :] - cx) ** 2 + (self.ys[:, None] - cy) ** 2) <= radius ** 2
        self.occupied[mask] = True

    def spec(self, start_pose, aoi):
        return WorldSpec(self.occupied, self.glass, self.resolution, self.origin_xy,
                         tuple(start_pose), tuple(aoi))


# paper_corridor geometry (metres)
CORRIDOR_X = (-1.0, 30.0)
CORRIDOR_Y = (-0.5, 2.0)
WALL_M = 0.15
PARTITION_M = 0.10
ROOM_DEPTH_M = 2.85
DOOR_M = 0.9
UPPER_ROOM_EDGES = (-1.0, 3.0, 7.0, 11.0, 15.0, 19.0, 23.0, 27.0, 30.0)
LOWER_ROOM_EDGES = (-1.0, 4.0, 9.0, 14.5, 20.0, 25.0, 30.0)
POT_RADIUS_M = 0.18
UPPER_POTS_X = (5.5, 13.0, 21.0, 29.2)
LOWER_POTS_X = (4.6, 16.5, 22.0)


def upper_doors():
    """Return the (x0, x1) spans of the doorways in the corridor's upper wall."""
    return [(x0 + 0.5, x0 + 0.5 + DOOR_M) for x0 in UPPER_ROOM_EDGES[:-1]]


def lower_doors():
    """Return the (x0, x1) spans of the doorways in the corridor's lower wall."""
    return [(x1 - 1.5, x1 - 1.5 + DOOR_M) for x1 in LOWER_ROOM_EDGES[1:]]


def paper_corridor():
    """Draw the paper-like office corridor (see the module docstring)."""
    cx0, cx1 = CORRIDOR_X
    cy0, cy1 = CORRIDOR_Y
    upper_y = (cy1 + WALL_M, cy1 + WALL_M + ROOM_DEPTH_M)
    lower_y = (cy0 - WALL_M - ROOM_DEPTH_M, cy0 - WALL_M)
    margin = 0.1
    c = Canvas(cx0 - WALL_M - margin, cx1 + WALL_M + margin,
               lower_y[0] - WALL_M - margin, upper_y[1] + WALL_M + margin)
    c.free(cx0, cx1, cy0, cy1)
    c.free(cx0, cx1, *upper_y)
    c.free(cx0, cx1, *lower_y)
    half = PARTITION_M / 2
    for x in UPPER_ROOM_EDGES[1:-1]:
        c.wall(x - half, x + half, *upper_y)
    for x in LOWER_ROOM_EDGES[1:-1]:
        c.wall(x - half, x + half, *lower_y)
    for x0, x1 in upper_doors():
        c.free(x0, x1, cy1 - 0.01, upper_y[0] + 0.01)
    for x0, x1 in lower_doors():
        c.free(x0, x1, lower_y[1] - 0.01, cy0 + 0.01)
    # desks against the rooms' far walls give the scan matcher structure to hold on to
    for x0, x1 in zip(UPPER_ROOM_EDGES[:-1], UPPER_ROOM_EDGES[1:]):
        c.wall(x0 + 1.8, min(x0 + 3.0, x1), upper_y[1] - 0.7, upper_y[1])
    for x0 in LOWER_ROOM_EDGES[:-1]:
        c.wall(x0 + 0.6, x0 + 1.8, lower_y[0], lower_y[0] + 0.7)
    # glass: two panels in the corridor walls, one glass partition between upper rooms
    c.wall(10.0, 12.5, cy0 - WALL_M, cy0, glass=True)
    c.wall(17.0, 18.7, cy1, cy1 + WALL_M, glass=True)
    c.wall(23.0 - half, 23.0 + half, upper_y[0] + 0.45, upper_y[1] - 0.4, glass=True)
    # plant pots stand against the corridor walls, never opposite each other
    for x in UPPER_POTS_X:
        c.disc(x, cy1 - POT_RADIUS_M - 0.04, POT_RADIUS_M)
    for x in LOWER_POTS_X:
        c.disc(x, cy0 + POT_RADIUS_M + 0.04, POT_RADIUS_M)
    return c.spec(start_pose=(0.0, 0.0, 0.0), aoi=(0.0, 30.0, cy0, cy1))


def small_rooms():
    """Draw three rooms in 8 m x 6 m, joined by 1.1 m doorways; start near a corner."""
    wall = 0.1
    c = Canvas(-wall - 0.1, 8.0 + wall + 0.1, -wall - 0.1, 6.0 + wall + 0.1)
    c.free(0.0, 8.0, 0.0, 6.0)
    c.wall(3.95, 4.05, 0.0, 6.0)              # left room | right rooms
    c.wall(4.0, 8.0, 2.95, 3.05)              # lower right | upper right
    c.free(3.9, 4.1, 1.0, 2.1)                # door left → lower right
    c.free(3.9, 4.1, 4.2, 5.3)                # door left → upper right
    c.free(5.5, 6.6, 2.9, 3.1)                # door lower right → upper right
    c.wall(1.7, 2.3, 3.7, 4.3)                # a cabinet in the left room
    c.wall(7.2, 8.0, 0.0, 0.8)                # a shelf in the lower right corner
    return c.spec(start_pose=(0.6, 0.6, 0.0), aoi=(0.0, 8.0, 0.0, 6.0))


BUILTIN = {
    'paper_corridor': paper_corridor,
    'small_rooms': small_rooms,
}

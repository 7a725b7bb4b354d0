"""The simulator's ground truth: an occupancy raster with glass cells, a start pose and an AOI.

``occupied[iy, ix]`` has ``iy = 0`` at the lowest y (nav_msgs/OccupancyGrid order, image rows
already flipped); cell (ix, iy) spans ``origin + [ix, ix + 1) * resolution`` (and likewise in y).
The outermost ring of cells is always wall, so nothing leaves the raster.
"""

import math
import pathlib

import numpy as np
from scipy import ndimage

from aslam_common import map_io

from . import worlds

CLEARANCE_MARGIN_CELLS = 0.05   # disc_clearance is kept this far inside the exact distance

DEFAULT_ROBOT_RADIUS_M = 0.25
HALF_DIAGONAL = math.sqrt(0.5)   # in cells


def _disc_key(start_xy, robot_radius_m):
    """Return the cache key of a robot disc's start and radius (mm / 0.1 mm rounding)."""
    return round(start_xy[0], 3), round(start_xy[1], 3), round(robot_radius_m, 4)


def _numbers(value, size):
    """Return True if value is a list of size finite numbers (a YAML list, bools excluded)."""
    return (isinstance(value, list) and len(value) == size
            and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v) for v in value))


class WorldError(ValueError):
    """A world that cannot be loaded or built."""


class World:
    """Occupancy ground truth of a simulated building (see the module docstring for layout)."""

    def __init__(self, occupied, resolution, origin_xy, start_pose=None, aoi=None, glass=None,
                 name='world'):
        occupied = np.array(occupied, dtype=bool)
        if occupied.ndim != 2 or min(occupied.shape) < 3:
            raise WorldError(f'occupied must be a 2-D raster >= 3x3, got {occupied.shape}')
        if not resolution > 0:
            raise WorldError(f'resolution must be > 0, got {resolution}')
        occupied[0, :] = occupied[-1, :] = occupied[:, 0] = occupied[:, -1] = True
        glass = np.zeros_like(occupied) if glass is None else np.array(glass, dtype=bool)
        if glass.shape != occupied.shape:
            raise WorldError('glass must have the shape of occupied')
        self.occupied = occupied
        self.glass = glass & occupied
        self.resolution = float(resolution)
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        self.name = str(name)
        self.meta = {}          # free-form facts about the world (a generator's kind, seed...)
        self.aoi = tuple(float(v) for v in aoi) if aoi is not None else self.bounds()
        self._clearance_cells = None
        self._reachable_cache = {}
        self._floor_cache = {}
        self.start_pose = (tuple(float(v) for v in start_pose) if start_pose is not None
                           else self._default_start_pose())

    # ---- construction -------------------------------------------------------------------

    @classmethod
    def load(cls, name_or_yaml_path):
        """Return a built-in world by name, or a world read from a nav2 map YAML path."""
        text = str(name_or_yaml_path)
        if text in worlds.BUILTIN:
            return cls.builtin(text)
        if text.endswith(('.yaml', '.yml')) or pathlib.Path(text).is_file():
            return cls.from_yaml(text)
        raise WorldError(f'unknown world {text!r}: not a built-in '
                         f'({", ".join(sorted(worlds.BUILTIN))}) nor a map yaml file')

    @classmethod
    def builtin(cls, name):
        """Return one of the procedurally drawn worlds in aslam_sim.worlds."""
        if name not in worlds.BUILTIN:
            raise WorldError(f'no built-in world {name!r}; have {sorted(worlds.BUILTIN)}')
        spec = worlds.BUILTIN[name]()
        return cls(spec.occupied, spec.resolution, spec.origin_xy, spec.start_pose, spec.aoi,
                   spec.glass, name)

    @classmethod
    def from_yaml(cls, path):
        """Read a nav2 map; unknown (between-threshold) cells count as wall for ground truth.

        Optional extra keys written by save_yaml: ``aslam_start_pose``, ``aslam_aoi``,
        ``aslam_glass_map`` (a second map yaml whose occupied cells are glass), ``aslam_meta``
        (a mapping, read into ``meta``).
        """
        path = pathlib.Path(path)
        try:
            m = map_io.load_map(path)
        except map_io.MapFormatError as exc:
            raise WorldError(str(exc)) from exc
        glass = None
        glass_ref = m.extra.get('aslam_glass_map')
        if glass_ref is not None and not isinstance(glass_ref, str):
            raise WorldError(f'{path}: aslam_glass_map must be a map yaml file name, got '
                             f'{glass_ref!r}')
        if glass_ref:
            glass_path = pathlib.Path(glass_ref)
            if not glass_path.is_absolute():
                glass_path = path.parent / glass_path
            try:
                glass = map_io.load_map(glass_path).data == map_io.OCCUPIED
            except map_io.MapFormatError as exc:
                raise WorldError(f'{path}: glass map: {exc}') from exc
            if glass.shape != m.data.shape:
                raise WorldError(f'{path}: glass map shape {glass.shape} != {m.data.shape}')
        start = m.extra.get('aslam_start_pose')
        aoi = m.extra.get('aslam_aoi')
        for key, value, size in (('aslam_start_pose', start, 3), ('aslam_aoi', aoi, 4)):
            if value is not None and not _numbers(value, size):
                raise WorldError(f'{path}: {key} must be a list of {size} finite numbers, '
                                 f'got {value!r}')
        if aoi is not None and not (aoi[0] < aoi[1] and aoi[2] < aoi[3]):
            raise WorldError(f'{path}: aslam_aoi must be [x_min, x_max, y_min, y_max] with '
                             f'min < max, got {aoi!r}')
        meta = m.extra.get('aslam_meta') or {}
        if not isinstance(meta, dict):
            raise WorldError(f'{path}: aslam_meta must be a mapping')
        world = cls(m.data != map_io.FREE, m.resolution, m.origin_xy, start, aoi, glass,
                    str(m.extra.get('aslam_name', path.stem)))
        world.meta = meta
        return world

    def save_yaml(self, path):
        """Write the world as a nav2 map (+ glass map); World.from_yaml reads it back exactly."""
        path = pathlib.Path(path)
        prefix = path.with_suffix('') if path.suffix in ('.yaml', '.yml') else path
        extra = {'aslam_name': self.name,
                 'aslam_start_pose': [float(v) for v in self.start_pose],
                 'aslam_aoi': [float(v) for v in self.aoi]}
        if self.glass.any():
            glass_prefix = prefix.with_name(prefix.name + '_glass')
            map_io.save_map(glass_prefix, np.where(self.glass, 100, 0).astype(np.int8),
                            self.resolution, self.origin_xy)
            extra['aslam_glass_map'] = glass_prefix.name + '.yaml'
        if self.meta:
            extra['aslam_meta'] = dict(self.meta)
        data = np.where(self.occupied, map_io.OCCUPIED, map_io.FREE).astype(np.int8)
        return map_io.save_map(prefix, data, self.resolution, self.origin_xy, extra=extra)

    # ---- geometry -------------------------------------------------------------------------

    @property
    def shape(self):
        return self.occupied.shape

    def bounds(self):
        """Return (x_min, x_max, y_min, y_max) of the raster in metres."""
        h, w = self.occupied.shape
        x0, y0 = self.origin_xy
        return (x0, x0 + w * self.resolution, y0, y0 + h * self.resolution)

    def world_to_cell(self, x, y):
        """Return integer (ix, iy) of the cells containing world points (vectorised, unclipped)."""
        ix = np.floor((np.asarray(x, dtype=float) - self.origin_xy[0]) / self.resolution)
        iy = np.floor((np.asarray(y, dtype=float) - self.origin_xy[1]) / self.resolution)
        return ix.astype(np.int64), iy.astype(np.int64)

    def cell_center(self, ix, iy):
        """Return world (x, y) of cell centres (vectorised)."""
        x = self.origin_xy[0] + (np.asarray(ix) + 0.5) * self.resolution
        y = self.origin_xy[1] + (np.asarray(iy) + 0.5) * self.resolution
        return x, y

    def in_bounds(self, ix, iy):
        h, w = self.occupied.shape
        ix, iy = np.asarray(ix), np.asarray(iy)
        return (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)

    def is_occupied_at(self, x, y):
        """Return True where world points fall on a wall (or outside the raster)."""
        ix, iy = self.world_to_cell(x, y)
        inside = self.in_bounds(ix, iy)
        h, w = self.occupied.shape
        hit = self.occupied[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)]
        return np.where(inside, hit, True)

    def disc_clearance(self):
        """Return per cell a distance (m) within which no occupied cell lies, from any point in it.

        The distance between the cell's square and the nearest occupied cell's square (the
        centre distance to the occupied cells grown by one cell, as raycast.free_skip does),
        less CLEARANCE_MARGIN_CELLS for rounding; cached. A disc of radius below it, centred
        in the cell, touches no occupied cell: is_free_disc's shortcut.
        """
        clear = getattr(self, '_disc_clearance', None)
        if clear is None or clear.shape != self.occupied.shape:
            blocked = np.pad(self.occupied, 2, constant_values=True)
            grown = ndimage.binary_dilation(blocked, np.ones((3, 3), bool))
            edt = ndimage.distance_transform_edt(~grown)[2:-2, 2:-2]
            clear = np.maximum(edt - CLEARANCE_MARGIN_CELLS, 0.0) * self.resolution
            self._disc_clearance = clear
        return clear

    def is_free_disc(self, x, y, radius_m):
        """Return True if a disc at (x, y) touches no occupied cell (exact square-disc test)."""
        res = self.resolution
        # the scalar form of world_to_cell (the same floats, without numpy's per-call cost)
        ix = math.floor((float(x) - self.origin_xy[0]) / res)
        iy = math.floor((float(y) - self.origin_xy[1]) / res)
        n = int(math.ceil(radius_m / res)) + 1
        h, w = self.occupied.shape
        if ix - n < 0 or iy - n < 0 or ix + n >= w or iy + n >= h:
            return False
        if self.disc_clearance()[iy, ix] > radius_m:
            return True
        window = self.occupied[iy - n:iy + n + 1, ix - n:ix + n + 1]
        if not window.any():
            return True
        cx = self.origin_xy[0] + (np.arange(ix - n, ix + n + 1)) * res
        cy = self.origin_xy[1] + (np.arange(iy - n, iy + n + 1)) * res
        # distance from (x, y) to each cell's square along each axis (0 inside the span)
        dx = np.maximum(np.maximum(cx - x, x - (cx + res)), 0.0)
        dy = np.maximum(np.maximum(cy - y, y - (cy + res)), 0.0)
        d2 = dy[:, None] ** 2 + dx[None, :] ** 2
        return not bool((window & (d2 < radius_m * radius_m)).any())

    def contact_normal(self, x, y, radius_m):
        """Return the unit vector from the nearest occupied point within radius_m to (x, y).

        The nearest point of the nearest occupied cell's square; None when no occupied cell is
        that near (or (x, y) lies on one). A body touching a wall can move along it, not into it.
        """
        res = self.resolution
        ix, iy = (int(v) for v in self.world_to_cell(x, y))
        n = int(math.ceil(radius_m / res)) + 1
        h, w = self.occupied.shape
        y0, y1, x0, x1 = max(iy - n, 0), min(iy + n + 1, h), max(ix - n, 0), min(ix + n + 1, w)
        if y0 >= y1 or x0 >= x1:
            return None
        cy_, cx_ = np.nonzero(self.occupied[y0:y1, x0:x1])
        if not len(cx_):
            return None
        lo_x = self.origin_xy[0] + (cx_ + x0) * res
        lo_y = self.origin_xy[1] + (cy_ + y0) * res
        px, py = np.clip(x, lo_x, lo_x + res), np.clip(y, lo_y, lo_y + res)
        d = np.hypot(x - px, y - py)
        k = int(np.argmin(d))
        if d[k] >= radius_m or d[k] == 0.0:
            return None
        return float((x - px[k]) / d[k]), float((y - py[k]) / d[k])

    def free_mask(self):
        """Return the ground-truth free cells (bool (H, W))."""
        return ~self.occupied

    def clearance_m(self):
        """Return per cell a lower bound of the distance from its centre to the nearest wall.

        Centre-to-centre distance minus half a cell diagonal: a disc of that radius at the
        centre never touches an occupied square (is_free_disc agrees).
        """
        if self._clearance_cells is None:
            self._clearance_cells = ndimage.distance_transform_edt(~self.occupied)
        return np.maximum(self._clearance_cells - HALF_DIAGONAL, 0.0) * self.resolution

    def reachable_mask(self, start_xy, robot_radius_m=DEFAULT_ROBOT_RADIUS_M, connectivity=8):
        """Return the cells a disc robot's centre can reach from start_xy (8-connected moves).

        A cell is passable when its centre has at least robot_radius_m clearance; the region
        is the connected component holding the start cell (or the nearest passable cell
        within one robot radius of it). Empty if the start is boxed in.
        """
        key = (*_disc_key(start_xy, robot_radius_m), connectivity)
        if key in self._reachable_cache:
            return self._reachable_cache[key].copy()
        passable = self.clearance_m() >= robot_radius_m
        structure = ndimage.generate_binary_structure(2, 2 if connectivity == 8 else 1)
        labels, _ = ndimage.label(passable, structure=structure)
        ix, iy = self.world_to_cell(start_xy[0], start_xy[1])
        label = 0
        if self.in_bounds(ix, iy) and labels[iy, ix]:
            label = labels[iy, ix]
        else:
            n = int(math.ceil(robot_radius_m / self.resolution))
            ys, xs = np.nonzero(labels[max(iy - n, 0):iy + n + 1, max(ix - n, 0):ix + n + 1])
            if len(xs):
                k = np.argmin((xs + max(ix - n, 0) - ix) ** 2 + (ys + max(iy - n, 0) - iy) ** 2)
                label = labels[ys[k] + max(iy - n, 0), xs[k] + max(ix - n, 0)]
        mask = labels == label if label else np.zeros_like(passable)
        self._reachable_cache[key] = mask
        return mask.copy()

    def reachable_floor_mask(self, start_xy, robot_radius_m=DEFAULT_ROBOT_RADIUS_M):
        """Return the free cells the robot's disc can cover: reachable centres grown by r."""
        key = _disc_key(start_xy, robot_radius_m)
        if key not in self._floor_cache:
            centres = self.reachable_mask(start_xy, robot_radius_m)
            if centres.any():
                dist = ndimage.distance_transform_edt(~centres) * self.resolution
                centres = (dist <= robot_radius_m + 0.5 * self.resolution) & ~self.occupied
            self._floor_cache[key] = centres
        return self._floor_cache[key].copy()

    def aoi_mask(self, aoi=None):
        """Return cells whose centres lie inside aoi = (x_min, x_max, y_min, y_max)."""
        x_min, x_max, y_min, y_max = self.aoi if aoi is None else aoi
        h, w = self.occupied.shape
        xs, ys = self.cell_center(np.arange(w), np.arange(h))
        in_x = (xs >= x_min) & (xs <= x_max)
        in_y = (ys >= y_min) & (ys <= y_max)
        return in_y[:, None] & in_x[None, :]

    def _default_start_pose(self):
        """Pick the passable cell nearest world (0, 0) in the largest open region, yaw 0.

        Passable = clearance for a DEFAULT_ROBOT_RADIUS_M disc; in maps too narrow for that
        (a maze drawn at a small resolution) smaller discs are tried until the largest region
        holds at least 1 % of the free cells.
        """
        clearance = self.clearance_m()
        wanted = 0.01 * max(int((~self.occupied).sum()), 1)
        for radius in (DEFAULT_ROBOT_RADIUS_M, 0.15, 0.1, 0.05, 0.02, 1e-6):
            labels, count = ndimage.label(clearance >= radius, structure=np.ones((3, 3), bool))
            sizes = np.bincount(labels.ravel())
            sizes[0] = 0
            if count and sizes.max() >= wanted:
                break
        if not count:
            return (0.0, 0.0, 0.0)
        iys, ixs = np.nonzero(labels == int(np.argmax(sizes)))
        xs, ys = self.cell_center(ixs, iys)
        k = int(np.argmin(xs ** 2 + ys ** 2))
        return (float(xs[k]), float(ys[k]), 0.0)

    def __repr__(self):
        h, w = self.occupied.shape
        return (f'World({self.name!r}, {w}x{h} @ {self.resolution} m, origin={self.origin_xy}, '
                f'start={self.start_pose}, aoi={self.aoi})')

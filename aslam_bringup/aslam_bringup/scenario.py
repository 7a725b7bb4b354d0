"""What one demo run explores: the world, the robot's start pose and the area of interest.

Defaults follow the demo's contract: a built-in world brings its own start and AOI; a plain
nav2 map YAML starts at the passable cell nearest the map's centre (in the largest region a
robot of the given radius can drive in) and explores the whole map.
"""

from dataclasses import dataclass
import math
import pathlib

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class Scenario:
    """A world to explore: name for reports, the argument the sim loads, start and AOI."""

    name: str
    world_arg: str
    start_pose: tuple
    aoi: tuple
    robot_radius_m: float


def _has_own_start(world_arg):
    """Return True if world_arg is a built-in or a YAML that names its start pose."""
    from aslam_sim import worlds
    if world_arg in worlds.BUILTIN:
        return True
    text = pathlib.Path(world_arg).read_text(errors='replace')
    return 'aslam_start_pose' in text


class RobotDoesNotFitError(ValueError):
    """No cell of the world has room for the robot: nothing to explore (demo exit code 2)."""

    def __init__(self, world_name, found_m, needed_m):
        super().__init__(f'world {world_name}: the robot does not fit anywhere: the most '
                         f'clearance of any free cell is {found_m:.3f} m, the robot needs '
                         f'{needed_m:.3f} m (its radius plus a margin)')
        self.found_m, self.needed_m = found_m, needed_m


def central_start(world, robot_radius_m, margin_m=0.05):
    """Return (x, y, 0) of the passable cell nearest the map centre, in the largest region."""
    clearance = world.clearance_m()
    passable = clearance >= robot_radius_m + margin_m
    labels, count = ndimage.label(passable, structure=np.ones((3, 3), bool))
    if count == 0:
        raise RobotDoesNotFitError(world.name, float(clearance.max(initial=0.0)),
                              robot_radius_m + margin_m)
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    iys, ixs = np.nonzero(labels == int(np.argmax(sizes)))
    xs, ys = world.cell_center(ixs, iys)
    x0, x1, y0, y1 = world.bounds()
    k = int(np.argmin((xs - (x0 + x1) / 2) ** 2 + (ys - (y0 + y1) / 2) ** 2))
    return (float(xs[k]), float(ys[k]), 0.0)


def resolve(world_arg, start=None, aoi=None, robot_radius_m=0.25):
    """Return the Scenario for the demo's --world/--start/--aoi; ValueError on bad input."""
    from aslam_sim.world import World, WorldError
    try:
        world = World.load(world_arg)
    except (WorldError, OSError) as exc:
        raise ValueError(f'--world {world_arg}: {exc}') from None
    is_yaml = not _has_builtin_name(world_arg)
    world_ref = str(pathlib.Path(world_arg).resolve()) if is_yaml else world_arg
    if start is None:
        start = world.start_pose if _has_own_start(world_arg) else central_start(
            world, robot_radius_m)
    start = tuple(float(v) for v in start)
    if len(start) != 3 or not all(math.isfinite(v) for v in start):
        raise ValueError(f'--start needs X Y YAW, got {start}')
    if not world.is_free_disc(start[0], start[1], robot_radius_m):
        raise ValueError(f'--start {start[0]:g} {start[1]:g}: not free for a robot of radius '
                         f'{robot_radius_m} m in {world.name}')
    aoi = tuple(float(v) for v in (aoi if aoi is not None else world.aoi))
    if len(aoi) != 4 or not (aoi[0] < aoi[1] and aoi[2] < aoi[3]):
        raise ValueError(f'--aoi needs XMIN XMAX YMIN YMAX with min < max, got {aoi}')
    return Scenario(world.name, world_ref, start, aoi, robot_radius_m), world


def _has_builtin_name(world_arg):
    from aslam_sim import worlds
    return world_arg in worlds.BUILTIN

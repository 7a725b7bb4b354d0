"""Cost grid for A*: lethal cells near obstacles, a wall-distance cost, a policy for unknown cells.

As nav2's inflation layer: only cells where the robot would touch an obstacle are lethal (the
robot radius plus a small ``inflation_margin_m`` safety), so a 0.6 m gap stays open for a 0.5 m
robot; beyond that a steep cost decaying with distance keeps paths as far from walls as the
room allows, which centres them in narrow gaps and keeps them off walls in open space.

Costs are integers (what the compiled A* takes): ``COST_SCALE`` units per unit of traversal
cost, 0 = lethal. A free cell far from walls costs ``COST_SCALE``; closer than
``wall_cost_distance_m`` beyond the lethal radius it costs up to ``1 + wall_cost_weight``
times that.
"""

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from aslam_common.grid import OCCUPIED, UNKNOWN, GridGeometry
from aslam_common.params import param, require
from aslam_planner.core.inflate import clearance_m, inflate

UNKNOWN_POLICIES = ('free', 'lethal', 'costly')
COST_SCALE = 10
EIGHT_CONNECTED = np.ones((3, 3), bool)


@dataclass(frozen=True)
class CostmapConfig:
    """Costmap parameters; ``validate()`` raises ParameterError naming the bad one."""

    robot_radius_m: float = param(
        0.25, 'robot radius: cells closer to an obstacle are lethal', unit='m', low=0.0,
        runtime=True)
    inflation_margin_m: float = param(
        0.04, 'safety added to robot_radius_m for the lethal radius (keep small: the wall cost '
        'keeps paths off walls)', unit='m', low=0.0, runtime=True)
    unknown_policy: str = param('lethal', 'how unknown cells are planned through',
                                choices=UNKNOWN_POLICIES)
    unknown_cost: float = param(10.0, 'extra cost of an unknown cell under costly (free cell = 1)',
                                low=0.0)
    wall_cost_weight: float = param(
        5.0, 'extra cost next to the lethal radius, decaying to 0 (0 = off)', low=0.0)
    wall_cost_distance_m: float = param(
        0.5, 'distance beyond the lethal radius where the wall cost ends', unit='m', low=0.0)

    @property
    def lethal_radius_m(self):
        """Distance to an obstacle below which a cell is lethal for the robot centre."""
        return self.robot_radius_m + self.inflation_margin_m

    @property
    def preferred_clearance_m(self):
        """Clearance [m] beyond which the wall cost ends: more room is of no further use."""
        return self.lethal_radius_m + self.wall_cost_distance_m

    def validate(self):
        """Raise ParameterError naming the first parameter out of range; return self."""
        require(self.unknown_policy in UNKNOWN_POLICIES, 'unknown_policy',
                f'{self.unknown_policy!r} is not one of {", ".join(UNKNOWN_POLICIES)}')
        for name in ('robot_radius_m', 'inflation_margin_m', 'unknown_cost', 'wall_cost_weight',
                     'wall_cost_distance_m'):
            require(getattr(self, name) >= 0.0, name, f'must be >= 0, got {getattr(self, name)!r}')
        return self


@dataclass
class Costmap:
    """A grid ready for A*: integer entry costs (0 = lethal) and connected components."""

    cost: np.ndarray
    labels: np.ndarray
    clearance: np.ndarray
    geometry: GridGeometry
    config: CostmapConfig

    @property
    def traversable(self):
        """Return the bool mask of cells the robot centre may enter."""
        return self.cost > 0

    def connected(self, a_cell, b_cell):
        """Return True when two traversable cells (iy, ix) lie in one 8-connected component."""
        la = self.labels[a_cell[0], a_cell[1]]
        return bool(la > 0 and la == self.labels[b_cell[0], b_cell[1]])


def wall_cost(clearance, lethal_radius_m, weight, distance_m):
    """Return the float cost multiplier (>= 1) that decays from 1 + weight to 1 off the walls."""
    if weight <= 0.0 or distance_m <= 0.0:
        return np.ones(clearance.shape, np.float32)
    closeness = np.clip(1.0 - (clearance - lethal_radius_m) / distance_m, 0.0, 1.0)
    return (1.0 + weight * closeness * closeness).astype(np.float32)


def build_costmap(grid, geometry, config=CostmapConfig(), clearance=None):
    """Return the Costmap of a 0/1/-1 grid for the robot in config.

    Pass ``clearance`` (from inflate.clearance_m) to share the distance map between policies.
    """
    config.validate()
    grid = np.asarray(grid)
    if clearance is None:
        clearance = clearance_m(grid, geometry.resolution)
    lethal = inflate(grid, geometry.resolution, config.lethal_radius_m, clearance)
    cost = wall_cost(clearance, config.lethal_radius_m, config.wall_cost_weight,
                     config.wall_cost_distance_m)
    unknown = grid == UNKNOWN
    if config.unknown_policy == 'lethal':
        lethal |= unknown
    elif config.unknown_policy == 'costly':
        cost = np.where(unknown, cost + np.float32(config.unknown_cost), cost)
    cost_int = np.rint(cost * COST_SCALE).astype(np.int32)
    cost_int[lethal | (grid == OCCUPIED)] = 0
    labels, _ = ndimage.label(cost_int > 0, structure=EIGHT_CONNECTED)
    return Costmap(cost_int, labels.astype(np.int32), clearance, geometry, config)

"""Parameters of the `frontier` node: the core SelectionConfig and the node's own.

Plain Python (no rclpy): ``scripts/gen_params.py`` generates config/frontier.yaml and the README
table from ``NODES``.
"""

from dataclasses import dataclass, replace

from aslam_common.params import param, require
from aslam_frontier.core.goal_selection import SelectionConfig
from aslam_planner.core.costmap import UNKNOWN_POLICIES, CostmapConfig
from aslam_planner.core.path_planner import PlannerConfig


@dataclass(frozen=True)
class FrontierNodeConfig:
    """What the node adds to goal selection: robot geometry, map thresholds, reachability."""

    robot_radius_m: float = param(0.25, 'robot radius (the robot YAML sets it for every node)',
                                  unit='m', low=0.0)
    inflation_margin_m: float = param(
        0.04, 'clearance margin added to robot_radius_m (the robot YAML sets it for every node)',
        unit='m', low=0.0)
    occupied_thresh: int = param(65, 'OccupancyGrid value from which a cell is occupied',
                                 low=0, high=100)
    free_thresh: int = param(25, 'OccupancyGrid value up to which a cell is free',
                             low=0, high=100)
    check_reachability: bool = param(True, 'plan a path to each goal before returning it')
    unknown_policy: str = param('lethal', 'unknown cells for the reachability check',
                                choices=UNKNOWN_POLICIES)
    default_aoi: tuple = param(
        (), 'area of interest [x_min, x_max, y_min, y_max] when a request has none (empty = '
        'none)', unit='m', type='floats')
    map_frame: str = param('map', 'frame of /map and of every point')
    max_marker_points: int = param(2000, 'candidate cells drawn at most in /frontiers/markers',
                                   low=1)

    def validate(self):
        """Check the thresholds' order and the area of interest's shape."""
        require(self.free_thresh < self.occupied_thresh, 'free_thresh',
                f'must be < occupied_thresh ({self.occupied_thresh}), got {self.free_thresh}')
        aoi = self.default_aoi
        require(not aoi or (len(aoi) == 4 and aoi[0] < aoi[1] and aoi[2] < aoi[3]),
                'default_aoi', f'expected [x_min, x_max, y_min, y_max] with min < max, got '
                f'{list(aoi)}')

    @property
    def aoi(self):
        """Return the default area of interest as a 4-tuple, or None."""
        return tuple(self.default_aoi) if self.default_aoi else None

    def selection(self, selection):
        """Return the SelectionConfig with the goal clearance of this robot."""
        return replace(selection,
                       goal_clearance_m=self.robot_radius_m + self.inflation_margin_m).validate()

    def planner(self):
        """Return the PlannerConfig of the reachability check (same robot as the planner)."""
        return PlannerConfig(CostmapConfig(self.robot_radius_m, self.inflation_margin_m,
                                           self.unknown_policy))


NODES = {'frontier': (SelectionConfig, FrontierNodeConfig)}

"""Parameters of the `planner` node: the core PlannerConfig (with its costmap) and the node's own.

Plain Python (no rclpy): ``scripts/gen_params.py`` generates config/planner.yaml and the README
table from ``NODES``.
"""

from dataclasses import dataclass

from aslam_common.params import param, require
from aslam_planner.core.path_planner import PlannerConfig


@dataclass(frozen=True)
class PlannerNodeConfig:
    """What the node adds to the planner core: map thresholds and frames."""

    occupied_thresh: int = param(65, 'OccupancyGrid value from which a cell is occupied',
                                 low=0, high=100)
    free_thresh: int = param(25, 'OccupancyGrid value up to which a cell is free',
                             low=0, high=100)
    map_frame: str = param('map', 'frame of /map, paths and poses')
    odom_frame: str = param('odom', 'odometry frame (poses in it are moved to map_frame via /tf)')
    base_frame: str = param('base_link', 'robot frame, for the pose when a start has no frame_id')

    def validate(self):
        """Check that free cells stay below occupied ones."""
        require(self.free_thresh < self.occupied_thresh, 'free_thresh',
                f'must be < occupied_thresh ({self.occupied_thresh}), got {self.free_thresh}')


NODES = {'planner': (PlannerConfig, PlannerNodeConfig)}

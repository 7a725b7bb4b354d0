"""Parameters of the explorer node: the loop's config (core/types.py) and the node's own.

No rclpy here. ``NODES`` is what scripts/gen_params.py turns into config/explorer.yaml and the
table in README.md, and what the node declares (aslam_common.ros.params.NodeParameters).
"""

from dataclasses import dataclass

from aslam_common.params import param, require
from aslam_explorer.core.types import ExplorerConfig


@dataclass(frozen=True)
class ExplorerNodeConfig:
    """The node's own parameters: default run, map saving, frames, clocks."""

    aoi: tuple = param(
        (0.0, 0.0, 0.0, 0.0), 'default area of interest [x_min, x_max, y_min, y_max] in the '
        "map frame; an empty extent (the default) = the frontier node's own default",
        unit='m', length=4)
    autostart: bool = param(False, 'start exploring at startup without an Explore goal')
    save_map_path: str = param(
        '', "map prefix saved at the end of an autostarted run ('' = none)")
    save_occupied_thresh: float = param(
        0.65, "SaveMap occupied threshold (as slam's)", low=0.0, high=1.0)
    save_free_thresh: float = param(0.25, "SaveMap free threshold (as slam's)", low=0.0, high=1.0)
    max_speed_mps: float = param(
        0.0, 'FollowPath max_speed_mps sent to the base (0 = driver default); a change applies '
        'from the next path sent', unit='m/s', low=0.0, runtime=True)
    tick_period_s: float = param(
        0.1, "period of the loop's timeout checks and status publication (wall clock)",
        unit='s', gt=0.0)
    clock_stall_timeout_s: float = param(
        30.0, 'ROS time not advancing for this many wall seconds during a run: fail '
        '(simulator gone)', unit='s', gt=0.0)
    path_frame: str = param(
        'odom', 'frame of the paths sent to the base: odom (transformed with map→odom from '
        '/tf, or estimated from slam/pose and /odom) or map (the base driver moves it)',
        choices=('odom', 'map'))
    laser_mount: tuple = param(
        (0.0, 0.0, 0.0), '[x, y, yaw] of the laser on the robot for the scan guard, used until '
        'base_frame → the scan frame comes on /tf_static', unit='m, m, rad', length=3)
    base_frame: str = param('base_link', 'robot frame (parent of the laser on /tf_static)')
    map_frame: str = param('map', 'frame of the map, goals and paths')
    odom_frame: str = param('odom', 'odometry frame (child of map_frame on /tf)')

    def validate(self):
        require(self.save_free_thresh < self.save_occupied_thresh, 'save_free_thresh',
                f'must be < save_occupied_thresh ({self.save_occupied_thresh}), got '
                f'{self.save_free_thresh}')
        x_min, x_max, y_min, y_max = self.aoi
        require(self.area is None or (x_min < x_max and y_min < y_max), 'aoi',
                f'needs x_min < x_max and y_min < y_max, got {list(self.aoi)}')

    @property
    def area(self):
        """Return the default AOI (x_min, x_max, y_min, y_max), or None for an empty extent."""
        x_min, x_max, y_min, y_max = self.aoi
        if x_min == x_max and y_min == y_max:
            return None
        return tuple(self.aoi)

    @property
    def save_thresholds(self):
        return self.save_occupied_thresh, self.save_free_thresh


NODES = {'explorer': (ExplorerConfig, ExplorerNodeConfig)}

__all__ = ['NODES', 'ExplorerConfig', 'ExplorerNodeConfig']

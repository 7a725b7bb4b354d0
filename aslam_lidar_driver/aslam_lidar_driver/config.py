"""Parameters of the ld_oem_driver node (plain Python, no rclpy): one source for each.

``DriverConfig`` (core/config.py) is what the device and the link need; ``PublishConfig``
is what only the ROS side uses (the mounting transform and the diagnostics rate). Every
parameter is read once at start-up: the device is configured from them when the link comes
up, so a change would need a re-initialisation of the device, which the driver does not do
while streaming. They are therefore read-only (``ros2 param set`` is refused).
"""

import dataclasses

from aslam_common.params import param

from .core.config import DriverConfig


@dataclasses.dataclass(frozen=True)
class PublishConfig:
    """The node's ROS-side settings: mounting transform on /tf_static, diagnostics period."""

    base_frame_id: str = param('base_link', 'parent frame of the mounting transform')
    publish_tf: bool = param(True, 'publish base_frame_id -> frame_id on /tf_static')
    mount_x: float = param(0.0, 'laser position in base_frame_id, x', unit='m')
    mount_y: float = param(0.0, 'laser position in base_frame_id, y', unit='m')
    mount_yaw: float = param(0.0, 'laser yaw in base_frame_id', unit='rad')
    diagnostics_period_s: float = param(1.0, 'period of /diagnostics, wall time',
                                        unit='s', gt=0.0)


NODES = {'ld_oem_driver': (DriverConfig, PublishConfig)}

__all__ = ['NODES', 'DriverConfig', 'PublishConfig']

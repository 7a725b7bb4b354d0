"""The parameters of the `slam` node, also read by offline_slam and pipeline users.

Two configs, declared in this order by the node (``NODES``):

- :class:`SlamParameters`: what the SLAM core does with scans. Each field is a field of a core
  config (core/slam.py, registration.py, occupancy_grid.py, loop_closure.py, rest.py) under
  its ROS name: default, unit, range and description live on the core field, once, and
  :meth:`SlamParameters.to_core` builds the core's SlamConfig. offline_slam reads the same
  names from the node's YAML.
- :class:`SlamNodeConfig`: the live node only (frames, /map and /tf publishing, start-up
  wait). Some of these apply at runtime (``runtime=True``); every other parameter is
  read-only.

No rclpy here (scripts/gen_params.py and the offline tools import it).
"""

from dataclasses import dataclass, field, fields

from aslam_common.params import ParameterError, from_values, param, require, spec_map
from aslam_slam.core.health import HealthConfig
from aslam_slam.core.loop_closure import LoopClosureConfig
from aslam_slam.core.occupancy_grid import GridConfig
from aslam_slam.core.registration import RegistrationConfig
from aslam_slam.core.rest import RestConfig
from aslam_slam.core.slam import SlamConfig


def core_param(cls, name):
    """Return a dataclass field that is the core config field cls.name under another name."""
    core = {f.name: f for f in fields(cls)}[name]
    meta = dict(core.metadata)
    meta['aslam_core'] = (cls, name)
    return field(default=core.default, metadata=meta)


@dataclass(frozen=True)
class SlamParameters:
    """The SLAM core's settings under their ROS parameter names (node and offline tool)."""

    initial_pose: tuple = core_param(SlamConfig, 'initial_pose')
    resolution: float = core_param(GridConfig, 'resolution_m')
    map_update_distance: float = core_param(SlamConfig, 'map_update_distance_m')
    map_update_angle: float = core_param(SlamConfig, 'map_update_angle_rad')
    map_update_rest_distance: float = core_param(RestConfig, 'distance_m')
    map_update_rest_angle: float = core_param(RestConfig, 'angle_rad')
    range_min_m: float = core_param(SlamConfig, 'range_min_m')
    range_max_m: float = core_param(SlamConfig, 'range_max_m')
    no_return_clear_m: float = core_param(SlamConfig, 'no_return_clear_m')
    hit_free_margin_m: float = core_param(GridConfig, 'hit_free_margin_m')
    hit_depth_m: float = core_param(GridConfig, 'hit_depth_m')
    hit_vote: bool = core_param(GridConfig, 'hit_vote')
    use_odometry: bool = core_param(SlamConfig, 'use_odometry')
    odom_timeout_s: float = core_param(SlamConfig, 'odom_timeout_s')
    odom_max_extrapolation_s: float = core_param(SlamConfig, 'max_extrapolation_s')
    coarse_search: str = core_param(SlamConfig, 'coarse_search')
    kiss_voxel_size_m: float = core_param(RegistrationConfig, 'voxel_size_m')
    kiss_max_range_m: float = core_param(RegistrationConfig, 'max_range_m')
    kiss_max_points_per_voxel: int = core_param(RegistrationConfig, 'max_points_per_voxel')
    kiss_max_iterations: int = core_param(RegistrationConfig, 'max_iterations')
    kiss_initial_threshold_m: float = core_param(RegistrationConfig, 'initial_threshold_m')
    kiss_min_motion_m: float = core_param(RegistrationConfig, 'min_motion_m')
    kiss_fixed_threshold_m: float = core_param(RegistrationConfig, 'fixed_threshold_m')
    kiss_threads: int = core_param(RegistrationConfig, 'threads')
    refine_warmup_m: float = core_param(RegistrationConfig, 'refine_warmup_m')
    degenerate_ratio_low: float = core_param(RegistrationConfig, 'degenerate_ratio_low')
    degenerate_ratio_high: float = core_param(RegistrationConfig, 'degenerate_ratio_high')
    loop_closure: bool = core_param(LoopClosureConfig, 'enabled')
    loop_search_radius_m: float = core_param(LoopClosureConfig, 'search_radius_m')
    loop_min_travel_m: float = core_param(LoopClosureConfig, 'min_travel_m')
    loop_min_inlier_fraction: float = core_param(LoopClosureConfig, 'min_inlier_fraction')
    max_map_side_m: float = core_param(GridConfig, 'max_side_m')
    health_checks: bool = core_param(HealthConfig, 'enabled')
    act_when_lost: bool = core_param(HealthConfig, 'act_when_lost')
    lost_after_scans: int = core_param(HealthConfig, 'lost_after')
    recover_after_scans: int = core_param(HealthConfig, 'recover_after')
    inconsistent_share: float = core_param(HealthConfig, 'inconsistent_share')
    doubtful_share: float = core_param(HealthConfig, 'doubtful_share')
    relocalise_window_m: float = core_param(HealthConfig, 'relocalise_window_xy_m')

    def to_core(self):
        """Return the core SlamConfig these settings make (core defaults elsewhere)."""
        parts = {cls: {} for cls in (SlamConfig, RegistrationConfig, GridConfig,
                                     LoopClosureConfig, RestConfig, HealthConfig)}
        for f in fields(self):
            cls, name = f.metadata['aslam_core']
            parts[cls][name] = getattr(self, f.name)
        return SlamConfig(registration=RegistrationConfig(**parts[RegistrationConfig]),
                          grid=GridConfig(**parts[GridConfig]),
                          loop=LoopClosureConfig(**parts[LoopClosureConfig]),
                          rest=RestConfig(**parts[RestConfig]),
                          health=HealthConfig(**parts[HealthConfig]), **parts[SlamConfig])

    def validate(self):
        """Run the core's own checks (cross-field rules); errors name the ROS parameter."""
        ros_name = {f.metadata['aslam_core'][1]: f.name for f in fields(self)}
        try:
            self.to_core().validate()
        except ParameterError as exc:
            raise ParameterError(ros_name.get(exc.name, exc.name), exc.reason) from None


@dataclass(frozen=True)
class SlamNodeConfig:
    """What only the live node has: frames, /map and /tf publishing, the start-up wait."""

    map_frame: str = param('map', 'fixed frame of the map and of /slam/pose')
    odom_frame: str = param('odom', 'odometry frame (parent of base_frame on /tf)')
    base_frame: str = param('base_link', 'robot body frame')
    occupied_thresh: float = param(
        0.25, 'published /map: p above free_thresh and at or above this → 100, between the two '
        '→ -1 (equal, the default, as GMapping: every observed cell is 0 or 100)',
        low=0.0, high=1.0, runtime=True)
    free_thresh: float = param(0.25, 'published /map: p at or below → 0 (<= occupied_thresh)',
                               low=0.0, high=1.0, runtime=True)
    map_trinary: bool = param(True, 'publish 0/100/-1 only (else graded 0..100)', runtime=True)
    map_publish_period_s: float = param(1.0, 'period of /map (published when changed; > 0)',
                                        unit='s', gt=0.0)
    transform_publish_period_s: float = param(0.05, 'period of map→odom on /tf',
                                              unit='s', runtime=True, gt=0.0)
    transform_timeout_s: float = param(
        0.1, 'map→odom is post-dated by this much (as slam_toolbox does) so lookups at now '
        'succeed', unit='s', low=0.0, runtime=True)
    tf_wait_s: float = param(2.0, 'wait this long (wall time) for base_frame→laser on '
                             '/tf_static, then assume identity', unit='s', gt=0.0)

    def validate(self):
        """Check the frames, the map thresholds' order and the periods."""
        for name in ('map_frame', 'odom_frame', 'base_frame'):
            require(getattr(self, name).strip('/'), name, 'must not be empty')
        require(self.free_thresh <= self.occupied_thresh, 'free_thresh',
                f'must be <= occupied_thresh {self.occupied_thresh}, got {self.free_thresh}')


NODES = {'slam': (SlamParameters, SlamNodeConfig)}


def slam_config(values=None):
    """Return the core SlamConfig from {ROS parameter name: value}.

    Missing names take their defaults; the live node's own names and use_sim_time are ignored.
    Raises ParameterError naming the first bad parameter.
    """
    values = dict(values or {})
    node_only = set(spec_map(SlamNodeConfig)) | {'use_sim_time'}
    unknown = sorted(set(values) - set(spec_map(SlamParameters)) - node_only)
    if unknown:
        raise ParameterError(unknown[0], 'not a parameter of slam')
    shared = {k: v for k, v in values.items() if k not in node_only}
    return from_values(SlamParameters, shared).to_core()


__all__ = ['NODES', 'SlamNodeConfig', 'SlamParameters', 'core_param', 'slam_config']

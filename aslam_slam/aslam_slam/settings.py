"""The slam parameters in one table, and their translation into a core SlamConfig.

Shared by the node (declares them as ROS parameters) and the offline tool (reads the same
names from a ROS parameter YAML), so both run the same pipeline with the same settings.
"""

import math

from aslam_slam.core.loop_closure import LoopClosureConfig
from aslam_slam.core.occupancy_grid import GridConfig
from aslam_slam.core.registration import RegistrationConfig
from aslam_slam.core.rest import RestConfig
from aslam_slam.core.slam import COARSE_MODES, SlamConfig

# name, default, kind, description. Kinds: str, int, float, bool, floats.
PARAMETERS = (
    ('map_frame', 'map', 'str', 'fixed frame of the map and of /slam/pose'),
    ('odom_frame', 'odom', 'str', 'odometry frame (parent of base_frame on /tf)'),
    ('base_frame', 'base_link', 'str', 'robot body frame'),
    ('initial_pose', [0.0, 0.0, 0.0], 'floats',
     'map-frame pose [x, y, yaw] of base_frame at the first scan'),
    ('resolution', 0.05, 'float', 'occupancy grid cell size in m'),
    ('map_update_distance', 0.5, 'float',
     'integrate a scan into the grid after this travel in m (paper: 0.5)'),
    ('map_update_angle', 0.5, 'float', '... or after this rotation in rad'),
    ('map_update_rest_distance', 0.0, 'float',
     'also integrate the scan where the robot comes to rest (still for 2 scans) at least this '
     'far in m from the last integrated one: the view from each goal (0 = off)'),
    ('map_update_rest_angle', 0.2, 'float', '... or turned at least this far in rad'),
    ('range_min_m', 0.1, 'float', 'ignore returns closer than this (chassis hits)'),
    ('range_max_m', 30.0, 'float', 'ignore returns farther than this (treated as no return)'),
    ('no_return_clear_m', 4.0, 'float',
     'no-return beams mark free space up to this range (0 = never)'),
    ('hit_free_margin_m', 0.05, 'float',
     'a beam that hits clears cells only up to this far short of the hit (pose noise along '
     'the beam must not erode walls)'),
    ('hit_depth_m', 0.02, 'float',
     'a hit marks the cell this far behind the measured point, below the resolution: a '
     'surface on a cell border then marks one cell, not also the free one in front'),
    ('hit_vote', True, 'bool',
     'a cell is hit in a scan only if more of its beams end in it than pass through it (within '
     'hit_free_margin_m of their ends): a few short returns do not thicken a wall'),
    ('use_odometry', True, 'bool', 'use /odom as the registration motion prior'),
    ('odom_timeout_s', 2.0, 'float', 'odometry older than this (vs the scan) is not used'),
    ('odom_max_extrapolation_s', 1.5, 'float',
     'longest constant-velocity extrapolation past the latest /odom'),
    ('coarse_search', 'auto', 'str',
     'correlative pre-alignment: auto (only without odometry), always, never'),
    ('kiss_voxel_size_m', 0.15, 'float', 'KISS-ICP voxel size'),
    ('kiss_max_range_m', 30.0, 'float', 'KISS-ICP local map radius'),
    ('kiss_max_points_per_voxel', 20, 'int', 'KISS-ICP points kept per voxel'),
    ('kiss_max_iterations', 100, 'int', 'KISS-ICP ICP iteration limit'),
    ('kiss_initial_threshold_m', 1.0, 'float', 'KISS-ICP adaptive threshold start value'),
    ('kiss_min_motion_m', 0.05, 'float', 'KISS-ICP motion below which the threshold holds'),
    ('kiss_fixed_threshold_m', 0.0, 'float', '> 0: fixed correspondence threshold'),
    ('kiss_threads', 1, 'int', 'KISS-ICP threads (0 = all cores)'),
    ('refine_warmup_m', 0.0, 'float',
     'polish every scan of the first metres of travel with point-to-line ICP (removes a '
     'start-up yaw bias with 360° scans; 0 = off)'),
    ('degenerate_ratio_low', 0.02, 'float',
     'constraint ratio at or below which the weak direction follows odometry'),
    ('degenerate_ratio_high', 0.08, 'float', 'ratio at or above which ICP is trusted fully'),
    ('loop_closure', True, 'bool', 'detect loops and optimise the pose graph'),
    ('loop_search_radius_m', 4.0, 'float', 'look for loop candidates this close'),
    ('loop_min_travel_m', 10.0, 'float', 'candidates were passed at least this path ago'),
    ('loop_min_inlier_fraction', 0.65, 'float', 'share of scan points a closure must fit'),
    ('occupied_thresh', 0.25, 'float',
     'published /map: p above free_thresh and at or above this → 100, between the two → -1 '
     '(equal, the default, as GMapping: every observed cell is 0 or 100)'),
    ('free_thresh', 0.25, 'float', 'published /map: p at or below → 0'),
    ('map_trinary', True, 'bool', 'publish 0/100/-1 only (else graded 0..100)'),
    ('max_map_side_m', 400.0, 'float', 'hard bound of the grid side (memory bound)'),
)
# Only the live node has these (publishing rates, TF timing); the offline tool ignores them.
NODE_PARAMETERS = (
    ('map_publish_period_s', 1.0, 'float', 'period of /map in s (published when changed)'),
    ('transform_publish_period_s', 0.05, 'float', 'period of map→odom on /tf in s'),
    ('transform_timeout_s', 0.1, 'float',
     'map→odom is post-dated by this much (as slam_toolbox does) so lookups at now succeed'),
    ('tf_wait_s', 2.0, 'float',
     'wait this long (wall time) for base_frame→laser on /tf_static, then assume identity'),
)
DEFAULTS = {name: default for name, default, _, _ in PARAMETERS}


class ConfigError(ValueError):
    """A parameter with a bad value; names the parameter."""

    def __init__(self, name, reason):
        super().__init__(f'parameter {name!r}: {reason}')
        self.name = name


def convert(name, kind, value):
    """Return value as its kind, or raise ConfigError naming the parameter."""
    is_num = isinstance(value, (int, float)) and not isinstance(value, bool)
    ok = {
        'str': isinstance(value, str),
        'int': isinstance(value, int) and not isinstance(value, bool),
        'float': is_num,
        'bool': isinstance(value, bool),
        'floats': (isinstance(value, (list, tuple)) or type(value).__name__ == 'array')
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value),
    }[kind]
    if not ok:
        raise ConfigError(name, f'{value!r} is not a {kind} value')
    if kind == 'float':
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(name, 'must be finite')
    if kind == 'floats':
        return tuple(float(v) for v in value)
    return value


def _positive(values, *names):
    for name in names:
        if not values[name] > 0.0:
            raise ConfigError(name, f'must be > 0, got {values[name]}')


def slam_config(values):
    """Build the core SlamConfig from parameter values (missing names take defaults)."""
    v = dict(DEFAULTS)
    v.update(values)
    if len(v['initial_pose']) != 3 or not all(math.isfinite(c) for c in v['initial_pose']):
        raise ConfigError('initial_pose', f'needs 3 finite numbers [x, y, yaw], got '
                          f'{list(v["initial_pose"])}')
    _positive(v, 'resolution', 'range_max_m', 'odom_timeout_s', 'kiss_voxel_size_m',
              'kiss_max_range_m', 'kiss_initial_threshold_m', 'loop_search_radius_m',
              'max_map_side_m')
    for name in ('map_update_distance', 'map_update_angle', 'map_update_rest_distance',
                 'map_update_rest_angle', 'range_min_m', 'no_return_clear_m',
                 'hit_free_margin_m', 'refine_warmup_m',
                 'odom_max_extrapolation_s', 'kiss_min_motion_m', 'kiss_fixed_threshold_m',
                 'loop_min_travel_m'):
        if v[name] < 0.0:
            raise ConfigError(name, f'must be >= 0, got {v[name]}')
    if not 0.0 <= v['hit_depth_m'] < v['resolution']:
        raise ConfigError('hit_depth_m', f'must be in [0, resolution {v["resolution"]}), got '
                          f'{v["hit_depth_m"]}')
    if v['range_min_m'] >= v['range_max_m']:
        raise ConfigError('range_min_m', 'must be below range_max_m')
    if v['coarse_search'] not in COARSE_MODES:
        raise ConfigError('coarse_search', f'must be one of {COARSE_MODES}')
    for name in ('kiss_max_points_per_voxel', 'kiss_max_iterations'):
        if v[name] < 1:
            raise ConfigError(name, f'must be >= 1, got {v[name]}')
    if v['kiss_threads'] < 0:
        raise ConfigError('kiss_threads', 'must be >= 0')
    if not 0.0 <= v['degenerate_ratio_low'] <= v['degenerate_ratio_high'] <= 1.0:
        raise ConfigError('degenerate_ratio_low',
                          'need 0 <= degenerate_ratio_low <= degenerate_ratio_high <= 1')
    if not 0.0 < v['loop_min_inlier_fraction'] <= 1.0:
        raise ConfigError('loop_min_inlier_fraction', 'must be in (0, 1]')
    if not 0.0 <= v['free_thresh'] <= v['occupied_thresh'] <= 1.0:
        raise ConfigError('free_thresh', 'need 0 <= free_thresh <= occupied_thresh <= 1')
    for name in ('map_frame', 'odom_frame', 'base_frame'):
        if not v[name].strip('/'):
            raise ConfigError(name, 'must not be empty')
    registration = RegistrationConfig(
        max_range_m=v['kiss_max_range_m'], voxel_size_m=v['kiss_voxel_size_m'],
        max_points_per_voxel=v['kiss_max_points_per_voxel'],
        max_iterations=v['kiss_max_iterations'], threads=v['kiss_threads'],
        initial_threshold_m=v['kiss_initial_threshold_m'], min_motion_m=v['kiss_min_motion_m'],
        fixed_threshold_m=v['kiss_fixed_threshold_m'],
        refine_warmup_m=v['refine_warmup_m'],
        degenerate_ratio_low=v['degenerate_ratio_low'],
        degenerate_ratio_high=v['degenerate_ratio_high'])
    grid = GridConfig(resolution_m=v['resolution'], max_side_m=v['max_map_side_m'],
                      hit_free_margin_m=v['hit_free_margin_m'], hit_depth_m=v['hit_depth_m'],
                      hit_vote=v['hit_vote'])
    loop = LoopClosureConfig(enabled=v['loop_closure'],
                             search_radius_m=v['loop_search_radius_m'],
                             min_travel_m=v['loop_min_travel_m'],
                             min_inlier_fraction=v['loop_min_inlier_fraction'])
    config = SlamConfig(
        initial_pose=tuple(v['initial_pose']), range_min_m=v['range_min_m'],
        range_max_m=v['range_max_m'], no_return_clear_m=v['no_return_clear_m'],
        map_update_distance_m=v['map_update_distance'],
        map_update_angle_rad=v['map_update_angle'], use_odometry=v['use_odometry'],
        odom_timeout_s=v['odom_timeout_s'], max_extrapolation_s=v['odom_max_extrapolation_s'],
        coarse_search=v['coarse_search'], registration=registration, grid=grid, loop=loop,
        rest=RestConfig(distance_m=v['map_update_rest_distance'],
                        angle_rad=v['map_update_rest_angle']))
    try:
        config.validate()
    except ValueError as exc:
        raise ConfigError('slam', str(exc)) from exc
    return config

"""Every parameter of the explorer node in one table: name, default, description; validation.

No rclpy here: the node declares each entry with a ParameterDescriptor carrying the
description, reads the values back and calls ``settings_from_values``, which raises ValueError
naming the offending parameter.
"""

from dataclasses import dataclass, fields
import math

from aslam_explorer.core.types import ExplorerConfig

_CONFIG_HELP = {
    'max_iterations': "goals dispatched before returning home (the paper's k)",
    'strategy': 'goal-selection strategy passed to the frontier node: paper | nearest | '
                'explore_lite | info_gain',
    'arrival_tolerance_m': 'robot pose (SLAM) this close to the goal counts as arrived [m]',
    'goal_tolerance_m': 'the planner may end the path this close to the goal [m]',
    'nominal_speed_mps': 'expected base speed, sets the per-goal arrival timeout [m/s]',
    'arrival_timeout_factor': 'arrival timeout = factor * path length / nominal speed',
    'arrival_timeout_min_s': 'lower bound of the arrival timeout [s]',
    'arrival_timeout_max_s': 'upper bound of the arrival timeout [s]',
    'progress_timeout_s': 'no approach to the goal and no advance along the path for this '
                          'long: goal blacklisted [s]',
    'progress_min_m': 'approach to the goal, or advance along the path, that counts as '
                      'progress [m]',
    'scan_silence_s': 'no /scan for this long: pause [s]',
    'odom_silence_s': 'no /odom for this long: pause (LoRa telemetry is ~1-2 Hz) [s]',
    'pose_silence_s': 'no robot pose (slam/pose or /tf map→odom with /odom) for this long: '
                      'pause [s]',
    'map_silence_s': 'no /map for this long: pause [s]; 0 = off (SLAM publishes /map only '
                     'when it changed)',
    'silence_limit_s': 'paused for this long: the exploration fails [s]',
    'startup_timeout_s': 'first scan, odometry, map and pose must arrive within this [s]',
    'request_timeout_s': 'answer time allowed to a service call [s]',
    'request_retries': 'retries of a service that does not answer before failing',
    'retry_delay_s': 'pause before asking again after a failure [s]',
    'max_consecutive_failures': 'goals failing in a row before the robot goes home',
    'max_blacklist_clears': 'times the blacklist is cleared when only blacklisted goals remain',
    'max_home_attempts': 'path attempts to the start pose before failing',
    'home_tolerance_m': 'this close to the start pose counts as home [m]',
    'home_retry_s': 'wait between attempts to plan home, so the map can settle [s]',
    'segment_m': 'paths longer than this go to the base in pieces of this length, each '
                 'planned from the fresh SLAM pose, so odometry drift stays small [m]; 0 = off',
    'revisit_radius_m': 'a new goal this close to a goal reached before (or left once its '
                        'frontier was seen) is refused (it is still a frontier, so not '
                        'observable from there) [m]; 0 = off',
    'return_home': 'drive back to the start pose when exploration ends',
    'map_settle_s': 'after arrival, wait for a map this much newer before selecting [s]',
    'map_wait_s': 'never wait longer than this for that map [s]',
    'save_timeout_s': 'answer time allowed to slam/save_map [s]',
    'replan_on_blocked': 'while moving, re-plan to the same goal when the latest /map puts a '
                         'lethal cell on the rest of the path',
    'max_replans_per_goal': 'cap of those re-plans per goal (each new path costs LoRa airtime)',
    'replan_check_period_s': 'check the rest of the path against /map at most this often [s]',
    'replan_deviation_m': 'while moving, re-plan to the same goal when the SLAM pose is this '
                          'far off the path the base follows in odom (slip drift) [m]; 0 = off',
    'seen_stop_m': 'this close to a goal whose frontier the latest /map has seen (at most 5 '
                   'frontier cells left within 1 m of its candidate cell), stop and select the '
                   'next goal instead of driving the last stretch there and back [m]; 0 = off',
    'robot_radius_m': "robot radius for that check (keep equal to the planner's) [m]",
    'inflation_margin_m': "inflation margin for that check (keep equal to the planner's) [m]",
}

NODE_PARAMS = {
    'aoi': ([0.0, 0.0, 0.0, 0.0], 'default area of interest [x_min, x_max, y_min, y_max] in the '
            "map frame [m]; an empty extent (the default) = the frontier node's own default"),
    'autostart': (False, 'start exploring at startup without an Explore goal'),
    'save_map_path': ('', "map prefix saved at the end of an autostarted run ('' = none)"),
    'save_occupied_thresh': (0.65, "SaveMap occupied threshold (keep equal to slam's)"),
    'save_free_thresh': (0.25, "SaveMap free threshold (keep equal to slam's)"),
    'max_speed_mps': (0.0, 'FollowPath max_speed_mps sent to the base (0 = driver default)'),
    'tick_period_s': (0.1, "period of the loop's timeout checks and status publication "
                      '(wall clock) [s]'),
    'clock_stall_timeout_s': (30.0, 'ROS time not advancing for this many wall seconds '
                              'during a run: fail (simulator gone) [s]'),
    'path_frame': ('odom', 'frame of the paths sent to the base: odom (transformed with '
                   'map→odom from /tf, or estimated from slam/pose and /odom) | map'),
    'map_frame': ('map', 'frame of the map, goals and paths'),
    'odom_frame': ('odom', 'odometry frame (child of map_frame on /tf)'),
}


@dataclass(frozen=True)
class ExplorerSettings:
    """Validated node settings: the core's config plus the node's own parameters."""

    config: ExplorerConfig
    aoi: tuple | None
    autostart: bool
    save_map_path: str
    save_thresholds: tuple
    max_speed_mps: float
    tick_period_s: float
    clock_stall_timeout_s: float
    path_frame: str
    map_frame: str
    odom_frame: str


def parameter_table():
    """Return [(name, default, description)] for every parameter, config fields first."""
    defaults = ExplorerConfig()
    table = [(f.name, getattr(defaults, f.name), _CONFIG_HELP[f.name])
             for f in fields(ExplorerConfig)]
    table += [(name, default, text) for name, (default, text) in NODE_PARAMS.items()]
    return table


def _as(name, value, kind):
    if kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f'parameter {name} must be a bool, got {value!r}')
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f'parameter {name} must be an integer, got {value!r}')
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f'parameter {name} must be a number, got {value!r}')
        return float(value)
    if not isinstance(value, str):
        raise ValueError(f'parameter {name} must be a string, got {value!r}')
    return value


def parse_aoi(name, value):
    """Return (x_min, x_max, y_min, y_max) or None for an empty extent; ValueError if bad."""
    try:
        values = [float(v) for v in value]
    except (TypeError, ValueError):
        raise ValueError(f'parameter {name} must be 4 numbers, got {value!r}') from None
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise ValueError(f'parameter {name} must be 4 finite numbers '
                         f'[x_min, x_max, y_min, y_max], got {value!r}')
    x_min, x_max, y_min, y_max = values
    if x_min == x_max and y_min == y_max:
        return None
    if x_min >= x_max or y_min >= y_max:
        raise ValueError(f'parameter {name} needs x_min < x_max and y_min < y_max, got {value!r}')
    return tuple(values)


def settings_from_values(values):
    """Build ExplorerSettings from {name: value}; missing names take their defaults."""
    defaults = ExplorerConfig()
    kinds = {f.name: type(getattr(defaults, f.name)) for f in fields(ExplorerConfig)}
    config = ExplorerConfig(**{
        name: _as(name, values.get(name, getattr(defaults, name)), kind)
        for name, kind in kinds.items()}).validate()
    node = {name: values.get(name, default) for name, (default, _) in NODE_PARAMS.items()}
    settings = ExplorerSettings(
        config=config, aoi=parse_aoi('aoi', node['aoi']),
        autostart=_as('autostart', node['autostart'], bool),
        save_map_path=_as('save_map_path', node['save_map_path'], str),
        save_thresholds=(_as('save_occupied_thresh', node['save_occupied_thresh'], float),
                         _as('save_free_thresh', node['save_free_thresh'], float)),
        max_speed_mps=_as('max_speed_mps', node['max_speed_mps'], float),
        tick_period_s=_as('tick_period_s', node['tick_period_s'], float),
        clock_stall_timeout_s=_as('clock_stall_timeout_s', node['clock_stall_timeout_s'], float),
        path_frame=_as('path_frame', node['path_frame'], str),
        map_frame=_as('map_frame', node['map_frame'], str),
        odom_frame=_as('odom_frame', node['odom_frame'], str))
    for name in ('tick_period_s', 'clock_stall_timeout_s'):
        if not getattr(settings, name) > 0:
            raise ValueError(f'parameter {name} must be > 0, got {getattr(settings, name)}')
    occ, free = settings.save_thresholds
    if not 0.0 <= free < occ <= 1.0:
        raise ValueError('parameters save_free_thresh and save_occupied_thresh need '
                         f'0 <= free < occupied <= 1, got {free} and {occ}')
    if settings.path_frame not in ('odom', 'map'):
        raise ValueError(f'parameter path_frame must be odom or map, got {settings.path_frame!r}')
    if settings.max_speed_mps < 0 or not math.isfinite(settings.max_speed_mps):
        raise ValueError(f'parameter max_speed_mps must be >= 0, got {settings.max_speed_mps}')
    return settings

"""The slam parameters: one declaration per setting, the core config they build, their errors."""

from dataclasses import fields

import pytest

from aslam_common.params import ParameterError, from_values, spec_map
from aslam_common.ros.params import values_from_yaml
from aslam_slam.config import NODES, SlamNodeConfig, SlamParameters, slam_config
from aslam_slam.core.slam import SlamConfig
from aslam_testing import ROOT


def test_every_slam_parameter_is_a_core_field_with_its_default_and_range():
    for f in fields(SlamParameters):
        cls, name = f.metadata['aslam_core']
        core = {c.name: c for c in fields(cls)}[name]
        assert f.default == core.default, f.name
        assert f.metadata['aslam_param'] == core.metadata['aslam_param'], f.name
    assert SlamParameters().to_core() == SlamConfig()
    assert spec_map(SlamParameters)['map_update_distance'].default == \
        SlamConfig().map_update_distance_m


def test_the_package_yaml_gives_the_defaults_and_the_robot_yaml_its_overrides():
    package = values_from_yaml(ROOT / 'aslam_slam' / 'config' / 'slam.yaml', 'slam',
                               NODES['slam'])
    assert slam_config(package) == SlamConfig()
    robot = values_from_yaml(ROOT / 'aslam_bringup' / 'config' / 'slam.yaml', 'slam',
                             NODES['slam'])
    config = slam_config(robot)
    assert config.rest.distance_m == robot['map_update_rest_distance']
    assert config.registration.refine_warmup_m == robot['refine_warmup_m']
    assert config.range_min_m == robot['range_min_m']


@pytest.mark.parametrize('values, name', [
    ({'resolution': 0.0}, 'resolution'),
    ({'map_update_distance': -0.5}, 'map_update_distance'),
    ({'kiss_voxel_size_m': 0.0}, 'kiss_voxel_size_m'),
    ({'max_map_side_m': -1.0}, 'max_map_side_m'),
    ({'hit_depth_m': 0.05}, 'hit_depth_m'),
    ({'range_min_m': 31.0}, 'range_max_m'),
    ({'degenerate_ratio_low': 0.5}, 'degenerate_ratio_high'),
    ({'loop_min_inlier_fraction': 0.0}, 'loop_min_inlier_fraction'),
    ({'coarse_search': 'sometimes'}, 'coarse_search'),
    ({'initial_pose': [0.0, 1.0]}, 'initial_pose'),
    ({'no_such_parameter': 1}, 'no_such_parameter'),
])
def test_bad_values_name_the_ros_parameter(values, name):
    with pytest.raises(ParameterError) as info:
        slam_config(values)
    assert info.value.name == name


def test_node_settings_check_frames_thresholds_and_periods():
    assert slam_config({'map_frame': 'world', 'tf_wait_s': 1.0}) == SlamConfig()
    for values, name in (({'map_frame': '/'}, 'map_frame'),
                         ({'free_thresh': 0.3}, 'free_thresh'),
                         ({'transform_publish_period_s': 0.0}, 'transform_publish_period_s'),
                         ({'transform_timeout_s': -0.1}, 'transform_timeout_s')):
        with pytest.raises(ParameterError) as info:
            from_values(SlamNodeConfig, values)
        assert info.value.name == name

"""Typed parameter configs: checks, cross-field validation, nesting, generated YAML/tables."""

from dataclasses import dataclass

import pytest
import yaml

from aslam_common.params import (
    ParameterError,
    check_fields,
    from_values,
    markdown_table,
    nested,
    param,
    replace,
    require,
    specs,
    to_values,
    yaml_text,
)


@dataclass(frozen=True)
class Inner:
    voxel_m: float = param(0.15, 'voxel size', unit='m', low=0.01, high=2.0)
    threads: int = param(1, 'threads (0 = all cores)', low=0)


@dataclass(frozen=True)
class Outer:
    name: str = param('map', 'frame name')
    mode: str = param('auto', 'search mode', choices=('auto', 'always', 'never'), runtime=True)
    pose: tuple = param((0.0, 0.0, 0.0), 'start pose [x, y, yaw]', length=3)
    sectors: tuple = param((), 'sectors', type='floats')
    low_m: float = param(0.1, 'near limit', unit='m', low=0.0)
    high_m: float = param(30.0, 'far limit', unit='m', low=0.0)
    period_s: float = param(1.0, 'period', unit='s', gt=0.0)
    kiss: Inner = nested(Inner, prefix='kiss_')

    def validate(self):
        require(self.low_m < self.high_m, 'low_m', 'must be below high_m')


def test_defaults_and_flattened_names():
    names = [s.name for s in specs(Outer)]
    assert names == ['name', 'mode', 'pose', 'sectors', 'low_m', 'high_m', 'period_s',
                     'kiss_voxel_m', 'kiss_threads']
    cfg = from_values(Outer)
    assert cfg.kiss.voxel_m == 0.15 and cfg.pose == (0.0, 0.0, 0.0)
    assert to_values(cfg)['kiss_threads'] == 1


@pytest.mark.parametrize(('values', 'name', 'text'), [
    ({'kiss_voxel_m': 5.0}, 'kiss_voxel_m', 'must be <= 2'),
    ({'kiss_threads': -1}, 'kiss_threads', 'must be >= 0'),
    ({'kiss_threads': 1.5}, 'kiss_threads', 'not a int value'),
    ({'mode': 'bogus'}, 'mode', "'bogus' is not one of auto, always, never"),
    ({'pose': [1.0, 2.0]}, 'pose', 'needs 3 values'),
    ({'low_m': float('nan')}, 'low_m', 'must be finite'),
    ({'low_m': 40.0}, 'low_m', 'must be below high_m'),
    ({'nope': 1}, 'nope', 'not a parameter'),
    ({'period_s': 0.0}, 'period_s', 'must be > 0, got 0'),
    ({'name': True}, 'name', 'not a str value'),
])
def test_bad_values_name_the_parameter(values, name, text):
    with pytest.raises(ParameterError) as info:
        from_values(Outer, values)
    assert info.value.name == name
    assert text in str(info.value)


def test_ints_are_accepted_for_floats_and_arrays_become_tuples():
    cfg = from_values(Outer, {'high_m': 20, 'pose': [1, 2, 3], 'sectors': [-90, 90]})
    assert cfg.high_m == 20.0 and isinstance(cfg.high_m, float)
    assert cfg.pose == (1.0, 2.0, 3.0) and cfg.sectors == (-90.0, 90.0)


def test_replace_validates_the_whole_config():
    cfg = from_values(Outer)
    assert replace(cfg, {'mode': 'never'}).mode == 'never'
    with pytest.raises(ParameterError, match='low_m'):
        replace(cfg, {'high_m': 0.05})


def test_generated_yaml_loads_back_to_the_defaults():
    doc = yaml.safe_load(yaml_text('node', [Outer]))
    params = doc['node']['ros__parameters']
    assert from_values(Outer, params) == from_values(Outer)
    assert params['sectors'] == [] and params['kiss_voxel_m'] == 0.15


def test_markdown_table_has_one_row_per_parameter():
    table = markdown_table([Outer]).splitlines()
    assert len(table) == 2 + len(specs(Outer))
    assert '| `mode` | str | `auto` | yes | search mode (one of auto, always, never) |' in table
    assert '`kiss_voxel_m` | float | `0.15` | no | voxel size (m; range [0.01, 2])' in table[-2]


def test_code_built_configs_are_held_to_the_same_ranges():
    @dataclass(frozen=True)
    class Checked:
        period_s: float = param(1.0, 'period', unit='s', gt=0.0)

        def validate(self):
            check_fields(self)

    Checked(period_s=2.0).validate()
    with pytest.raises(ParameterError, match='must be > 0'):
        Checked(period_s=-1.0).validate()
    assert specs(Checked)[0].help() == 'period (s; > 0)'

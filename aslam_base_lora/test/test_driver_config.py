"""base_driver parameter validation: every bad value names its parameter."""

import pytest

from aslam_base_lora.core.driver_config import (
    INSECURE_TEST_KEY,
    PARAMETERS,
    read_key,
    settings_from_values,
)


def values(tmp_path, **over):
    key = tmp_path / 'k'
    key.write_bytes(b'x' * 32)
    v = {name: default for name, default, _ in PARAMETERS}
    v['key_file'] = str(key)
    v.update(over)
    return v


def test_defaults_are_valid(tmp_path):
    s = settings_from_values(values(tmp_path))
    assert s.band.duty_limit == 0.1 and s.link.max_packet == 58
    assert s.key == b'x' * 32 and not s.insecure
    assert s.geometry.lever_m == pytest.approx(0.4)


def test_every_parameter_is_documented():
    names = [n for n, _, _ in PARAMETERS]
    assert len(names) == len(set(names))
    assert all(text for _, _, text in PARAMETERS)


@pytest.mark.parametrize('over, name', [
    ({'port': ' '}, 'port'), ({'baud': 0}, 'baud'), ({'sf': 4}, 'sf'), ({'cr': 5}, 'cr'),
    ({'bw_khz': 300.0}, 'bw_khz'), ({'region': 'CN470'}, 'region'),
    ({'sub_band': 'g5'}, 'sub_band'), ({'max_packet': 300}, 'max_packet'),
    ({'max_packet': 39}, 'max_packet'), ({'wheel_radius': 0.0}, 'wheel_radius'),
    ({'b': -1.0}, 'b'), ({'command_timeout': 0.0}, 'command_timeout'),
    ({'keepalive_period': 1.5}, 'keepalive_period'), ({'backoff': 0.5}, 'backoff'),
    ({'velocity_share': 0.0}, 'velocity_share'), ({'max_retries': -1}, 'max_retries'),
    ({'pose_covariance_diagonal': [0.1] * 5}, 'pose_covariance_diagonal'),
    ({'odom_frame': '/'}, 'odom_frame'), ({'telemetry_period': float('nan')},
                                           'telemetry_period'),
    ({'key_file': ''}, 'key_file'), ({'key_file': '/nonexistent/key'}, 'key_file'),
    ({'region': 'US915', 'sub_band': 'hopping', 'sf': 12}, 'sf'),
    ({'region': 'US915', 'sub_band': 'hopping', 'sf': 9, 'max_packet': 240}, 'max_packet'),
])
def test_bad_value_names_the_parameter(tmp_path, over, name):
    with pytest.raises(ValueError, match=f"'{name}'"):
        settings_from_values(values(tmp_path, **over))


def test_short_key_refused_and_not_echoed(tmp_path):
    short = tmp_path / 'short'
    short.write_bytes(b'secret-bytes')
    with pytest.raises(ValueError) as info:
        read_key(str(short))
    assert 'secret' not in str(info.value) and "'key_file'" in str(info.value)


def test_insecure_flag_uses_the_public_test_key(tmp_path):
    s = settings_from_values(values(tmp_path, key_file='', insecure_no_key=True))
    assert s.insecure and s.key == INSECURE_TEST_KEY

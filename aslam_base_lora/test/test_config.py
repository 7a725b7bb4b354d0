"""base_driver parameters (BaseDriverConfig): every bad value names its parameter."""

import pytest

from aslam_base_lora.config import INSECURE_TEST_KEY, NODES, BaseDriverConfig, read_key
from aslam_common.params import ParameterError, from_values, specs


def config(tmp_path, **over):
    key = tmp_path / 'k'
    key.write_bytes(b'x' * 32)
    key.chmod(0o600)
    return from_values(BaseDriverConfig, {'key_file': str(key), **over})


def test_defaults_are_valid(tmp_path):
    cfg = config(tmp_path)
    assert cfg.band().duty_limit == 0.1 and cfg.link_config().max_packet == 58
    assert cfg.key() == b'x' * 32 and not cfg.insecure_no_key
    assert cfg.geometry().lever_m == pytest.approx(0.4)
    assert cfg.radio().describe() == 'SF7/125kHz CR4/5 preamble 8'
    assert cfg.duty_window() is None


def test_node_table_and_names():
    assert NODES == {'base_driver': (BaseDriverConfig,)}
    names = [s.name for s in specs(BaseDriverConfig)]
    assert len(names) == 48 and len(set(names)) == 48
    assert [s.name for s in specs(BaseDriverConfig) if s.runtime] == [
        'path_simplify_tolerance_m']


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
    ({'region': 'US915', 'sub_band': 'hopping', 'sf': 12}, 'sf'),
    ({'region': 'US915', 'sub_band': 'hopping', 'sf': 9, 'max_packet': 240}, 'max_packet'),
])
def test_bad_value_names_the_parameter(tmp_path, over, name):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        config(tmp_path, **over)


@pytest.mark.parametrize('key_file', ['', '/nonexistent/key'])
def test_unusable_key_file_names_key_file(tmp_path, key_file):
    with pytest.raises(ParameterError, match="'key_file'"):
        config(tmp_path, key_file=key_file).key()


def test_short_key_refused_and_not_echoed(tmp_path):
    short = tmp_path / 'short'
    short.write_bytes(b'secret-bytes')
    short.chmod(0o600)
    with pytest.raises(ValueError) as info:
        read_key(str(short))
    assert 'secret' not in str(info.value) and "'key_file'" in str(info.value)


def test_insecure_flag_uses_the_public_test_key(tmp_path):
    cfg = config(tmp_path, key_file='', insecure_no_key=True)
    assert cfg.insecure_no_key and cfg.key() == INSECURE_TEST_KEY


def test_frame_ids_lose_a_leading_slash(tmp_path):
    assert config(tmp_path, map_frame='/map').frame_id('map_frame') == 'map'


@pytest.mark.parametrize('mode', [0o644, 0o666])
def test_key_readable_by_others_is_refused_naming_key_file(tmp_path, mode):
    cfg = config(tmp_path)
    (tmp_path / 'k').chmod(mode)
    with pytest.raises(ParameterError, match="'key_file'") as info:
        cfg.key()
    assert f'chmod 600 {tmp_path / "k"}' in str(info.value)

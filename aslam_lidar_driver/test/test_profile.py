"""PROFILEFORMAT parser and builder: the reference example, any mask, several sectors."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_lidar_driver.core.profile import (
    KNOWN_BITS,
    Field,
    Profile,
    ProfileError,
    Sector,
    build_profile,
    expected_length,
    parse_profile,
)
from aslam_lidar_driver.core.services import MotorMode, SensorMode
from aslam_lidar_driver.core.usp_codec import StreamDecoder, UspError

# reference/ld_oem_1000_protocol.md §4.4: format 0x39FF, 1 sector, 3 points, 90.0 -> 91.0 deg.
REFERENCE_FRAME = bytes.fromhex(
    '02 55 53 50 00 00 00 24 83 01 39 FF 00 01 00 05 01 2C 00 00 00 00 00 08 00 03 1F 40'
    '05 A0 02 00 02 80 03 00 1F 40 05 B0 00 00 00 03 F6')


def test_reference_profile_decodes():
    (payload,) = StreamDecoder().feed(REFERENCE_FRAME)
    profile = parse_profile(payload)
    assert profile.profile_format == 0x39FF
    assert (profile.profile_sent, profile.profile_count, profile.layer) == (5, 300, 0)
    (sector,) = profile.sectors
    assert (sector.sector_num, sector.step_ticks, sector.n_points) == (0, 8, 3)
    assert (sector.t_start_ms, sector.t_end_ms) == (8000, 8000)
    assert (sector.start_dir_ticks, sector.end_dir_ticks) == (1440, 1456)
    assert list(sector.distance_raw / 256.0) == [2.0, 2.5, 3.0]
    assert sector.echo_raw is None and sector.direction_raw is None
    assert profile.sensor_mode == SensorMode.MEASURE and profile.motor_mode == MotorMode.OK
    assert build_profile(profile) == payload
    assert expected_length(payload) == len(payload)


def _sector(rng, fmt, n):
    def column():
        return rng.integers(0, 65536, n).astype(np.uint16)
    return Sector(
        sector_num=int(rng.integers(0, 8)) if fmt & Field.SECTORNUM else None,
        step_ticks=int(rng.integers(2, 17)) if fmt & Field.DIRSTEP else None,
        n_points=n,
        t_start_ms=int(rng.integers(0, 65536)) if fmt & Field.TSTART else None,
        start_dir_ticks=int(rng.integers(0, 5760)) if fmt & Field.STARTDIR else None,
        distance_raw=column() if fmt & Field.DISTANCE else None,
        direction_raw=column() if fmt & Field.DIRECTION else None,
        echo_raw=column() if fmt & Field.ECHO else None,
        t_end_ms=int(rng.integers(0, 65536)) if fmt & Field.TEND else None,
        end_dir_ticks=int(rng.integers(0, 5760)) if fmt & Field.ENDDIR else None)


def _assert_same(a, b):
    assert a.profile_format == b.profile_format
    assert (a.profile_sent, a.profile_count, a.layer, a.status) == (
        b.profile_sent, b.profile_count, b.layer, b.status)
    assert len(a.sectors) == len(b.sectors)
    for x, y in zip(a.sectors, b.sectors):
        for name in ('sector_num', 'step_ticks', 'n_points', 't_start_ms', 'start_dir_ticks',
                     't_end_ms', 'end_dir_ticks'):
            assert getattr(x, name) == getattr(y, name), name
        for name in ('distance_raw', 'direction_raw', 'echo_raw'):
            u, v = getattr(x, name), getattr(y, name)
            assert (u is None) == (v is None) or (x.n_points == 0), name
            if u is not None and v is not None:
                assert np.array_equal(u, v), name


@settings(max_examples=200, deadline=None)
@given(st.integers(0, KNOWN_BITS), st.lists(st.integers(0, 50), min_size=0, max_size=8),
       st.integers(0, 2 ** 32 - 1))
def test_any_format_round_trips(fmt, counts, seed):
    fmt |= Field.POINTNUM  # without it several sectors need a hint (tested below)
    rng = np.random.default_rng(seed)
    profile = Profile(fmt, [_sector(rng, fmt, n) for n in counts],
                      int(rng.integers(0, 65536)) if fmt & Field.PROFILESENT else None,
                      int(rng.integers(0, 65536)) if fmt & Field.PROFILECOUNT else None,
                      0 if fmt & Field.LAYERNUM else None,
                      bytes(rng.integers(0, 256, 4, dtype=np.uint8)) if fmt & Field.SENSTAT
                      else None)
    payload = build_profile(profile)
    assert expected_length(payload) == len(payload)
    _assert_same(parse_profile(payload), profile)


def test_without_pointnum_single_sector_uses_length_and_several_need_a_hint():
    fmt = 0x3DFF & ~Field.POINTNUM
    rng = np.random.default_rng(3)
    one = Profile(fmt, [_sector(rng, fmt, 17)], 1, 1, 0, bytes(4))
    _assert_same(parse_profile(build_profile(one)), one)
    two = Profile(fmt, [_sector(rng, fmt, 5), _sector(rng, fmt, 0), _sector(rng, fmt, 9)],
                  1, 1, 0, bytes(4))
    payload = build_profile(two)
    with pytest.raises(ProfileError):
        parse_profile(payload)
    _assert_same(parse_profile(payload, points_hint=[5, 0, 9]), two)
    assert expected_length(payload) is None


def test_full_resolution_range_echo_profile():
    rng = np.random.default_rng(0)
    profile = Profile(0x3DFF, [_sector(rng, 0x3DFF, 2881)], 1, 1, 0, bytes(4))
    payload = build_profile(profile)
    assert len(payload) == 12 + 14 + 4 * 2881 + 4
    _assert_same(parse_profile(payload), profile)


@pytest.mark.parametrize('mutate', [
    lambda p: p[:-1],                      # truncated
    lambda p: p + b'\x00',                 # trailing byte
    lambda p: p[:2] + b'\xC0\x00' + p[4:],  # unknown format bits 14-15
    lambda p: p[:4] + b'\x00\x09' + p[6:],  # 9 sectors
    lambda p: b'\x83\x02' + p[2:],         # not a GET_PROFILE reply
    lambda p: p[:5],                       # shorter than the header
])
def test_malformed_profiles_raise_profile_error(mutate):
    (payload,) = StreamDecoder().feed(REFERENCE_FRAME)
    with pytest.raises(ProfileError):
        parse_profile(mutate(payload))
    assert issubclass(ProfileError, UspError)

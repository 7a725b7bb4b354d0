"""PROFILEFORMAT parser and builder: any mask, several sectors, the size bounds."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_usp.profile import (
    KNOWN_BITS,
    Field,
    Profile,
    ProfileError,
    Sector,
    build_profile,
    expected_length,
    parse_profile,
)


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

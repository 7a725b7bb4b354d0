"""Decoder fuzzing: random and mutated streams never raise anything but UspError."""

import random

from fuzz_streams import BUFFER_BOUND, fuzz, make_case, run_case

from aslam_lidar_driver.core.usp_codec import StreamDecoder


def test_random_and_mutated_streams_raise_only_codec_errors():
    unexpected, largest = fuzz(2000, seed=1)
    assert not unexpected, unexpected[:3]
    assert largest <= BUFFER_BOUND


def test_cases_really_contain_decodable_telegrams():
    """The fuzzer must exercise the parsers, not only the resync path."""
    rng = random.Random(2)
    decoded = 0
    for _ in range(50):
        decoder = StreamDecoder()
        decoded += len(decoder.feed(make_case(rng)))
    assert decoded > 100


def test_huge_garbage_keeps_the_buffer_bounded():
    rng = random.Random(3)
    data = bytes(rng.getrandbits(8) for _ in range(200_000)) + b'\x02USP\x00\x00\x4e\x20'
    unexpected, largest = run_case(data, rng)
    assert not unexpected
    assert largest <= BUFFER_BOUND

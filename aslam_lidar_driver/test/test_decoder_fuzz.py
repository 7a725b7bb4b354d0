"""Decoder fuzzing: random and mutated streams never raise anything but UspError.

The streams come from the emulator's device model; every payload goes through the aslam_usp
parsers and, for profiles, the driver's scan conversion, as on the driver's receive path.
"""

import random

from aslam_lidar_driver.core.scan import profile_to_scan
from aslam_sim.ld_oem.device import LdOemDevice
from aslam_testing.usp_streams import BUFFER_BOUND, StreamFuzzer, parse_reply
from aslam_usp.codec import StreamDecoder
from aslam_usp.profile import Profile


def driver_consume(payload):
    """Parse a payload as the driver does, converting profiles to scan fields."""
    parsed = parse_reply(payload)
    if isinstance(parsed, Profile):
        profile_to_scan(parsed, 8, 10, 250.0, echo=True)


FUZZER = StreamFuzzer(LdOemDevice, driver_consume)


def test_random_and_mutated_streams_raise_only_codec_errors():
    unexpected, largest = FUZZER.fuzz(2000, seed=1)
    assert not unexpected, unexpected[:3]
    assert largest <= BUFFER_BOUND


def test_cases_really_contain_decodable_telegrams():
    """The fuzzer must exercise the parsers, not only the resync path."""
    rng = random.Random(2)
    decoded = 0
    for _ in range(50):
        decoder = StreamDecoder()
        decoded += len(decoder.feed(FUZZER.make_case(rng)))
    assert decoded > 100


def test_huge_garbage_keeps_the_buffer_bounded():
    rng = random.Random(3)
    data = bytes(rng.getrandbits(8) for _ in range(200_000)) + b'\x02USP\x00\x00\x4e\x20'
    unexpected, largest = FUZZER.run_case(data, rng)
    assert not unexpected
    assert largest <= BUFFER_BOUND

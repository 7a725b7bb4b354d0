"""Base clock -> host time: minimum-latency offset, wrap, clock jumps."""

import random

import pytest

from aslam_lora_protocol.timesync import BaseClockMapper


def test_stamps_are_measurement_times():
    rng = random.Random(0)
    mapper = BaseClockMapper()
    offset = 100.0          # host = base + 100 s
    for k in range(30):
        base_s = k * 1.0
        arrival = base_s + offset + 0.07 + rng.uniform(0.0, 0.3)    # 70 ms air + jitter
        stamp = mapper.observe(int(base_s * 1000), arrival, toa_s=0.07)
        assert stamp <= arrival
    assert stamp == pytest.approx(29.0 + offset, abs=0.05)


def test_32_bit_wrap_and_jump():
    mapper = BaseClockMapper()
    a = mapper.observe(0xFFFFFF00, 10.0)
    b = mapper.observe(0x00000100, 10.512)
    assert b - a == pytest.approx(0.512, abs=1e-3)
    c = mapper.observe(0x00000200, 500.0)         # host clock jumped (sim time started)
    assert c == pytest.approx(500.0)

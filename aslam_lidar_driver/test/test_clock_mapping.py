"""Device clock mapping: 16-bit wrap, offset from receive times, stamps never backwards."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_lidar_driver.core.clock_mapping import DeviceClockMapping


def test_unwrap_crosses_the_16_bit_wrap():
    mapping = DeviceClockMapping()
    values = [65000, 65500, 100, 30000, 60000, 20, 10]  # steps < 32.768 s, last one back
    out = [mapping.unwrap(v) for v in values]
    assert out == [65000, 65500, 65636, 95536, 125536, 131092, 131082]


def test_stamps_follow_device_time_plus_minimum_delay():
    mapping = DeviceClockMapping()
    rng = np.random.default_rng(0)
    offset = 1234.5
    stamps = []
    for k in range(200):
        device_ms = (40000 + 100 * k) % 65536  # the raw clock wraps after k = 255
        end_s = 0.1
        true_device_s = (40000 + 100 * k) / 1000.0 + end_s
        receive = true_device_s + offset + 0.002 + rng.exponential(0.003)
        stamps.append(mapping.stamp(device_ms, 0.0, end_s, receive))
    stamps = np.array(stamps)
    truth = (40000 + 100 * np.arange(200)) / 1000.0 + offset
    # after a few samples the window minimum is within ~3 ms of the true transport delay
    assert np.abs(stamps[20:] - truth[20:] - 0.002).max() < 0.003
    assert (np.diff(stamps) > 0).all()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 65535), st.floats(0.0, 0.2), st.floats(-5.0, 5.0)),
                min_size=1, max_size=60),
       st.integers(0, 10))
def test_stamps_never_go_backwards(samples, reset_at):
    """Whatever the device clock and receive times do, output stamps strictly increase."""
    mapping = DeviceClockMapping(window=8)
    host = 100.0
    last = -np.inf
    for i, (raw_ms, end_s, jump_s) in enumerate(samples):
        if i == reset_at:
            mapping.reset()  # reconnect: the device may have rebooted
        host += abs(jump_s) * 0.1 if i % 3 else jump_s
        stamp = mapping.stamp(raw_ms, 0.0, end_s, host)
        assert stamp > last
        last = stamp


def test_offset_falls_at_once_and_rises_slowly():
    mapping = DeviceClockMapping(window=4)
    mapping.observe(0.0, 10.0)
    assert mapping.offset_s == 10.0
    mapping.observe(1.0, 10.5)  # a faster delivery: the old bound was too late
    assert mapping.offset_s == 9.5
    for k in range(2, 8):  # the low sample leaves the window: rise by MAX_RISE_S per sample
        mapping.observe(float(k), k + 9.52)
    assert mapping.offset_s == pytest.approx(9.5 + 0.0005 * 3, abs=1e-9)  # 3 samples later
    jumped = DeviceClockMapping(window=2)
    jumped.observe(0.0, 10.0)
    jumped.observe(1.0, 31.0)
    assert jumped.offset_s == 10.0  # one late sample proves nothing
    jumped.observe(2.0, 32.0)  # the window agrees: 30 s off is a jump, taken over at once
    assert jumped.offset_s == 30.0


def test_to_host_needs_an_observation():
    with pytest.raises(ValueError):
        DeviceClockMapping().to_host(1.0)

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
    for k in range(2, 8):  # the low sample leaves the window: rise by a tenth of the gap
        mapping.observe(float(k), k + 9.52)
    assert mapping.offset_s == pytest.approx(9.52 - 0.02 * 0.9 ** 3, abs=1e-9)  # 3 samples later
    for k in range(8, 100):
        mapping.observe(float(k), k + 9.52)
    assert mapping.offset_s == pytest.approx(9.52, abs=1e-9)   # the last 0.5 ms steps reach it
    jumped = DeviceClockMapping(window=2)
    jumped.observe(0.0, 10.0)
    jumped.observe(1.0, 31.0)
    assert jumped.offset_s == 10.0  # one late sample proves nothing
    jumped.observe(2.0, 32.0)  # the window agrees: 30 s off is a jump, taken over at once
    assert jumped.offset_s == 30.0


def sim_time_stamps(stall_at_s, stall_s, duration_s=40.0, motor_hz=5.0, speed=2.0):
    """Stamps of a 5 Hz scanner read by a driver on sim time, and each scan's true sim time.

    The host clock is the last /clock (every 20 ms wall, 40 ms sim); at stall_at_s it stands
    still for stall_s (an overloaded machine: /clock not published or not yet taken).
    """
    mapping = DeviceClockMapping()
    period = 1.0 / motor_hz
    stamps, truth = [], []
    for k in range(int(duration_s * motor_hz)):
        measured = 3.0 + k * period                   # sim time of the scan's last point
        arrival = measured + 0.004 * speed            # 4 ms wall on the socket
        host = np.floor(arrival / (0.02 * speed)) * 0.02 * speed
        if stall_at_s <= arrival < stall_at_s + stall_s:
            host = np.floor(stall_at_s / (0.02 * speed)) * 0.02 * speed
        device_ms = int(round((measured - 2.0) * 1000)) % 65536
        stamps.append(mapping.stamp(device_ms, -period, 0.0, host))
        truth.append(measured - period)
    return np.array(stamps), np.array(truth)


@pytest.mark.parametrize('stall_at_s', [3.2, 15.0])
def test_a_host_clock_that_stands_still_for_a_while_does_not_hold_the_stamps_back(stall_at_s):
    """Half a second of a frozen /clock costs a few seconds of stamps at most.

    A demo under load stamped its scans 0.48 s early for the whole run (the window minimum,
    and a rise of 0.5 ms per profile), at start-up or later.
    """
    stamps, truth = sim_time_stamps(stall_at_s, 0.5)
    error = stamps - truth
    clean, _ = sim_time_stamps(stall_at_s, 0.0)
    assert np.abs(clean - truth).max() < 0.05          # /clock steps: at most one 40 ms step
    after = (truth > stall_at_s + 0.5 + 6.0)
    assert np.abs(error[after]).max() < 0.05, error[after].min()
    assert (np.diff(stamps) > 0).all()


def test_to_host_needs_an_observation():
    with pytest.raises(ValueError):
        DeviceClockMapping().to_host(1.0)

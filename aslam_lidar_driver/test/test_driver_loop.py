"""DriverLoop against the emulator (no ROS): stamps, clock wrap, stall, clock gating, stop."""

import threading
import time

import numpy as np
import pytest

from aslam_lidar_driver.core.config import DriverConfig
from aslam_lidar_driver.core.driver_loop import DriverLoop
from aslam_sim.ld_oem_emulator import LdOemEmulator
from aslam_testing import wait_for
from aslam_usp.services import SensorMode, Service


class Recorder:
    """Collects (fields, stamp) pairs from the loop's worker thread."""

    def __init__(self):
        self.lock = threading.Lock()
        self.scans = []

    def __call__(self, fields, stamp_s):
        with self.lock:
            self.scans.append((time.monotonic(), fields, stamp_s))

    def count(self):
        with self.lock:
            return len(self.scans)


@pytest.fixture
def loop_with_emulator():
    made = []

    def _make(now_s=time.time, **emulator_options):
        emu = LdOemEmulator(ranges_fn=lambda a: 3.0 + np.sin(a), **emulator_options).start()
        cfg = DriverConfig(host='127.0.0.1', port=emu.port, stream_timeout_s=0.4,
                           reply_timeout_s=0.5)
        recorder = Recorder()
        loop = DriverLoop(cfg, recorder, now_s)
        loop.start()
        made.append((loop, emu))
        return loop, emu, recorder

    yield _make
    for loop, emu in made:
        loop.stop()
        emu.stop()


def test_stamps_track_host_time_across_the_device_clock_wrap(loop_with_emulator):
    loop, emu, rec = loop_with_emulator(clock_start_ms=64800)  # wraps after ~0.7 s
    assert wait_for(lambda: rec.count() >= 15, 10.0)
    stamps = np.array([s for _, _, s in rec.scans])
    received = np.array([t for t, _, _ in rec.scans])
    assert (np.diff(stamps) > 0).all()
    assert np.diff(stamps) == pytest.approx(0.1, abs=0.01)
    # a mistaken wrap would put a stamp 65.536 s off; the receiving thread's scheduling
    # delay under CPU load reached 0.08 s in a CI dry run
    lag = (received - received[0]) - (stamps - stamps[0])
    assert np.abs(lag).max() < 0.25
    assert abs(stamps[-1] - time.time()) < 0.5


def test_stall_reconnects_and_nothing_is_delivered_meanwhile(loop_with_emulator):
    loop, emu, rec = loop_with_emulator()
    assert wait_for(lambda: rec.count() >= 3, 10.0)
    emu.stall(1.0)
    stalled = time.monotonic()
    before = rec.count()
    time.sleep(0.8)
    assert rec.count() <= before + 1  # at most one profile was already on its way
    assert wait_for(lambda: loop.status().sessions >= 2, 10.0)
    assert wait_for(lambda: rec.scans[-1][0] > stalled + 1.0, 10.0)
    assert loop.status().link_losses >= 1


def test_scans_wait_for_a_valid_host_clock(loop_with_emulator):
    clock = {'now': None}
    loop, emu, rec = loop_with_emulator(now_s=lambda: clock['now'])
    assert wait_for(lambda: loop.status().waiting_for_clock >= 3, 10.0)
    assert rec.count() == 0
    clock['now'] = 50.0
    assert wait_for(lambda: rec.count() >= 2, 10.0)
    assert rec.scans[-1][2] > 49.0


def test_stop_parks_the_device(loop_with_emulator):
    loop, emu, rec = loop_with_emulator()
    assert wait_for(lambda: rec.count() >= 2, 10.0)
    assert loop.status().state == 'streaming'
    loop.stop()
    assert loop.status().state == 'stopped'
    assert emu.services_received()[-3:] == [Service.CANCEL_PROFILE, Service.TRANS_ROTATE,
                                            Service.TRANS_IDLE]
    assert emu.device.state.mode == SensorMode.IDLE

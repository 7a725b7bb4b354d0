"""LdOemSession against the emulator over real TCP: start-up paths, faults, timeouts."""

import socket
import threading
import time

import numpy as np
import pytest

from aslam_lidar_driver.core.config import DriverConfig
from aslam_lidar_driver.core.scan import profile_to_scan
from aslam_lidar_driver.core.session import DeviceError, LdOemSession, LinkError
from aslam_sim.ld_oem_emulator import LdOemEmulator
from aslam_usp import services as svc
from aslam_usp.services import SensorMode, Service


def scene(angles_rad):
    """Return 2 m + 1 m x cos(laser angle): a range pattern that shows any angle mistake."""
    return 2.0 + np.cos(angles_rad)


@pytest.fixture
def emulator():
    started = []

    def _start(**options):
        emu = LdOemEmulator(ranges_fn=scene, **options).start()
        started.append(emu)
        return emu

    yield _start
    for emu in started:
        emu.stop()


def _config(emu, **kwargs):
    kwargs.setdefault('reply_timeout_s', 1.0)
    return DriverConfig(host='127.0.0.1', port=emu.port, **kwargs)


def _check_scan(cfg, profile):
    fields = profile_to_scan(profile, cfg.step_ticks, cfg.motor_hz, cfg.range_max_m, cfg.echo)
    angles = fields.angle_min_rad + np.arange(len(fields.ranges)) * fields.angle_increment_rad
    measured = np.isfinite(fields.ranges)
    assert np.abs(fields.ranges[measured] - scene(angles[measured])).max() <= 1 / 256
    return fields


def test_start_up_stream_and_park(emulator):
    emu = emulator()
    cfg = _config(emu, echo=True)
    session = LdOemSession(cfg)
    session.connect()
    info = session.initialize()
    assert info.identity['sensor_name'] == 'LD-OEM1000'
    assert info.mode_at_connect == SensorMode.IDLE and not info.reconfigured
    sent = []
    for _ in range(3):
        profile = session.read_profile()
        fields = _check_scan(cfg, profile)
        assert len(fields.ranges) == 720 and len(fields.intensities) == 720
        sent.append(profile.profile_sent)
    assert np.diff(sent).tolist() == [1, 1] and session.missed_profiles == 0
    session.close()
    assert emu.services_received()[-3:] == [Service.CANCEL_PROFILE, Service.TRANS_ROTATE,
                                            Service.TRANS_IDLE]
    assert emu.device.state.mode == SensorMode.IDLE


def test_device_left_measuring_by_a_vanished_client_is_reinitialised(emulator):
    emu = emulator()
    cfg = _config(emu)
    first = LdOemSession(cfg)
    first.connect()
    first.initialize()
    first.read_profile()
    first.close(graceful=False)  # like a crashed host: the device keeps measuring
    assert emu.device.state.mode == SensorMode.MEASURE
    second = LdOemSession(cfg)
    second.connect()
    assert second.initialize().mode_at_connect == SensorMode.MEASURE
    _check_scan(cfg, second.read_profile())
    second.close()


def test_configuration_is_written_once_and_only_when_it_differs(emulator):
    emu = emulator()
    cfg = _config(emu, angle_step_deg=0.25, sectors_deg=(-135.0, 134.75), motor_hz=10)
    session = LdOemSession(cfg)
    session.connect()
    assert session.initialize().reconfigured
    fields = _check_scan(cfg, session.read_profile())
    assert fields.angle_min_rad == pytest.approx(np.radians(-135.0))
    assert fields.angle_max_rad == pytest.approx(np.radians(134.75))
    session.close()
    assert emu.device.flash_step_ticks == 4
    again = LdOemSession(cfg)
    again.connect()
    assert not again.initialize().reconfigured
    again.close()
    assert emu.services_received().count(Service.SET_CONFIG) == 1


def test_refused_trans_measure_names_the_reason(emulator):
    emu = emulator()
    emu.device.measure_result = lambda: 2
    session = LdOemSession(_config(emu))
    session.connect()
    with pytest.raises(DeviceError, match='mean pulse frequency too high'):
        session.initialize()
    session.close()


def test_motor_spin_up_is_awaited(emulator):
    emu = emulator(spinup_s=0.3)
    session = LdOemSession(_config(emu))
    session.connect()
    start = time.monotonic()
    session.initialize()
    assert time.monotonic() - start >= 0.25
    session.read_profile()
    session.close()


def test_motor_that_never_spins_up_is_a_device_error(emulator):
    emu = emulator(spinup_s=30.0)
    session = LdOemSession(_config(emu, reply_timeout_s=0.3))
    session.connect()
    with pytest.raises(DeviceError, match='motor'):
        session.initialize()
    session.close()


def test_corrupted_split_and_noisy_stream_still_delivers_only_good_profiles(emulator):
    emu = emulator(split_max_bytes=97, seed=4)
    cfg = _config(emu, reply_timeout_s=0.5)
    session = LdOemSession(cfg)
    session.connect()
    session.initialize()  # through a link that cuts every telegram into small segments
    emu.corrupt_prob, emu.garbage_prob = 0.3, 0.3
    for _ in range(12):
        _check_scan(cfg, session.read_profile(timeout_s=2.0))
    assert session.decoder.dropped_telegrams > 0 and session.decoder.dropped_bytes > 0
    session.close()


def test_silent_device_is_a_link_error_within_the_stream_timeout(emulator):
    emu = emulator()
    session = LdOemSession(_config(emu, stream_timeout_s=0.3))
    session.connect()
    session.initialize()
    session.read_profile()
    emu.stall(5.0)
    start = time.monotonic()
    with pytest.raises(LinkError, match='no profile'):
        for _ in range(5):
            session.read_profile()
    assert time.monotonic() - start < 1.0
    session.close(graceful=False)


def test_dropped_connection_is_a_link_error(emulator):
    emu = emulator()
    session = LdOemSession(_config(emu))
    session.connect()
    session.initialize()
    emu.drop_connection()
    with pytest.raises(LinkError):
        for _ in range(5):
            session.read_profile()
    session.close()


def test_refused_connect_and_unanswered_request_fail_fast():
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        free_port = probe.getsockname()[1]
    cfg = DriverConfig(host='127.0.0.1', port=free_port, connect_timeout_s=0.5)
    with pytest.raises(LinkError, match='connect'):
        LdOemSession(cfg).connect()
    with socket.socket() as mute:  # accepts, never answers
        mute.bind(('127.0.0.1', 0))
        mute.listen(1)
        cfg = DriverConfig(host='127.0.0.1', port=mute.getsockname()[1], reply_timeout_s=0.3)
        session = LdOemSession(cfg)
        session.connect()
        start = time.monotonic()
        with pytest.raises(LinkError, match='GET_STATUS'):
            session.initialize()
        assert time.monotonic() - start < 0.8
        session.close()


def test_stop_event_interrupts_a_waiting_session(emulator):
    emu = emulator()
    stop = threading.Event()
    session = LdOemSession(_config(emu, stream_timeout_s=30.0), stop)
    session.connect()
    session.initialize()
    emu.stall(30.0)
    threading.Timer(0.2, stop.set).start()
    start = time.monotonic()
    with pytest.raises(Exception) as info:
        while True:
            session.read_profile()
    assert type(info.value).__name__ == 'SessionStoppedError'
    assert time.monotonic() - start < 1.0
    session.close(graceful=False)


def test_replies_to_every_documented_service(emulator):
    """The session's request() matches replies (code | 0x80) for the whole service list."""
    emu = emulator()
    session = LdOemSession(_config(emu))
    session.connect()
    for request in (svc.get_status(), svc.get_identification(0x0022), svc.get_config(),
                    svc.get_config(svc.CONFIG_KEY_ETHERNET), svc.get_function(0),
                    svc.set_time_abs(1234), svc.get_sync_clock(), svc.set_signal(0),
                    svc.do_reset(2)):
        reply = session.request(request)
        assert svc.service_of(reply) == svc.service_of(request) | 0x8000
    assert svc.parse_clock(session.request(svc.get_sync_clock())) - 1234 in range(0, 1000)
    session.close()

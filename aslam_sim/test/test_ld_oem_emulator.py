"""LD-OEM 1000 emulator: protocol rules, result codes, sim-time streaming, clients, faults.

The emulator is checked through a small client written on aslam_usp alone, not through the
driver's session: both sides meet only in the protocol package and its golden vectors.
"""

import select
import socket
import threading
import time

import numpy as np
import pytest

from aslam_sim.clock import SimClock
from aslam_sim.ld_oem.device import LdOemDevice
from aslam_sim.ld_oem_emulator import LdOemEmulator
from aslam_sim.raycast import Scanner, cast_rays
from aslam_sim.robot import RobotBody
from aslam_sim.simulation import Simulation
from aslam_sim.world import World
from aslam_usp import services as svc
from aslam_usp.angles import TICKS_PER_REV, device_to_laser_rad
from aslam_usp.codec import StreamDecoder, encode_telegram
from aslam_usp.profile import PROFILE_REPLY, RANGE_ECHO_FORMAT, RANGE_FORMAT, parse_profile
from aslam_usp.replies import plausible_reply
from aslam_usp.services import MotorMode, SensorMode

NO_ECHO_RAW = 250 * 256  # at or beyond 250 m: no return


class LinkError(Exception):
    """No reply in time, or the emulator closed or refused the connection."""


class UspClient:
    """A minimal host: send requests, match replies (code | 0x80), read streamed profiles."""

    def __init__(self, port, reply_timeout_s=0.5):
        self.reply_timeout_s = reply_timeout_s
        self._decoder = StreamDecoder(validator=plausible_reply)
        self._pending = []
        try:
            self._sock = socket.create_connection(('127.0.0.1', port), timeout=2.0)
        except OSError as exc:
            raise LinkError(f'connect failed: {exc}') from None

    def request(self, payload, timeout_s=None):
        """Send payload and return the reply to it, skipping profiles in between."""
        try:
            self._sock.sendall(encode_telegram(payload))
        except OSError as exc:
            raise LinkError(f'send failed: {exc}') from None
        want = svc.reply_service(svc.service_of(payload))
        return self._next(lambda p: svc.service_of(p) == want,
                          self.reply_timeout_s if timeout_s is None else timeout_s)

    def read_profile(self, timeout_s=2.0):
        """Return the next streamed profile, parsed."""
        return parse_profile(self._next(lambda p: svc.service_of(p) == PROFILE_REPLY
                                        and len(p) > 4, timeout_s))

    def start(self, motor_hz=10, echo=False):
        """Go IDLE -> ROTATE -> MEASURE at motor_hz (flash sectors) and start the stream."""
        self.request(svc.trans_idle())
        assert svc.first_word(self.request(svc.set_config_global(1, motor_hz, 8))) == 0
        assert svc.parse_status(self.request(svc.trans_rotate(motor_hz)))[0] == SensorMode.ROTATE
        assert svc.parse_trans_measure(self.request(svc.trans_measure()))[2] == 0
        fmt = RANGE_ECHO_FORMAT if echo else RANGE_FORMAT
        first = parse_profile(self.request(svc.get_profile(0, fmt)))
        assert first.profile_format == fmt

    def close(self, graceful=True):
        """Park the device (CANCEL_PROFILE, ROTATE, IDLE) unless not graceful, then close."""
        try:
            if graceful:
                for request in (svc.cancel_profile(), svc.trans_rotate(0), svc.trans_idle()):
                    self.request(request)
        except (LinkError, OSError):
            pass
        finally:
            self._sock.close()

    def _next(self, wanted, timeout_s):
        deadline = time.monotonic() + timeout_s
        while True:
            while self._pending:
                payload = self._pending.pop(0)
                if wanted(payload):
                    return payload
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise LinkError(f'nothing matching within {timeout_s:.2f} s')
            try:
                ready, _, _ = select.select([self._sock], [], [], min(remaining, 0.05))
                data = self._sock.recv(65536) if ready else b''
            except OSError as exc:
                raise LinkError(f'receive failed: {exc}') from None
            if ready and not data:
                raise LinkError('the emulator closed the connection')
            self._pending += self._decoder.feed(data)


@pytest.fixture(scope='module')
def corridor():
    return World.load('paper_corridor')


@pytest.fixture
def running_sim(corridor):
    """Start real Simulations (paper corridor, noise-free scanner) stepping in threads."""
    sims = []

    def _make(speed=2.0, pose=(3.0, 0.5, 0.4), **emulator_options):
        robot = RobotBody(corridor, start_pose=pose)
        scanner = Scanner(corridor, noise_std_m=0.0, dropout_prob=0.0, glass_transmit_prob=0.0)
        sim = Simulation(corridor, robot, scanner, SimClock(speed=speed))
        stop = threading.Event()
        thread = threading.Thread(target=sim.run, args=(stop,), daemon=True)
        thread.start()
        emu = sim.add_plugin(LdOemEmulator(port=0, **emulator_options))
        sims.append((sim, stop, thread))
        return sim, emu

    yield _make
    for sim, stop, thread in sims:
        sim.close()
        stop.set()
        thread.join(2.0)


def _session(emu, **kwargs):
    return UspClient(emu.port, **kwargs)


def _mode(session, request):
    return svc.parse_status(session.request(request))[0]


def test_replies_carry_code_or_0x80_and_mode_rules_hold(running_sim):
    _, emu = running_sim()
    s = _session(emu)
    assert svc.service_of(s.request(svc.get_status())) == 0x8102
    assert _mode(s, svc.trans_idle()) == SensorMode.IDLE
    reply = s.request(svc.trans_measure())  # IDLE -> MEASURE is not allowed
    assert svc.parse_trans_measure(reply)[0] == SensorMode.IDLE
    assert _mode(s, svc.trans_rotate(10)) == SensorMode.ROTATE
    assert svc.first_word(s.request(svc.get_config())) == 0xFFFF  # only in IDLE
    assert svc.parse_trans_measure(s.request(svc.trans_measure()))[0] == SensorMode.MEASURE
    assert _mode(s, svc.trans_idle()) == SensorMode.MEASURE  # MEASURE -> IDLE refused
    assert svc.first_word(s.request(svc.set_function(0, 3, 0))) == 0xFFFF  # not in MEASURE
    assert svc.parse_status(s.request(svc.cancel_profile()))[0] == SensorMode.MEASURE
    assert _mode(s, svc.trans_rotate(0)) == SensorMode.ROTATE
    assert _mode(s, svc.trans_idle()) == SensorMode.IDLE
    with pytest.raises(LinkError):  # unknown service: no reply at all (no NAK is known)
        s.request(svc.pack(0x0777), timeout_s=0.3)
    assert svc.parse_identification(s.request(svc.get_identification(0x0001))) == 'LD-OEM1000'
    s.close()


@pytest.mark.parametrize('step, motor_hz, sectors, code', [
    (8, 10, [(3, 0)], 0),                   # the factory full circle at 0.5 deg
    (2, 10, [(3, 0)], 1),                   # 0.125 deg at 10 Hz: 28.8 kHz peak
    (8, 20, [(3, 0)], 2),                   # 20 Hz full circle: mean 14.4 kHz
    (8, 10, [(3, 2000), (1, 1000)], 3),     # stop angles not increasing
    (8, 10, [(1, 1000)], 3),                # nothing measures
    (8, 10, [(3, 1004), (1, 5752)], 4),     # 62.75 deg is not a multiple of 0.5 deg
])
def test_trans_measure_result_codes(running_sim, step, motor_hz, sectors, code):
    _, emu = running_sim()
    s = _session(emu)
    for number, (function, stop) in enumerate(sectors + [(0, 0)]):
        assert svc.first_word(s.request(svc.set_function(number, function, stop))) == number
    assert svc.first_word(s.request(svc.set_config_global(1, motor_hz, step))) == 0
    assert _mode(s, svc.trans_rotate(motor_hz)) == SensorMode.ROTATE
    mode, motor, result = svc.parse_trans_measure(s.request(svc.trans_measure()))
    assert result == code and motor == MotorMode.OK
    assert mode == (SensorMode.MEASURE if code == 0 else SensorMode.ROTATE)
    s.close(graceful=False)


def test_profiles_stream_at_motor_hz_in_sim_time_with_ray_caster_ranges(running_sim, corridor):
    sim, emu = running_sim(speed=4.0)
    s = _session(emu)
    s.start(motor_hz=8, echo=True)
    profiles = [s.read_profile() for _ in range(9)]
    starts = [p.sectors[0].t_start_ms for p in profiles]
    assert np.diff(starts).tolist() == [125] * 8  # 8 Hz in sim time, whatever the speed
    x, y, yaw = sim.true_pose
    (sector,) = profiles[-1].sectors  # the factory sector: 0.5 .. 360 deg, 720 points
    assert (sector.start_dir_ticks, sector.step_ticks, sector.n_points) == (8, 8, 720)
    ticks = (sector.start_dir_ticks + sector.step_ticks * np.arange(720)) % TICKS_PER_REV
    truth = cast_rays(corridor, x, y, device_to_laser_rad(ticks) + yaw,
                      sim.scanner.range_max_m)
    both = np.isfinite(truth)
    raw = sector.distance_raw.astype(int)
    returned = (raw > 0) & (raw < NO_ECHO_RAW)
    assert both.mean() > 0.9
    assert np.array_equal(returned, both)
    assert np.abs(raw[both] / 256.0 - truth[both]).max() <= 1 / 256
    assert (sector.echo_raw[both] > 0).all() and (sector.echo_raw[~both] == 0).all()
    s.close()


def test_get_profile_with_a_count_sends_that_many(running_sim):
    _, emu = running_sim(speed=4.0)
    s = _session(emu)
    s.start()  # streaming (count 0) ...
    s.request(svc.cancel_profile())  # ... stopped, then exactly two single profiles
    s.request(svc.get_profile(2, 0x39FF), timeout_s=2.0)  # the first profile is the reply
    assert s.read_profile(timeout_s=2.0).profile_format == 0x39FF
    with pytest.raises(LinkError):
        s.read_profile(timeout_s=0.6)
    s.close()


def test_new_client_replaces_the_old_and_later_clients_are_served(running_sim):
    _, emu = running_sim()
    first = _session(emu)
    first.request(svc.get_status())
    second = _session(emu)
    second.request(svc.get_status())
    with pytest.raises(LinkError):
        first.request(svc.get_status())
    second.close()
    for _ in range(3):
        again = _session(emu)
        assert svc.service_of(again.request(svc.get_status())) == 0x8102
        again.close()
    assert emu.connections == 5


def test_drop_after_profiles_and_power_cycle(running_sim):
    _, emu = running_sim(speed=4.0, drop_after_profiles=3)
    s = _session(emu)
    s.start()
    for _ in range(2):  # the reply to GET_PROFILE was the first
        s.read_profile()
    with pytest.raises(LinkError):
        s.read_profile(timeout_s=2.0)
    s.close(graceful=False)
    emu.set_online(False)
    with pytest.raises(LinkError, match='connect'):
        _session(emu)
    emu.set_online(True)
    s = _session(emu)
    assert svc.parse_status(s.request(svc.get_status()))[0] == SensorMode.IDLE
    s.close()


def test_delay_and_clock_start_options(running_sim):
    _, emu = running_sim(delay_s=0.1, clock_start_ms=65400)
    s = _session(emu)
    start = time.monotonic()
    clock = svc.parse_clock(s.request(svc.get_sync_clock()))
    assert time.monotonic() - start >= 0.09
    assert clock >= 65400 or clock < 2000  # about to wrap (or just wrapped)
    s.close(graceful=False)


def test_port_in_use_is_an_os_error_at_start():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen(1)
        with pytest.raises(OSError):
            LdOemEmulator(port=taken.getsockname()[1], ranges_fn=np.ones_like).start()


def test_bad_options_are_rejected():
    with pytest.raises(ValueError):
        LdOemEmulator(corrupt_prob=2.0)
    with pytest.raises(ValueError):
        LdOemEmulator(ranges_fn=None).start()


def test_factory_global_config_reply_is_the_documented_telegram():
    """reference/ld_oem_1000_protocol.md §4.4: GET_CONFIG(global) reply, ID 1, 10 Hz, 0.5 deg."""
    reply = LdOemDevice().handle(svc.get_config(), 0.0)
    assert encode_telegram(reply) == bytes.fromhex(
        '02 55 53 50 00 00 00 0A 82 02 00 10 00 01 00 0A 00 08 93')

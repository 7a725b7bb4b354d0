"""Blocking LD-OEM 1000 client for one TCP connection: identify, configure, measure, stream.

Start-up follows the device's mode rules (IDLE <-> ROTATE <-> MEASURE): status and identity
first, then IDLE for the configuration, sectors and global configuration written only when
they differ from what the device holds (SET_CONFIG writes flash), ROTATE at motor_hz, MEASURE,
and a continuous GET_PROFILE stream. Every wait has a deadline; a dead link raises LinkError,
a refused command DeviceError. No rclpy here: the node runs this in a worker thread.
"""

import collections
import dataclasses
import select
import socket
import time

from aslam_usp import services as svc
from aslam_usp.codec import StreamDecoder, UspError, encode_telegram
from aslam_usp.profile import PROFILE_REPLY, ProfileError, parse_profile
from aslam_usp.replies import plausible_reply

IDENTITY_ITEMS = (0x0000, 0x0001, 0x0002, 0x0003, 0x0012)
POLL_S = 0.05
RECV_BYTES = 65536
CLOSE_TIMEOUT_S = 0.5


class LinkError(Exception):
    """The TCP link failed or the device went silent; reconnecting may help."""


class DeviceError(Exception):
    """The device refused a command or reached the wrong mode."""


class SessionStoppedError(Exception):
    """The owner asked the session to stop while it was waiting."""


@dataclasses.dataclass
class DeviceInfo:
    """What start-up learned about the device."""

    identity: dict
    mode_at_connect: int
    flash_config: tuple
    reconfigured: bool


class LdOemSession:
    """One connection to the device; not thread-safe, owned by a single worker thread."""

    def __init__(self, config, stop_event=None, decoder=None):
        self.config = config
        self._stop = stop_event
        self._sock = None
        self._decoder = decoder or StreamDecoder(validator=plausible_reply)
        self._pending = collections.deque()
        self._closing = False
        self._points_hint = [s.n_points for s in config.device_sectors()]
        self.streaming = False
        self.sensor_mode = None
        self.motor_mode = None
        self.skipped_telegrams = 0
        self.bad_profiles = 0
        self.missed_profiles = 0
        self._last_sent = None

    @property
    def decoder(self):
        return self._decoder

    def connect(self):
        """Open the TCP connection within connect_timeout_s."""
        cfg = self.config
        self._decoder.reset()
        try:
            sock = socket.create_connection((cfg.host, cfg.port), timeout=cfg.connect_timeout_s)
        except socket.gaierror as exc:
            raise LinkError(f'host name {cfg.host!r} does not resolve ({exc.strerror}): check '
                            'the host parameter') from None
        except OSError as exc:
            raise LinkError(f'connect to {cfg.host}:{cfg.port} failed: '
                            f'{exc.strerror or exc}') from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(cfg.reply_timeout_s)
        self._sock = sock

    def initialize(self):
        """Bring the device from any mode to a running profile stream; return DeviceInfo."""
        cfg = self.config
        mode, _ = svc.parse_status(self.request(svc.get_status()))
        identity = {}
        for item in IDENTITY_ITEMS:
            reply = self.request(svc.get_identification(item))
            identity[svc.IDENTIFICATION_ITEMS[item]] = svc.parse_identification(reply)
        self._to_idle(mode)
        flash = svc.parse_global_config(self.request(svc.get_config()))
        wanted = [(s.function, s.stop_ticks) for s in cfg.device_sectors()]
        reconfigure = (self._read_sectors() != wanted
                       or flash[0] != cfg.sensor_id or flash[2] != cfg.step_ticks)
        if reconfigure:
            self._write_sectors(wanted)
        self._transition(svc.trans_rotate(cfg.motor_hz), svc.SensorMode.ROTATE)
        self._wait_motor_ok()
        reply = self.request(svc.trans_measure())
        mode_now, motor, result = svc.parse_trans_measure(reply)
        self._set_mode(mode_now, motor)
        if mode_now != svc.SensorMode.MEASURE:
            reason = svc.TRANS_MEASURE_RESULTS.get(result, f'result code {result}')
            raise DeviceError(f'TRANS_MEASURE refused: {reason} (mode {mode_now})')
        self._send(svc.get_profile(0, cfg.profile_format))
        self.streaming = True
        return DeviceInfo(identity, mode, flash, reconfigure)

    def read_profile(self, timeout_s=None):
        """Return the next decoded Profile; LinkError if none arrives within timeout_s."""
        timeout_s = self.config.stream_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        while True:
            payload = self._next_telegram(deadline)
            if payload is None:
                raise LinkError(f'no profile within {timeout_s:.2f} s')
            if svc.service_of(payload) != PROFILE_REPLY:
                self.skipped_telegrams += 1
                continue
            if len(payload) <= 4:
                continue  # acknowledgement of GET_PROFILE without data
            try:
                profile = parse_profile(payload, self._points_hint)
            except ProfileError:
                self.bad_profiles += 1
                continue
            if profile.status is not None:
                self._set_mode(profile.sensor_mode, profile.motor_mode)
            self._count_gap(profile.profile_sent)
            return profile

    def request(self, payload, timeout_s=None):
        """Send a request and return the matching reply (code | 0x80, same subcode)."""
        timeout_s = self.config.reply_timeout_s if timeout_s is None else timeout_s
        self._send(payload)
        want = svc.reply_service(svc.service_of(payload))
        deadline = time.monotonic() + timeout_s
        while True:
            reply = self._next_telegram(deadline)
            if reply is None:
                raise LinkError(f'no reply to {svc.service_name(svc.service_of(payload))} '
                                f'within {timeout_s:.2f} s')
            if svc.service_of(reply) == want:
                return reply
            self.skipped_telegrams += 1

    def close(self, graceful=True):
        """Stop the stream and park the device (CANCEL_PROFILE, ROTATE, IDLE), then close."""
        self._closing = True
        if self._sock is None:
            return
        try:
            if graceful:
                if self.streaming:
                    self.request(svc.cancel_profile(), CLOSE_TIMEOUT_S)
                    self.streaming = False
                self.request(svc.trans_rotate(0), CLOSE_TIMEOUT_S)
                self.request(svc.trans_idle(), CLOSE_TIMEOUT_S)
        except (LinkError, DeviceError, UspError):
            pass
        finally:
            try:
                self._sock.close()
            finally:
                self._sock = None

    # Internals.

    def _to_idle(self, mode):
        if mode == svc.SensorMode.MEASURE:
            self.request(svc.cancel_profile())
            mode = self._transition(svc.trans_rotate(0), svc.SensorMode.ROTATE)
        if mode == svc.SensorMode.ROTATE:
            mode = self._transition(svc.trans_idle(), svc.SensorMode.IDLE)
        if mode != svc.SensorMode.IDLE:
            self.request(svc.do_reset(svc.RESET_HALT_TO_IDLE))
            mode, motor = svc.parse_status(self.request(svc.get_status()))
            self._set_mode(mode, motor)
            if mode != svc.SensorMode.IDLE:
                raise DeviceError(f'device stays in mode {mode} after DO_RESET')

    def _transition(self, payload, want_mode):
        mode, motor = svc.parse_status(self.request(payload))
        self._set_mode(mode, motor)
        if mode != want_mode:
            raise DeviceError(f'{svc.service_name(svc.service_of(payload))} left the device in '
                              f'mode {mode}, expected {int(want_mode)}')
        return mode

    def _wait_motor_ok(self):
        deadline = time.monotonic() + self.config.reply_timeout_s
        while self.motor_mode != svc.MotorMode.OK:
            if time.monotonic() > deadline:
                raise DeviceError(f'motor not at speed (motor mode {self.motor_mode})')
            time.sleep(POLL_S)
            self._set_mode(*svc.parse_status(self.request(svc.get_status())))

    def _read_sectors(self):
        sectors = []
        for number in range(8):
            _, function, stop = svc.parse_function(self.request(svc.get_function(number)))
            if function == svc.SectorFunction.NOT_INITIALIZED:
                break
            sectors.append((function, stop))
        return sectors

    def _write_sectors(self, wanted):
        cfg = self.config
        layout = list(wanted)
        if len(layout) < 8:
            layout.append((svc.SectorFunction.NOT_INITIALIZED, 0))
        for number, (function, stop) in enumerate(layout):
            reply = self.request(svc.set_function(number, function, stop, flash=True))
            if svc.first_word(reply) == 0xFFFF:
                raise DeviceError(f'SET_FUNCTION sector {number} refused')
        reply = self.request(svc.set_config_global(cfg.sensor_id, cfg.motor_hz, cfg.step_ticks))
        if svc.first_word(reply) != 0:
            raise DeviceError(f'SET_CONFIG refused (result {svc.first_word(reply)})')
        if self._read_sectors() != wanted:
            raise DeviceError('sector configuration did not take effect')

    def _set_mode(self, mode, motor):
        self.sensor_mode, self.motor_mode = mode, motor

    def _count_gap(self, sent):
        if sent is None:
            return
        if self._last_sent is not None:
            gap = (sent - self._last_sent - 1) & 0xFFFF
            if gap < 0x8000:
                self.missed_profiles += gap
        self._last_sent = sent

    def _send(self, payload):
        if self._sock is None:
            raise LinkError('not connected')
        try:
            self._sock.sendall(encode_telegram(payload))
        except OSError as exc:
            raise LinkError(f'send failed: {exc}') from None

    def _next_telegram(self, deadline):
        """Return the next decoded payload, or None at the deadline."""
        while not self._pending:
            if self._stop is not None and self._stop.is_set() and not self._closing:
                raise SessionStoppedError()
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            try:
                ready, _, _ = select.select([self._sock], [], [], min(remaining, POLL_S))
                if not ready:
                    continue
                data = self._sock.recv(RECV_BYTES)
            except (OSError, ValueError) as exc:
                raise LinkError(f'receive failed: {exc}') from None
            if not data:
                raise LinkError('device closed the connection')
            self._pending.extend(self._decoder.feed(data))
        return self._pending.popleft()

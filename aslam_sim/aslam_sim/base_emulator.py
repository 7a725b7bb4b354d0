"""Mecanum base emulator: base firmware on the far end of a serial pty, through a LoRa channel.

A sim plug-in: ``BaseFirmwareEmulator(link_path, key, **options)``; ``start(sim)`` creates a
pty pair (os.openpty), symlinks the driver-side end at ``link_path`` (a stale symlink is
replaced, removed again at ``stop()``) and runs the base firmware on its own end, in sim time.
With ``link_path='socket://127.0.0.1:PORT'`` it serves TCP instead (pyserial socket:// URL).

Bytes the driver writes go through a transparent-module packetizer and a LoRa channel model
(time-on-air delay, loss, bit errors, half duplex) before the firmware sees them; the
firmware's frames go back the same way. Options (all keyword):
  loss_rate, bit_error_rate, half_duplex, seed          channel faults
  sf, bw_khz, cr, preamble, region, sub_band, max_packet, duty_window_s   radio
  telemetry_period_s, command_timeout_s, link_lost_abort_s, stall_timeout_s,
  max_speed_mps, max_wz_radps, wheel_every             firmware defaults (HELLO may change)
Run time: ``set_link_cut(True)`` drops every packet both ways (radio out of range).
"""

import errno
import os
import select
import socket
import threading
import time
import tty
from urllib.parse import urlparse

from aslam_lora_protocol.airtime import RadioConfig
from aslam_lora_protocol.channel import LoraChannel, UartPacketizer
from aslam_lora_protocol.duty_cycle import DutyCycleBudget, sub_band
from aslam_lora_protocol.kinematics import MecanumGeometry

from .base_firmware.firmware import BaseFirmware, FirmwareConfig

MAX_WALL_WAIT_S = 0.005
UART_IDLE_FLUSH_S = 0.02        # wall time after which a partial non-frame is sent as is
_FIRMWARE_KEYS = ('telemetry_period_s', 'command_timeout_s', 'link_lost_abort_s',
                  'stall_timeout_s', 'max_speed_mps', 'max_wz_radps', 'wheel_every',
                  'control_period_s', 'battery_full_v', 'battery_drain_v_per_s')


class _SimRobotIO:
    """The firmware's view of motors, encoders, bumper and radio (channel activity detection)."""

    def __init__(self, sim, channel=None):
        self._sim = sim
        self._channel = channel

    def channel_busy(self, now_s):
        return self._channel is not None and self._channel.on_air('host', now_s)

    def read_encoders(self):
        return self._sim.wheel_angles_rad

    def read_encoders_stamped(self):
        """Wheel angles and the sim time they belong to (see Simulation.encoder_reading)."""
        return self._sim.encoder_reading()

    def set_velocity(self, vx, vy, wz):
        self._sim.set_body_velocity(vx, vy, wz)

    def bumper_count(self):
        return self._sim.collisions


class _PtyTransport:
    """Our end of a pty pair; the other end is symlinked at link_path for the driver."""

    def __init__(self, link_path):
        self.link_path = os.path.abspath(link_path)
        if os.path.lexists(self.link_path):
            if not os.path.islink(self.link_path):
                raise FileExistsError(f'{self.link_path} exists and is not a symlink')
            os.unlink(self.link_path)
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)     # no echo, no line discipline before the driver opens it
        tty.setraw(self.master)
        os.set_blocking(self.master, False)
        self.device = os.ttyname(self._slave)
        os.symlink(self.device, self.link_path)
        self.dropped_bytes = 0

    def fds(self):
        return [self.master]

    def read(self, ready):
        if self.master not in ready:
            return b''
        try:
            return os.read(self.master, 4096)
        except BlockingIOError:
            return b''
        except OSError as exc:
            if exc.errno == errno.EIO:
                return b''
            raise

    def write(self, data):
        try:
            n = os.write(self.master, data)
            self.dropped_bytes += len(data) - n
        except (BlockingIOError, OSError):
            self.dropped_bytes += len(data)     # nobody reads: a radio would lose it too

    def close(self):
        try:
            if os.path.islink(self.link_path) and os.readlink(self.link_path) == self.device:
                os.unlink(self.link_path)
        except OSError:
            pass
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


class _TcpTransport:
    """A loopback TCP server for pyserial's socket:// URL; one client at a time (newest wins)."""

    def __init__(self, url):
        parsed = urlparse(url)
        self._server = socket.create_server((parsed.hostname or '127.0.0.1', parsed.port or 0))
        self._server.setblocking(False)
        self.port = self._server.getsockname()[1]
        self._client = None
        self.dropped_bytes = 0

    def fds(self):
        return [self._server] + ([self._client] if self._client else [])

    def read(self, ready):
        if self._server in ready:
            try:
                sock, _ = self._server.accept()
                sock.setblocking(False)
                if self._client:
                    self._client.close()
                self._client = sock
            except BlockingIOError:
                pass
        if self._client is None or self._client not in ready:
            return b''
        try:
            data = self._client.recv(4096)
        except BlockingIOError:
            return b''
        except OSError:
            data = b''
        if not data:
            self._client.close()
            self._client = None
        return data

    def write(self, data):
        if self._client is None:
            self.dropped_bytes += len(data)
            return
        try:
            self._client.sendall(data)
        except OSError:
            self.dropped_bytes += len(data)

    def close(self):
        for s in (self._client, self._server):
            if s is not None:
                s.close()


class BaseFirmwareEmulator:
    """Emulated base + radio; see the module docstring for options."""

    def __init__(self, link_path, key: bytes, **options):
        self.link_path = str(link_path)
        self.key = bytes(key)
        if len(self.key) < 16:
            raise ValueError('key must be at least 16 bytes')
        opts = dict(options)
        self.radio = RadioConfig(sf=int(opts.pop('sf', 7)),
                                 bw_hz=float(opts.pop('bw_khz', 125.0)) * 1000.0,
                                 cr=int(opts.pop('cr', 1)), preamble=int(opts.pop('preamble', 8)))
        self.band = sub_band(opts.pop('region', 'EU868'), opts.pop('sub_band', 'g3'))
        self.duty_window_s = opts.pop('duty_window_s', None)
        self.max_packet = int(opts.pop('max_packet', 240))
        self._channel_opts = {k: opts.pop(k) for k in ('loss_rate', 'bit_error_rate',
                                                       'half_duplex', 'seed') if k in opts}
        fw = {k: opts.pop(k) for k in _FIRMWARE_KEYS if k in opts}
        self.firmware_config = FirmwareConfig(**fw)
        if opts:
            raise TypeError(f'unknown BaseFirmwareEmulator options: {sorted(opts)}')
        self.channel = None
        self.firmware = None
        self.transport = None
        self.device = None
        self.port = None
        self._thread = None
        self._stop = threading.Event()
        self.error = None

    # -- plug-in interface -------------------------------------------------------------------
    def start(self, sim):
        """Create the link and start the firmware thread on sim's clock and robot."""
        self.sim = sim
        if self.link_path.startswith('socket://'):
            self.transport = _TcpTransport(self.link_path)
            self.port = self.transport.port
        else:
            self.transport = _PtyTransport(self.link_path)
            self.device = self.transport.device
        robot = getattr(sim, 'robot', None)
        g = getattr(robot, 'geometry', None)
        geometry = MecanumGeometry(g.radius_m, g.lx_m, g.ly_m) if g else MecanumGeometry()
        limits = getattr(robot, 'limits', None)
        if limits is not None:
            self.firmware_config.max_speed_mps = min(self.firmware_config.max_speed_mps,
                                                     limits.max_vx_mps, limits.max_vy_mps)
            self.firmware_config.max_wz_radps = min(self.firmware_config.max_wz_radps,
                                                    limits.max_wz_radps)
        self.channel = LoraChannel(self.radio, **self._channel_opts)
        budget = DutyCycleBudget(self.band, self.duty_window_s)
        self.firmware = BaseFirmware(self.key, _SimRobotIO(sim, self.channel), self.radio,
                                     budget, geometry, self.firmware_config)
        self._packetizer = UartPacketizer(self.max_packet)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run_guarded, name='base-firmware',
                                        daemon=True)
        self._thread.start()
        return self

    def stop(self):
        """Stop the firmware thread, stop the robot, close the link and remove the symlink."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        if self.transport is not None:
            self.transport.close()
            self.transport = None
        if self.firmware is not None:
            try:
                self.sim.set_body_velocity(0.0, 0.0, 0.0)
            except Exception:  # noqa: BLE001 - the sim may already be gone
                pass

    def set_link_cut(self, cut=True):
        """Cut (or restore) the radio link: every packet in both directions is lost."""
        if self.channel is not None:
            self.channel.cut = bool(cut)

    # -- the firmware thread -----------------------------------------------------------------
    def _run_guarded(self):
        try:
            self._run()
        except Exception as exc:  # noqa: BLE001 - keep the sim alive, report via .error
            self.error = exc
            self.sim.set_body_velocity(0.0, 0.0, 0.0)

    def _run(self):
        clock, ch, fw = self.sim.clock, self.channel, self.firmware
        last_uart_wall = time.monotonic()
        while not self._stop.is_set():
            now = clock.now()
            ready, _, _ = select.select(self.transport.fds(), [], [], self._wait_s(now))
            now = clock.now()
            data = self.transport.read(ready)
            if data:
                last_uart_wall = time.monotonic()
                for pkt in self._packetizer.feed(data):
                    ch.send('host', pkt, now)
            elif self._packetizer.pending() and \
                    time.monotonic() - last_uart_wall > UART_IDLE_FLUSH_S:
                for pkt in self._packetizer.flush():
                    ch.send('host', pkt, now)
            for dest, pkt in ch.due(now):
                if dest == 'base':
                    fw.feed(pkt, now)
                else:
                    self.transport.write(pkt)
            for frame in fw.step(now):
                ch.send('base', frame, now)

    def _wait_s(self, now):
        times = [self.firmware.next_wakeup_s(now), self.channel.next_delivery_s()]
        nxt = min(t for t in times if t is not None)
        speed = getattr(self.sim.clock, 'speed', 1.0)
        return min(MAX_WALL_WAIT_S, max(0.0005, (nxt - now) / speed))

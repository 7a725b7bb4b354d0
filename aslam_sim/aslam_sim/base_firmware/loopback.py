"""Host link + LoRa channel + base firmware + robot body in one thread-free sim-time loop.

For protocol tests and benchmarks: every 10 ms of sim time the host link polls, the channel
delivers, the firmware runs and the robot body steps, so a whole delivery-and-follow run is
deterministic for a given seed and takes milliseconds. The same pieces run over a real pty in
the emulator.
"""

from aslam_lora_protocol.airtime import RadioConfig
from aslam_lora_protocol.channel import LoraChannel, UartPacketizer
from aslam_lora_protocol.duty_cycle import DutyCycleBudget, sub_band
from aslam_lora_protocol.host_link import HostLink, LinkConfig
from aslam_lora_protocol.kinematics import MecanumGeometry
from aslam_lora_protocol.nonces import random_nonce

from ..robot import RobotBody, SlipModel
from ..world import World
from .firmware import BaseFirmware

DT_S = 0.01


class BodyIO:
    """The firmware's robot interface on a bare RobotBody, with radio activity detection."""

    def __init__(self, body, channel):
        self.body, self.channel = body, channel

    def read_encoders(self):
        return self.body.wheel_angles_rad.copy()

    def set_velocity(self, vx, vy, wz):
        self.body.set_body_velocity(vx, vy, wz)

    def bumper_count(self):
        return self.body.collisions

    def channel_busy(self, now_s):
        return self.channel.on_air('host', now_s)


class LinkLoopback:
    """Both ends of the link and the robot, stepped together (see the module docstring)."""

    def __init__(self, key, loss=0.0, ber=0.0, max_packet=240, band=('EU868', 'g3'),
                 window_s=None, radio=None, seed=1, world='paper_corridor',
                 start=(0.0, 0.0, 0.0), slip=(0.0, 0.0), nonce_source=None, **link_kwargs):
        self.key = bytes(key)
        self.radio = radio or RadioConfig()
        self.band = sub_band(*band)
        self.window_s = window_s
        self.body = RobotBody(World.builtin(world), start_pose=start, seed=seed,
                              slip=SlipModel(*slip))
        self.channel = LoraChannel(self.radio, loss_rate=loss, bit_error_rate=ber, seed=seed)
        self.host = HostLink(self.key, self.radio, DutyCycleBudget(self.band, window_s),
                             LinkConfig(max_packet=max_packet, **link_kwargs), seed=seed)
        self.uart = UartPacketizer(max_packet)
        self.firmware = self.new_firmware(nonce_source)
        self.now = 0.0
        self.events = []

    def new_firmware(self, nonce_source=None):
        """Return a freshly booted firmware on the same robot and channel (a reboot).

        nonce_source: the base's nonce source for this boot (default: the OS CSPRNG).
        """
        g = self.body.geometry
        return BaseFirmware(self.key, BodyIO(self.body, self.channel), self.radio,
                            DutyCycleBudget(self.band, self.window_s),
                            MecanumGeometry(g.radius_m, g.lx_m, g.ly_m),
                            nonce_source=nonce_source or random_nonce)

    def step(self):
        now = self.now
        for frame in self.host.poll(now):
            for pkt in self.uart.feed(frame):
                self.channel.send('host', pkt, now)
        for dest, pkt in self.channel.due(now):
            (self.firmware.feed if dest == 'base' else self.host.feed)(pkt, now)
        for frame in self.firmware.step(now):
            self.channel.send('base', frame, now)
        while self.host.events:
            self.events.append((now, self.host.events.popleft()))
        self.body.step(DT_S)
        self.now += DT_S

    def run_until(self, predicate, timeout_s):
        """Step until predicate() is true or timeout_s of sim time passed; return predicate()."""
        end = self.now + timeout_s
        while self.now < end:
            if predicate():
                return True
            self.step()
        return predicate()

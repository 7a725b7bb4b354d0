"""The simulated world side of a batch run: robot body, LiDAR model, base firmware, LoRa link.

Built from the sim node's parameters (aslam_sim.config.SimConfig as the demo sets them) the
way aslam_sim.sim_node._build_simulation builds them, with the base emulator's defaults
(aslam_sim.base_emulator.BaseFirmwareEmulator without options) for the firmware and radio,
and stepped as aslam_sim.base_firmware.loopback.LinkLoopback steps its pieces: every physics
step the host link polls, the channel delivers, the firmware runs and the body moves. The
LD-OEM emulator's scan is one revolution of ``angle_step_deg`` beams every ``1/motor_hz`` s of
sim time, ranged from the true pose when the revolution ends, quantised to the USP range
unit (1/256 m) and cut at the driver's range_max_m, as the driver publishes it.

Walking people (aslam_sim.people.People, optional) step with the body as
aslam_sim.simulation.Simulation steps them: the people first (yielding to the robot disc),
then the body against their discs; the LiDAR sees their discs.
"""

import math
import random

import numpy as np

from aslam_lora_protocol.airtime import RadioConfig
from aslam_lora_protocol.channel import LoraChannel, UartPacketizer
from aslam_lora_protocol.duty_cycle import DutyCycleBudget, sub_band
from aslam_lora_protocol.host_link import HostLink
from aslam_lora_protocol.kinematics import MecanumGeometry
from aslam_sim.base_firmware.firmware import BaseFirmware, FirmwareConfig
from aslam_sim.base_firmware.loopback import BodyIO
from aslam_sim.raycast import Scanner
from aslam_sim.robot import RobotBody
from aslam_sim.simulation import PHYSICS_DT_S

EMULATOR_MAX_PACKET = 240       # BaseFirmwareEmulator's UART packetizer default
USP_RANGE_UNIT_M = 1.0 / 256.0


def seeded_bytes(seed):
    """Return a nonce source (n -> n bytes) that repeats for a seed (determinism)."""
    rng = random.Random(seed)
    return lambda n: bytes(rng.getrandbits(8) for _ in range(n))


class LidarModel:
    """The LD-OEM emulator + driver chain as seen by the SLAM: (ranges float32, angles)."""

    def __init__(self, world, sim_cfg, driver_cfg, laser_mount):
        self.scanner = Scanner(world, range_min_m=sim_cfg.scan_range_min_m,
                               range_max_m=sim_cfg.scan_range_max_m,
                               noise_std_m=sim_cfg.scan_noise_std_m,
                               dropout_prob=sim_cfg.scan_dropout_prob,
                               glass_transmit_prob=sim_cfg.glass_transmit_prob,
                               seed=sim_cfg.seed + 1)
        n = int(round(360.0 / driver_cfg.angle_step_deg))
        self.angles = np.radians(driver_cfg.angle_step_deg) * np.arange(n) - math.pi
        self.period_s = 1.0 / driver_cfg.motor_hz
        self.range_max_m = driver_cfg.range_max_m
        self.mount = tuple(laser_mount)

    def scan(self, true_pose, discs=None):
        """Return (ranges float32 with inf = no return, angles) from the robot's true pose.

        discs: optional (N, 3) x, y, radius of walking people, seen like walls.
        """
        x, y, th = true_pose
        mx, my, myaw = self.mount
        c, s = math.cos(th), math.sin(th)
        r = self.scanner.scan(x + c * mx - s * my, y + s * mx + c * my, th + myaw, self.angles,
                              discs=discs)
        finite = np.isfinite(r) & (r > 0)
        raw = np.where(finite, np.clip(np.rint(np.where(finite, r, 0.0) / USP_RANGE_UNIT_M),
                                       1, 65535), 0)
        meters = (raw * USP_RANGE_UNIT_M).astype(np.float32)
        meters[(raw == 0) | (meters > self.range_max_m)] = np.inf
        return meters, self.angles


class WorldSide:
    """Robot body + firmware + channel + host link, stepped together every PHYSICS_DT_S."""

    dt_s = PHYSICS_DT_S

    def __init__(self, world, start_pose, sim_cfg, driver_cfg, base_cfg, key, seed,
                 people=None):
        p = sim_cfg
        self.people = people     # aslam_sim.people.People or None
        self.body = RobotBody(world, start_pose, p.robot_radius_m, p.limits, p.wheel, p.slip,
                              seed=p.seed)
        self.lidar = LidarModel(world, p, driver_cfg, p.laser_mount)
        # the base end, as BaseFirmwareEmulator() builds it with no options
        radio = RadioConfig(sf=7, bw_hz=125000.0, cr=1, preamble=8)
        band = sub_band('EU868', 'g3')
        fw_cfg = FirmwareConfig()
        lim = self.body.limits
        fw_cfg.max_speed_mps = min(fw_cfg.max_speed_mps, lim.max_vx_mps, lim.max_vy_mps)
        fw_cfg.max_wz_radps = min(fw_cfg.max_wz_radps, lim.max_wz_radps)
        g = self.body.geometry
        self.channel = LoraChannel(radio, seed=seed + 2)
        self.firmware = BaseFirmware(key, BodyIO(self.body, self.channel), radio,
                                     DutyCycleBudget(band, None),
                                     MecanumGeometry(g.radius_m, g.lx_m, g.ly_m), fw_cfg,
                                     nonce_source=seeded_bytes(seed + 3))
        self.uart = UartPacketizer(EMULATOR_MAX_PACKET)
        # the host end, as the base_driver node builds it
        self.host = HostLink(key, base_cfg.radio(), DutyCycleBudget(base_cfg.band(),
                                                                    base_cfg.duty_window()),
                             base_cfg.link_config(), seed=seed + 4,
                             nonce_source=seeded_bytes(seed + 5))

    def step_link(self, now):
        """Host poll, channel delivery and firmware step at now (LinkLoopback.step's order)."""
        for frame in self.host.poll(now):
            for pkt in self.uart.feed(frame):
                self.channel.send('host', pkt, now)
        for dest, pkt in self.channel.due(now):
            (self.firmware.feed if dest == 'base' else self.host.feed)(pkt, now)
        for frame in self.firmware.step(now):
            self.channel.send('base', frame, now)

    def discs(self):
        """Return the people's (N, 3) discs, or None without people."""
        return self.people.discs() if self.people is not None else None

    def scan(self):
        """Return the LiDAR's (ranges, angles) from the body's true pose, people included."""
        return self.lidar.scan(self.body.true_pose, self.discs())

    def step_body(self):
        """Step the people (if any, yielding to the robot) and then the body against them."""
        if self.people is None:
            self.body.step(self.dt_s)
            return
        x, y, _ = self.body.true_pose
        self.people.step(self.dt_s, robot_disc=(x, y, self.body.radius_m))
        self.body.step(self.dt_s, self.people.discs())

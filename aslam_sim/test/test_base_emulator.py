"""BaseFirmwareEmulator over a real pty (or TCP) with the real Simulation and the host link.

The host side is aslam_lora_protocol's HostLink, the reference host of the protocol, so the
emulator is tested without the base_driver package.
"""

import math
import os
import threading
import time

import pytest
import serial

from aslam_lora_protocol import messages as m
from aslam_lora_protocol.airtime import RadioConfig
from aslam_lora_protocol.duty_cycle import DutyCycleBudget, sub_band
from aslam_lora_protocol.host_link import HostLink, LinkConfig
from aslam_lora_protocol.kinematics import MecanumGeometry, body_velocity, wheel_speeds
from aslam_lora_protocol.odometry import WheelOdometry
from aslam_sim.base_emulator import BaseFirmwareEmulator, _SimRobotIO
from aslam_sim.base_firmware.firmware import BaseFirmware
from aslam_sim.clock import SimClock
from aslam_sim.robot import RobotBody, SlipModel, WheelGeometry, body_twist
from aslam_sim.robot import wheel_speeds as sim_wheel_speeds
from aslam_sim.simulation import Simulation
from aslam_sim.world import World

KEY = b'emulator-test-key-0123456789abcd'


class Rig:
    """Simulation thread + emulator + a HostLink driving the driver-side end of the link."""

    def __init__(self, link, speed=5.0, **options):
        self.sim = Simulation(World.builtin('paper_corridor'), clock=SimClock(speed=speed))
        self.emu = BaseFirmwareEmulator(link, KEY, **options)
        self.sim.add_plugin(self.emu)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.sim.run, args=(self.stop,), daemon=True)
        self.thread.start()
        url = link if not link.startswith('socket://') else f'socket://127.0.0.1:{self.emu.port}'
        self.port = serial.serial_for_url(url, timeout=0)
        self.host = HostLink(KEY, RadioConfig(), DutyCycleBudget(sub_band('EU868', 'g3')),
                             LinkConfig(max_packet=240))
        self.events = []

    def pump(self, predicate, timeout_s):
        """Run the host side (read, poll, write) until predicate() or timeout (wall)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            now = self.sim.clock.now()
            n = self.port.in_waiting
            if n:
                self.host.feed(self.port.read(n), now)
            for frame in self.host.poll(now):
                self.port.write(frame)
            while self.host.events:
                self.events.append((now, self.host.events.popleft()))
            if predicate():
                return True
            time.sleep(0.003)
        return predicate()

    def close(self):
        self.port.close()
        self.stop.set()
        self.thread.join(5)
        self.sim.close()


@pytest.fixture
def rig(tmp_path):
    made = []

    def _make(link=None, **options):
        r = Rig(str(link or tmp_path / 'tty_base'), **options)
        made.append(r)
        return r

    yield _make
    for r in made:
        r.close()


def test_pty_symlink_lifecycle(tmp_path):
    link = tmp_path / 'base'
    os.symlink('/nonexistent/stale', link)               # a stale link from a crashed run
    sim = Simulation(World.builtin('small_rooms'))
    emu = sim.add_plugin(BaseFirmwareEmulator(link, KEY))
    assert os.path.islink(link) and os.readlink(link) == emu.device
    assert os.path.exists(emu.device)
    sim.close()
    assert not os.path.lexists(link)
    regular = tmp_path / 'file'
    regular.write_text('not mine')
    with pytest.raises(FileExistsError):
        BaseFirmwareEmulator(regular, KEY).start(Simulation(World.builtin('small_rooms')))
    assert regular.read_text() == 'not mine'


def test_bad_options():
    with pytest.raises(TypeError, match='lossrate'):
        BaseFirmwareEmulator('/tmp/x', KEY, lossrate=0.1)
    with pytest.raises(ValueError):
        BaseFirmwareEmulator('/tmp/x', b'short')
    with pytest.raises(ValueError):
        BaseFirmwareEmulator('/tmp/x', KEY, sub_band='g9')


def test_follows_a_path_and_reports_telemetry(rig):
    r = rig(seed=1)
    assert r.pump(lambda: r.host.link_up, 20)
    t0 = r.sim.clock.now()
    pts = [(0.3 * (i + 1), 0.75) for i in range(8)]
    path = r.host.send_path(pts, 0.4, r.sim.clock.now())
    assert r.pump(lambda: path.state == m.PATH_DONE, 30), (path.state, r.emu.error)
    x, y, _ = r.sim.true_pose
    assert math.hypot(x - 2.4, y - 0.75) < 0.15
    assert r.pump(lambda: r.host.last_odom.path_state == m.PATH_DONE, 5)
    odoms = [e for _, e in r.events if e[0] == 'odom']
    span = r.sim.clock.now() - t0
    period = r.host.telemetry_period_s
    assert len(odoms) >= 0.6 * span / period            # ~1 Hz telemetry (some collide)
    assert odoms[-1][1].battery_v == pytest.approx(12.6, abs=0.1)
    assert r.emu.error is None


def test_deadman_stops_the_robot_after_the_command_timeout(rig):
    r = rig(command_timeout_s=1.0)
    assert r.pump(lambda: r.host.link_up, 20)
    path = r.host.send_path([(6.0, 0.75)], 0.4, r.sim.clock.now())
    robot = r.sim.robot
    assert r.pump(lambda: robot.body_velocity[0] > 0.3, 20)
    r.emu.set_link_cut(True)
    t_cut = r.sim.clock.now()
    assert r.pump(lambda: not any(robot.target_velocity), 10)
    assert r.sim.clock.now() - t_cut <= 1.0 + 0.15
    assert r.emu.firmware.deadman and path.state == m.PATH_FOLLOWING


def test_blocked_by_a_wall(rig):
    r = rig()
    assert r.pump(lambda: r.host.link_up, 20)
    path = r.host.send_path([(0.0, -1.5)], 0.3, r.sim.clock.now())    # through the wall
    assert r.pump(lambda: path.state == m.PATH_BLOCKED, 30)
    assert path.reason == m.REASON_COLLISION
    assert not any(r.sim.robot.target_velocity)


def test_socket_url(rig):
    r = rig(link='socket://127.0.0.1:0')
    assert r.pump(lambda: r.host.link_up, 20)
    assert r.emu.firmware.endpoint.has_session


def test_firmware_odometry_twist_is_right_when_physics_runs_on_while_it_waits():
    """The firmware thread reads the clock, then waits for the CPU while physics steps on.

    Its wheel-odometry twist is the angle change over the time between two encoder readings:
    with the clock read before the wait and the encoders after it, a 0.3 m/s drive reported
    up to several times that (seen under load as a 1.26 m/s twist, which SLAM extrapolated
    into a 1.3 m jump). The reading's own sim time must be used.
    """
    sim = Simulation(World.builtin('paper_corridor'))
    fw = BaseFirmware(KEY, _SimRobotIO(sim), RadioConfig(),
                      DutyCycleBudget(sub_band('EU868', 'g3')), MecanumGeometry())
    sim.set_body_velocity(0.3, 0.0, 0.0)
    sim.run_unpaced(2.0)                      # past the acceleration ramp
    speeds, stamps = [], []
    for k in range(60):
        now = sim.clock.now()
        for _ in range(k % 7):                # 0–60 ms of physics between clock and encoders
            sim.step()
        fw.step(now)
        speeds.append(math.hypot(*fw.odometry.twist[:2]))
        stamps.append(fw.odometry.last_update_s)
        sim.run_unpaced(0.05)
    speeds = speeds[2:]
    assert max(abs(v - 0.3) for v in speeds) < 0.01, speeds
    # the odometry is stamped with the reading's time: base time = sim time - firmware start
    assert stamps[-1] == pytest.approx(sim.clock.now() - 0.05 - fw.t0_s, abs=1e-9)


# -- the firmware's kinematics and odometry (aslam_lora_protocol) against the simulated body --

def test_protocol_kinematics_match_the_simulated_robot():
    """Paper eq. 1-2 as the base firmware computes them = the sim's wheel model."""
    g = MecanumGeometry(0.05, 0.2, 0.15)
    sim_g = WheelGeometry(radius_m=0.05, lx_m=0.2, ly_m=0.15)
    assert wheel_speeds(0.3, -0.2, 0.7, g) == pytest.approx(sim_wheel_speeds(0.3, -0.2, 0.7,
                                                                             sim_g))
    assert body_velocity([1, 2, 3, 4], g) == pytest.approx(body_twist([1, 2, 3, 4], sim_g))


def test_slip_shows_up_as_drift():
    """Against the simulated body: encoder odometry drifts from the true pose with slip."""
    world = World.builtin('paper_corridor')
    body = RobotBody(world, start_pose=(0.0, 0.5, 0.0), slip=SlipModel(0.05, 0.05), seed=3)
    g = body.geometry
    odo = WheelOdometry(MecanumGeometry(g.radius_m, g.lx_m, g.ly_m))
    odo.update(body.wheel_angles_rad, 0.0)
    body.set_body_velocity(0.4, 0.0, 0.0)
    for k in range(1, 1001):
        body.step(0.01)
        odo.update(body.wheel_angles_rad, 0.01 * k)
    ox, oy, _ = odo.pose
    tx, ty, _ = body.true_pose
    assert ox == pytest.approx(body.odom_pose[0], abs=1e-6)     # same encoder integration
    assert math.hypot(ox - (tx - 0.0), oy - (ty - 0.5)) > 0.01

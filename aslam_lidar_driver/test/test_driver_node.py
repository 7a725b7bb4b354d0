"""The ld_oem_driver node as a real process: TCP to the emulator, DDS to this test."""

import math
import socket
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from aslam_lidar_driver import conversions
from aslam_sim.clock import SimClock
from aslam_sim.ld_oem_emulator import LdOemEmulator
from aslam_sim.raycast import Scanner, cast_rays
from aslam_sim.robot import RobotBody
from aslam_sim.simulation import Simulation
from aslam_sim.world import World
from aslam_testing import param_client, wait_for
from aslam_usp.services import SensorMode, Service

NOISE_STD_M = 0.01


class Listener(Node):
    """Records /scan (with wall receive times), /diagnostics and /tf_static."""

    def __init__(self, context):
        super().__init__('lidar_listener', context=context)
        self.scans = []
        self.diagnostics = []
        self.tf_static = []
        self.create_subscription(LaserScan, 'scan', self._on_scan, qos_profile_sensor_data)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)
        if conversions.TFMessage is not None:
            latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                 reliability=ReliabilityPolicy.RELIABLE)
            self.create_subscription(conversions.TFMessage, '/tf_static',
                                     self.tf_static.append, latched)

    def _on_scan(self, msg):
        self.scans.append((time.monotonic(), msg))

    def diagnostic_values(self):
        if not self.diagnostics:
            return {}
        return {kv.key: kv.value for kv in self.diagnostics[-1].status[0].values}


@pytest.fixture
def listener(rclpy_context):
    node = Listener(rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    node.spin = lambda period: executor.spin_once(timeout_sec=period)
    yield node
    executor.shutdown()
    node.destroy_node()


@pytest.fixture
def start_node(launch):
    """Start installed nodes with conftest's `launch` (stopped, logs shown at teardown)."""
    return launch


@pytest.fixture(scope='module')
def corridor():
    return World.load('paper_corridor')


@pytest.fixture
def sim_with_emulator(corridor):
    """Run a real Simulation (with scan noise) and an LD-OEM emulator plugged into it."""
    robot = RobotBody(corridor, start_pose=(4.0, 0.3, 0.3))
    scanner = Scanner(corridor, noise_std_m=NOISE_STD_M, glass_transmit_prob=0.0, seed=5)
    sim = Simulation(corridor, robot, scanner, SimClock(speed=1.0))
    stop = threading.Event()
    thread = threading.Thread(target=sim.run, args=(stop,), daemon=True)
    thread.start()
    emu = sim.add_plugin(LdOemEmulator(port=0))
    yield sim, emu
    sim.close()
    stop.set()
    thread.join(2.0)


def _free_port():
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def _stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _angles(msg):
    return msg.angle_min + np.arange(len(msg.ranges)) * msg.angle_increment


def _assert_matches_truth(msgs, world, pose, max_range_m=30.0):
    """Each scan of msgs (one or several from pose) against the noise-free ray cast."""
    msgs = msgs if isinstance(msgs, list) else [msgs]
    shares = []
    for msg in msgs:
        ranges = np.asarray(msg.ranges)
        truth = cast_rays(world, pose[0], pose[1], _angles(msg) + pose[2], max_range_m)
        hit = np.isfinite(truth)
        assert hit.mean() > 0.9
        shares.append((np.abs(ranges[hit] - truth[hit]) < 5 * NOISE_STD_M + 1 / 256).mean())
        assert np.isinf(ranges[~hit]).all()
    # glass lets some beams through at random, a different few each scan (one scan of the
    # standing robot was seen at 0.968): the share over the scans given
    assert np.mean(shares) > 0.97, shares


def test_scan_from_sim_node_equals_the_scanner_view_in_sim_time(start_node, listener,
                                                               corridor):
    """Sim (lidar_port) -> TCP -> driver (use_sim_time) -> DDS: ranges, angles, frame, time."""
    port = _free_port()
    sim = start_node('aslam_sim', 'sim', {'world': 'paper_corridor', 'lidar_port': port,
                                          'speed': 2.0, 'seed': 3})
    driver = start_node('aslam_lidar_driver', 'ld_oem_driver', {
        'host': '127.0.0.1', 'port': port, 'use_sim_time': True, 'echo': True,
        'diagnostics_period_s': 0.2})
    assert wait_for(lambda: len(listener.scans) >= 6, 40.0, spin=listener.spin), (
        driver.output() + sim.output())
    msg = listener.scans[-1][1]
    assert msg.header.frame_id == 'laser'
    assert len(msg.ranges) == 720 and len(msg.intensities) == 720
    assert msg.angle_min == pytest.approx(-math.pi)
    assert msg.angle_increment == pytest.approx(math.radians(0.5))
    assert msg.angle_max == pytest.approx(math.pi - math.radians(0.5))
    assert msg.time_increment == pytest.approx(-0.1 / 720, rel=0.02)
    assert msg.scan_time == pytest.approx(0.1, rel=0.02)
    assert (msg.range_min, msg.range_max) == (0.5, 250.0)
    # the sim's defaults: laser at the robot centre, yaw 0; robot at the world's start pose
    _assert_matches_truth([m for _, m in listener.scans[-4:]], corridor, corridor.start_pose)
    stamps = [_stamp(m) for _, m in listener.scans]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert 0.0 < stamps[-1] < 300.0  # sim time since start, not wall time
    # 10 Hz of sim time; sim time reaches the driver in /clock steps (40 ms of sim time here)
    assert np.diff(stamps[-4:]) == pytest.approx([0.1] * 3, abs=0.045)
    assert wait_for(lambda: listener.diagnostic_values().get('state') == 'streaming', 10.0,
                    spin=listener.spin)
    values = listener.diagnostic_values()
    assert values['sensor name'] == 'LD-OEM1000' and values['sensor mode'] == 'MEASURE'
    assert values['motor status'] == 'OK'
    assert listener.diagnostics[-1].status[0].hardware_id == 'EMU00001'
    if conversions.TFMessage is not None:
        assert wait_for(lambda: listener.tf_static, 5.0, spin=listener.spin)
        (tf,) = listener.tf_static[-1].transforms
        assert (tf.header.frame_id, tf.child_frame_id) == ('base_link', 'laser')
    assert driver.stop() == 0


def test_ten_forced_disconnects_give_ten_reconnects_and_nothing_stale(
        start_node, listener, sim_with_emulator, corridor):
    sim, emu = sim_with_emulator
    driver = start_node('aslam_lidar_driver', 'ld_oem_driver', {
        'host': '127.0.0.1', 'port': emu.port, 'diagnostics_period_s': 0.2,
        'mount_x': 0.12, 'mount_y': -0.05, 'mount_yaw': 0.3})
    assert wait_for(lambda: listener.scans, 30.0, spin=listener.spin), driver.output()
    if conversions.TFMessage is not None:  # latched: arrives although published long ago
        assert wait_for(lambda: listener.tf_static, 5.0, spin=listener.spin)
        (tf,) = listener.tf_static[-1].transforms
        t, q = tf.transform.translation, tf.transform.rotation
        assert (t.x, t.y, t.z) == pytest.approx((0.12, -0.05, 0.0))
        assert (q.x, q.y, q.z, q.w) == pytest.approx((0, 0, math.sin(0.15), math.cos(0.15)))
    _assert_matches_truth(listener.scans[-1][1], corridor, sim.true_pose)
    for k in range(10):
        emu.drop_connection()
        dropped_at = time.time()  # the driver stamps in wall time here (no use_sim_time)
        assert wait_for(lambda k=k: emu.connections == k + 2, 10.0), driver.output()
        # a scan measured after the reconnect, not one still queued from before the drop
        assert wait_for(lambda t=dropped_at: _stamp(listener.scans[-1][1]) > t + 0.05, 10.0,
                        spin=listener.spin), driver.output()
    listener.spin(0.3)
    assert emu.connections == 11
    received = [m for _, m in listener.scans]
    stamps = [_stamp(m) for m in received]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert len(received) <= emu.profiles_sent  # every scan comes from a fresh profile
    assert wait_for(lambda: listener.diagnostic_values().get('connections') == '11', 5.0,
                    spin=listener.spin)
    assert listener.diagnostic_values()['link losses'] == '10'
    _assert_matches_truth(received[-1], corridor, sim.true_pose)
    # device powered off and on: the driver backs off, then re-initialises from scratch
    emu.set_online(False)
    listener.spin(1.0)
    back = time.time()
    emu.set_online(True)
    assert wait_for(lambda: _stamp(listener.scans[-1][1]) > back, 10.0, spin=listener.spin)
    # shutdown parks the device
    assert driver.stop() == 0
    assert emu.services_received()[-3:] == [Service.CANCEL_PROFILE, Service.TRANS_ROTATE,
                                            Service.TRANS_IDLE]
    assert emu.device.state.mode == SensorMode.IDLE


def _call(node, srv_type, name, request, spin, timeout_s=10.0):
    client = node.create_client(srv_type, name)
    assert wait_for(client.service_is_ready, timeout_s, spin=spin), f'no {name}'
    future = client.call_async(request)
    assert wait_for(future.done, timeout_s, spin=spin), f'no answer from {name}'
    node.destroy_client(client)
    return future.result()


def test_parameter_sets_at_runtime_are_refused_with_a_reason(start_node, listener,
                                                             sim_with_emulator):
    """What `ros2 param set /ld_oem_driver ...` does: refused, and the scans go on unchanged.

    use_sim_time used to be accepted and then froze every stamp; every other parameter is
    read-only (the device is configured from them at start-up).
    """
    _, emu = sim_with_emulator
    driver = start_node('aslam_lidar_driver', 'ld_oem_driver', {
        'host': '127.0.0.1', 'port': emu.port})
    assert wait_for(lambda: len(listener.scans) >= 3, 30.0, spin=listener.spin), driver.output()
    for name, value, reason in (('use_sim_time', True, 'can only be set at start-up'),
                                ('motor_hz', 5, 'read-only'),
                                ('motor_hz', 25, 'read-only'),
                                ('range_max_m', -1.0, 'read-only')):
        (result,) = param_client.set_parameters(listener, 'ld_oem_driver', listener.spin,
                                                **{name: value})
        assert not result.successful, (name, value)
        assert reason in result.reason, result.reason
    values = _call(listener, GetParameters, '/ld_oem_driver/get_parameters',
                   GetParameters.Request(names=['use_sim_time', 'motor_hz', 'range_max_m']),
                   listener.spin).values
    assert (values[0].bool_value, values[1].integer_value, values[2].double_value) == (
        False, 10, 250.0)
    refused_at = time.time()
    count = len(listener.scans)
    assert wait_for(lambda: len(listener.scans) >= count + 5, 10.0, spin=listener.spin)
    stamps = [_stamp(m) for _, m in listener.scans[count:]]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))  # still wall time, not frozen
    assert stamps[-1] > refused_at
    assert driver.stop() == 0


@pytest.mark.parametrize('params, parameter', [
    ({'motor_hz': 25}, 'motor_hz'),
    ({'angle_step_deg': 0.3}, 'angle_step_deg'),
    ({'motor_hz': 20, 'angle_step_deg': 0.5}, 'angle_step_deg'),  # mean pulse rate
    ({'sectors_deg': [10.0]}, 'sectors_deg'),
    ({'port': 'abc'}, 'port'),
])
def test_bad_parameters_stop_the_node_naming_the_parameter(start_node, params, parameter):
    driver = start_node('aslam_lidar_driver', 'ld_oem_driver', {'host': '127.0.0.1', **params})
    try:
        code = driver.proc.wait(30.0)
    except Exception:  # noqa: BLE001 - report below
        code = None
    assert code not in (None, 0), driver.output()
    assert repr(parameter) in driver.output() or parameter in driver.output()


def test_rep117_special_values_reach_scan_subscribers(start_node, listener):
    """Emulator → TCP → driver → DDS: 0.49 m in a 0.5 m range_min scan arrives as -inf."""
    def ranges(angles_rad):
        a = np.degrees(np.asarray(angles_rad))
        return np.select([np.abs(a) < 20, (a > 60) & (a < 120), (a < -60) & (a > -120)],
                         [0.49, 3.0, 252.0], np.inf)
    emu = LdOemEmulator(port=0, ranges_fn=ranges)
    emu.start()
    try:
        driver = start_node('aslam_lidar_driver', 'ld_oem_driver', {
            'host': '127.0.0.1', 'port': emu.port, 'range_min_m': 0.5, 'range_max_m': 100.0})
        assert wait_for(lambda: len(listener.scans) >= 2, 20.0, spin=listener.spin), \
            driver.output()
        msg = listener.scans[-1][1]
        r = np.asarray(msg.ranges)
        a = np.degrees(_angles(msg))
        assert (msg.range_min, msg.range_max) == (0.5, 100.0)
        assert np.isneginf(r[np.abs(a) < 19]).all()                      # too close
        assert np.allclose(r[(a > 61) & (a < 119)], 3.0, atol=1 / 256)    # returns
        assert np.isnan(r[(a < -61) & (a > -119)]).all()                  # invalid marker
        assert np.isposinf(r[(a > 130) | (a < -130)]).all()               # no echo
        with np.errstate(invalid='ignore'):
            valid = (msg.range_min <= r) & (r <= msg.range_max)          # REP 117's check
        assert valid.tolist() == np.isfinite(r).tolist()
        assert driver.stop() == 0
    finally:
        emu.stop()


def _last_status(listener):
    return listener.diagnostics[-1].status[0] if listener.diagnostics else None


def test_unresolvable_host_is_a_diagnostics_error_at_once(start_node, listener):
    """A host name that does not resolve: ERROR naming it within seconds, still retrying."""
    t0 = time.monotonic()
    driver = start_node('aslam_lidar_driver', 'ld_oem_driver', {
        'host': 'lidar.invalid', 'port': 2111, 'diagnostics_period_s': 0.2})

    def named():
        st = _last_status(listener)
        return st is not None and st.level == st.ERROR and 'lidar.invalid' in st.message \
            and 'does not resolve' in st.message
    assert wait_for(named, 15.0, spin=listener.spin), (
        [s.status[0].message for s in listener.diagnostics[-3:]], driver.output())
    assert time.monotonic() - t0 < 15.0
    assert driver.proc.poll() is None               # keeps retrying (default: no deadline)
    assert driver.stop() == 0


def test_refused_port_is_an_error_until_the_device_comes(start_node, listener):
    """Nothing listens yet: ERROR naming host:port; once the device is there it streams."""
    port = _free_port()
    driver = start_node('aslam_lidar_driver', 'ld_oem_driver', {
        'host': '127.0.0.1', 'port': port, 'diagnostics_period_s': 0.2})

    def refused():
        st = _last_status(listener)
        return st is not None and st.level == st.ERROR and f'127.0.0.1:{port}' in st.message \
            and 'refused' in st.message
    assert wait_for(refused, 15.0, spin=listener.spin), driver.output()
    emu = LdOemEmulator(port=port, ranges_fn=lambda a: np.full(np.shape(a), 2.0))
    emu.start()             # the cable is plugged in
    try:
        assert wait_for(lambda: _last_status(listener).message == 'streaming', 20.0,
                        spin=listener.spin), (
            _last_status(listener).message, driver.output())
        assert driver.stop() == 0
    finally:
        emu.stop()


def test_connect_deadline_ends_the_node_with_code_1(start_node):
    t0 = time.monotonic()
    driver = start_node('aslam_lidar_driver', 'ld_oem_driver', {
        'host': 'lidar.invalid', 'connect_deadline_s': 1.5, 'diagnostics_period_s': 0.2})
    code = driver.proc.wait(20.0)
    assert code == 1, driver.output()
    assert time.monotonic() - t0 < 20.0
    assert 'connect_deadline_s' in driver.output() and 'lidar.invalid' in driver.output()

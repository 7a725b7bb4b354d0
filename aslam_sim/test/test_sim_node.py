"""The `sim` node as a real process over DDS: /clock speed, ground truth, collisions, errors."""

import math
import socket
import time

from nav_msgs.msg import Odometry
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import UInt32

from aslam_testing import NodeProcess, wait_for
from aslam_testing.param_client import ParameterClient

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Listener(Node):
    """Records /clock (with wall receive times), /sim/ground_truth and /sim/collisions."""

    def __init__(self, context):
        super().__init__('sim_listener', context=context)
        self.clock = []
        self.truth = []
        self.collisions = []
        self.create_subscription(Clock, '/clock', self._on_clock,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.create_subscription(Odometry, '/sim/ground_truth', self.truth.append, 10)
        self.create_subscription(UInt32, '/sim/collisions', self.collisions.append, LATCHED)

    def _on_clock(self, msg):
        self.clock.append((time.monotonic(), msg.clock.sec + msg.clock.nanosec * 1e-9))


@pytest.fixture
def start_sim(launch):
    """Start `sim` processes with conftest's `launch` (stopped, logs shown at teardown)."""
    return lambda params: launch('aslam_sim', 'sim', params)


@pytest.fixture
def listener(rclpy_context):
    node = Listener(rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    node.spin = lambda period: executor.spin_once(timeout_sec=period)
    yield node
    executor.shutdown()
    node.destroy_node()


def clock_rate(listener, wall_s=2.0):
    """Return sim seconds per wall second of /clock over about wall_s of wall time."""
    assert wait_for(lambda: listener.clock, 10.0, spin=listener.spin)
    start = listener.clock[-1]
    wait_for(lambda: listener.clock[-1][0] - start[0] > wall_s, wall_s + 10.0,
             spin=listener.spin)
    end = listener.clock[-1]
    return (end[1] - start[1]) / (end[0] - start[0])


def test_clock_runs_speed_times_faster_and_ground_truth_at_start(start_sim, listener):
    sim = start_sim({'world': 'small_rooms', 'speed': 4.0, 'start_pose': [1.0, 2.0, 0.5]})
    assert wait_for(lambda: len(listener.clock) > 5, 30.0, spin=listener.spin), sim.output()
    start = listener.clock[-1]
    rate = clock_rate(listener)
    end = listener.clock[-1]
    assert 2.5 < rate < 5.5, rate
    # /clock comes every clock_period_s (0.02 s) of wall time: ~50 per second
    per_s = len([c for c in listener.clock if c[0] >= start[0]]) / (end[0] - start[0])
    assert per_s > 15, per_s
    assert wait_for(lambda: len(listener.truth) > 3, 10.0, spin=listener.spin)
    gt = listener.truth[-1]
    assert gt.header.frame_id == 'map' and gt.child_frame_id == 'sim_ground_truth'
    p = gt.pose.pose
    assert (p.position.x, p.position.y) == pytest.approx((1.0, 2.0), abs=1e-6)
    assert 2 * math.atan2(p.orientation.z, p.orientation.w) == pytest.approx(0.5, abs=1e-6)
    # stamps are sim time and ~20 Hz in sim time
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in listener.truth]
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert sorted(gaps)[len(gaps) // 2] == pytest.approx(0.05, abs=0.02)
    assert wait_for(lambda: listener.collisions, 10.0, spin=listener.spin)
    assert listener.collisions[-1].data == 0
    assert sim.stop() == 0


def test_default_world_starts_at_the_paper_origin(start_sim, listener):
    # use_sim_time (as bringup sets for every node) must not stall the sim's own wall pacing
    sim = start_sim({'use_sim_time': True})
    assert wait_for(lambda: listener.truth, 30.0, spin=listener.spin), sim.output()
    p = listener.truth[-1].pose.pose.position
    assert (p.x, p.y) == pytest.approx((0.0, 0.0), abs=1e-6)
    assert wait_for(lambda: listener.clock and listener.clock[-1][1] > 1.0, 10.0,
                    spin=listener.spin)
    assert sim.stop() == 0


def test_speed_is_applied_at_runtime_and_bad_sets_are_refused(start_sim, listener):
    sim = start_sim({'world': 'small_rooms'})
    params = ParameterClient(listener, 'sim', listener.spin)
    assert wait_for(lambda: len(listener.clock) > 5, 30.0, spin=listener.spin), sim.output()
    assert 0.6 < clock_rate(listener) < 1.4
    assert params.set_one('speed', 4.0).successful
    listener.spin(0.5)                  # let /clock messages sent before the change arrive
    assert 2.5 < clock_rate(listener) < 5.5
    for name, value, reason in (('speed', -1.0, "'speed': must be > 0"),
                                ('world', 'paper_corridor', 'read-only'),
                                ('robot_radius_m', 0.3, 'read-only'),
                                ('use_sim_time', True, 'only be set at start-up')):
        result = params.set_one(name, value)
        assert not result.successful and reason in result.reason, (name, result.reason)
    assert 2.5 < clock_rate(listener, 1.0) < 5.5
    assert sim.stop() == 0


@pytest.mark.parametrize('params, name', [
    ({'speed': -2.0}, 'speed'),
    ({'world': 'atlantis'}, 'world'),
    ({'start_pose': [-1.1, 0.0, 0.0]}, 'start_pose'),     # inside the corridor's end wall
    ({'lidar_port': 70000}, 'lidar_port'),
    ({'base_port': '/tmp/aslam-sim-test-link'}, 'key_file'),
])
def test_bad_parameter_exits_nonzero_naming_it(tmp_path, ros_domain, params, name):
    proc = NodeProcess('aslam_sim', 'sim', params, log_dir=tmp_path)
    deadline = time.monotonic() + 30.0
    while proc.alive() and time.monotonic() < deadline:
        time.sleep(0.1)
    code = proc.stop()
    out = proc.log_path.read_text()
    assert code == 2, out
    assert name in out and 'invalid configuration' in out, out


def test_short_key_file_is_rejected(tmp_path, ros_domain):
    key = tmp_path / 'key.bin'
    key.write_bytes(b'secret')
    key.chmod(0o600)
    proc = NodeProcess('aslam_sim', 'sim', {'base_port': str(tmp_path / 'link'),
                                            'key_file': str(key)}, log_dir=tmp_path)
    deadline = time.monotonic() + 30.0
    while proc.alive() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert proc.stop() == 2
    out = proc.log_path.read_text()
    assert "'key_file'" in out and 'secret' not in out    # the key itself is never printed


def test_key_file_readable_by_others_is_rejected(tmp_path, ros_domain):
    key = tmp_path / 'key.bin'
    key.write_bytes(bytes(range(32)))
    key.chmod(0o644)
    proc = NodeProcess('aslam_sim', 'sim', {'base_port': str(tmp_path / 'link'),
                                            'key_file': str(key)}, log_dir=tmp_path)
    deadline = time.monotonic() + 30.0
    while proc.alive() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert proc.stop() == 2
    out = proc.log_path.read_text()
    assert "'key_file'" in out and f'chmod 600 {key}' in out


def test_lidar_port_in_use_is_a_clear_error(tmp_path, ros_domain):
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = NodeProcess('aslam_sim', 'sim', {'lidar_port': port}, log_dir=tmp_path)
        deadline = time.monotonic() + 30.0
        while proc.alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        code = proc.stop()
    out = proc.log_path.read_text()
    assert code == 2, out
    assert "'lidar_port'" in out and 'cannot serve' in out, out

"""base_driver as a real process over a real pty to the base emulator and a real Simulation."""

import math
import re
import time

from action_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor

from aslam_msgs.action import FollowPath
from aslam_msgs.msg import BaseStatus
from aslam_testing import action_answers, param_client, wait_for

R = FollowPath.Result


def zigzag_path(n=40, frame='odom'):
    """Return n waypoints along the corridor, weaving 0.2 m either side of its centre line."""
    path = Path()
    path.header.frame_id = frame
    for i in range(n):
        p = PoseStamped()
        p.header.frame_id = frame
        p.pose.position.x = 0.2 * (i + 1)
        p.pose.position.y = 0.75 + 0.2 * math.sin(i * 0.5)
        p.pose.orientation.w = 1.0
        path.poses.append(p)
    return path


class Client:
    """Test-side ROS node: FollowPath client, /odom and /base/status listener."""

    def __init__(self, ctx):
        self.node = rclpy.create_node('test_base_client', context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.action = ActionClient(self.node, FollowPath, 'follow_path')
        self.odom, self.status, self.feedback = [], [], []
        self.node.create_subscription(Odometry, 'odom', self.odom.append, 10)
        self.node.create_subscription(BaseStatus, 'base/status', self.status.append, 10)

    def spin(self, period):
        self.executor.spin_once(timeout_sec=period)

    def send(self, path, timeout=20.0):
        assert wait_for(lambda: self.action.server_is_ready(), timeout, spin=self.spin)
        assert action_answers(self.action, timeout, spin=self.spin)
        future = self.action.send_goal_async(FollowPath.Goal(path=path),
                                             feedback_callback=self.feedback.append)
        assert wait_for(future.done, timeout, spin=self.spin)
        handle = future.result()
        assert handle.accepted
        return handle

    def close(self):
        self.action.destroy()
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def client(rclpy_context):
    c = Client(rclpy_context)
    yield c
    c.close()


def driver_params(link, key_file, **extra):
    params = {'port': link, 'key_file': str(key_file), 'use_sim_time': True,
              'max_packet': 240, 'status_period': 0.5}
    params.update(extra)
    return params


@pytest.mark.timeout(120)
def test_path_delivered_and_followed_under_loss(launch, sim_base, client, key_file):
    """A 40-waypoint path crosses a 30 % loss + bit-error link and the robot follows it."""
    sb = sim_base(key_file.read_bytes(), speed=5.0, loss_rate=0.3, bit_error_rate=1e-4, seed=7)
    # at 30 % loss the base's telemetry can go quiet for over 10 s (retransmitted chunks and
    # their acks share its duty-cycle budget): a link this bad wants a longer link_timeout,
    # or the path is abandoned as LINK_LOST (seen once in a CI dry run)
    driver = launch('aslam_base_lora', 'base_driver',
                    driver_params(sb.link_path, key_file, path_simplify_tolerance_m=0.0,
                                  link_timeout=6.0))
    assert wait_for(lambda: client.status and client.status[-1].link_up, 40, spin=client.spin)
    first_up = len(client.status) - 1
    handle = client.send(zigzag_path())
    result_future = handle.get_result_async()
    assert wait_for(result_future.done, 90, spin=client.spin), driver.output()[-3000:]
    result = result_future.result().result
    assert result.result_code == R.SUCCEEDED, (result.message, sb.emulator.error)
    assert result_future.result().status == GoalStatus.STATUS_SUCCEEDED
    x, y, _ = sb.sim.true_pose
    assert math.hypot(x - 8.0, y - (0.75 + 0.2 * math.sin(39 * 0.5))) < 0.3   # slip drift
    fb = client.feedback[-1].feedback
    assert fb.waypoint_count == 40 and fb.chunks_total == 1
    # /odom: one per telemetry frame, measurement-time stamps, covariance, twist in base_link
    assert len(client.odom) >= 5
    stamps = [o.header.stamp.sec + o.header.stamp.nanosec * 1e-9 for o in client.odom]
    assert stamps == sorted(stamps)
    o = client.odom[-1]
    assert o.header.frame_id == 'odom' and o.child_frame_id == 'base_link'
    assert o.pose.covariance[0] > 0 and o.pose.covariance[35] > 0
    assert any(abs(m.twist.twist.linear.x) > 0.1 for m in client.odom)
    st = client.status[-1]
    assert st.region == 'EU868' and 'g3' in st.sub_band
    assert st.duty_cycle_limit == pytest.approx(0.1)
    assert 0 < st.airtime_used_s <= st.duty_cycle_limit * st.airtime_window_s
    assert st.frames_sent > 0 and st.frames_received > 0
    # 30 % loss must show up: as counter gaps, or (when every loss fell in a silence that
    # ended the session, so no later frame of that session revealed the gap) as a link drop.
    assert sb.emulator.channel.stats['base'].lost > 0
    link_dropped = any(not s.link_up for s in client.status[first_up:])
    assert st.frames_lost > 0 or link_dropped


@pytest.mark.timeout(90)
def test_link_waits_for_the_first_clock_with_use_sim_time(launch, sim_base, client, key_file):
    """Sim time reads 0 until /clock comes: the link opens then, and no age jumps past it.

    The sim runs at 5x for 5 s of wall time before its first /clock (25 s of sim time). A
    session opened at time 0 would see the telemetry's age jump by those 25 s when the clock
    came and report the link down (seen under load: "no telemetry for 7.1 s: link down"
    1.8 s after the first session, then a second session).
    """
    sb = sim_base(key_file.read_bytes(), speed=5.0, clock_delay_s=5.0)
    driver = launch('aslam_base_lora', 'base_driver', driver_params(sb.link_path, key_file))
    assert wait_for(lambda: sb.clock_started is not None and client.status
                    and client.status[-1].link_up, 40, spin=client.spin), driver.output()[-2000:]
    # the link has had 3 s of wall time (15 s of sim time) with the clock running
    assert wait_for(lambda: time.monotonic() > sb.clock_started + 3.0, 10, spin=client.spin)
    out = driver.output()
    assert 'waiting for /clock' in out, out[-2000:]
    assert 'link down' not in out, out[-2000:]
    assert out.count('session with the base') == 1, out[-2000:]
    assert client.status[-1].link_up


@pytest.mark.timeout(90)
def test_link_cut_stops_robot_within_command_timeout(launch, sim_base, client, key_file):
    """Cutting the radio mid-path: the base commands zero within the 1 s deadman."""
    sb = sim_base(key_file.read_bytes(), speed=3.0)
    launch('aslam_base_lora', 'base_driver', driver_params(sb.link_path, key_file))
    assert wait_for(lambda: client.status and client.status[-1].link_up, 40, spin=client.spin)
    client.send(zigzag_path())
    robot = sb.sim.robot
    assert wait_for(lambda: robot.body_velocity[0] > 0.2, 30, spin=client.spin)
    sb.emulator.set_link_cut(True)
    t_cut = sb.now()
    commanded_zero = at_rest = None
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and at_rest is None:
        with sb.sim.lock:
            target, velocity, now = robot.target_velocity, robot.body_velocity, sb.now()
        if commanded_zero is None and not any(target):
            commanded_zero = now
        if commanded_zero is not None and not any(velocity):
            at_rest = now
        time.sleep(0.002)
    assert commanded_zero is not None and at_rest is not None
    # deadman = 1 s after the last frame heard (<= the cut), checked every 50 ms control tick;
    # this loop polls in wall time at 3x sim speed, so on a loaded machine it notices late
    # (1.11 s once under a full test run); without the deadman the base runs on until the
    # link-lost abort, seconds later
    assert commanded_zero - t_cut <= 1.0 + 0.25
    assert at_rest - t_cut <= 1.0 + 0.1 + 0.4 / robot.limits.max_lin_acc_mps2 + 0.05
    x0 = robot.true_pose[0]
    sb.sim.clock.sleep(1.0, timeout_s=5.0)
    assert robot.true_pose[0] == pytest.approx(x0, abs=1e-6)     # it stays stopped


BAD_PARAMETERS = [
    ({'max_packet': 20}, 'max_packet'),
    ({'sf': 13}, 'sf'),
    ({'sub_band': 'g9'}, 'sub_band'),
    ({'region': 'AS923'}, 'region'),
    ({'keepalive_period': 2.0}, 'keepalive_period'),
    ({'bw_khz': 100.0}, 'bw_khz'),
    ({'l': -0.1}, 'l'),
]


@pytest.mark.parametrize('bad, name', BAD_PARAMETERS)
def test_bad_parameter_is_a_startup_error(launch, key_file, bad, name):
    params = {'port': '/tmp/nonexistent_tty', 'key_file': str(key_file), **bad}
    node = launch('aslam_base_lora', 'base_driver', params)
    assert wait_for(lambda: not node.alive(), 20)
    assert node.proc.returncode == 2
    # a range in the parameter's descriptor is checked by rclpy, the rest by the config
    assert re.search(rf"'{name}'|Parameter {name} out of range", node.output()), node.output()


def test_missing_or_short_key_refused(launch, tmp_path):
    short = tmp_path / 'short.key'
    short.write_bytes(b'0123456789')
    short.chmod(0o600)
    shared = tmp_path / 'shared.key'
    shared.write_bytes(b'0123456789abcdef0123')
    shared.chmod(0o644)
    nodes = [launch('aslam_base_lora', 'base_driver', {'port': '/tmp/x'}),
             launch('aslam_base_lora', 'base_driver', {'port': '/tmp/x', 'key_file': str(short)}),
             launch('aslam_base_lora', 'base_driver', {'port': '/tmp/x', 'key_file': str(shared)})]
    for node in nodes:
        assert wait_for(lambda n=node: not n.alive(), 20)
        assert node.proc.returncode != 0
        assert "'key_file'" in node.output()
    assert '0123456789' not in nodes[1].output()       # the key is never logged
    assert f'chmod 600 {shared}' in nodes[2].output()


@pytest.mark.timeout(90)
def test_with_the_sim_node(launch, client, key_file, tmp_path):
    """The demo wiring: `sim` links its base emulator at base_port, base_driver opens it."""
    link = tmp_path / 'sim_base'
    launch('aslam_sim', 'sim', {'world': 'paper_corridor', 'speed': 4.0, 'base_port': str(link),
                                'key_file': str(key_file)})
    driver = launch('aslam_base_lora', 'base_driver', driver_params(str(link), key_file))
    assert wait_for(lambda: client.status and client.status[-1].link_up, 40, spin=client.spin), \
        driver.output()[-2000:]
    handle = client.send(zigzag_path(10))
    result_future = handle.get_result_async()
    assert wait_for(result_future.done, 60, spin=client.spin), driver.output()[-3000:]
    assert result_future.result().result.result_code == R.SUCCEEDED
    # /odom comes at the telemetry rate: the frame after arrival shows the base at the goal
    assert wait_for(lambda: abs(client.odom[-1].pose.pose.position.x - 2.0) < 0.1, 5,
                    spin=client.spin)


@pytest.mark.timeout(90)
def test_cmd_vel_plan_topic_and_map_frame(launch, sim_base, client, key_file):
    """Manual /cmd_vel driving, then a map-frame /plan moved to odom via /slam/pose."""
    from geometry_msgs.msg import PoseWithCovarianceStamped, Twist
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    sb = sim_base(key_file.read_bytes(), speed=3.0)
    driver = launch('aslam_base_lora', 'base_driver',
                    driver_params(sb.link_path, key_file, follow_plan_topic=True))
    assert wait_for(lambda: client.status and client.status[-1].link_up, 40, spin=client.spin)
    cmd = client.node.create_publisher(Twist, 'cmd_vel', 10)
    # the 3 s of joystick below must not be spent on DDS discovery of the new publisher
    assert wait_for(lambda: cmd.get_subscription_count() > 0, 10, spin=client.spin)
    twist = Twist()
    twist.linear.x = 0.2
    robot = sb.sim.robot
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end and robot.true_pose[0] < 0.3:
        cmd.publish(twist)                      # a joystick at ~20 Hz: the budget throttles
        client.spin(0.05)
    assert robot.true_pose[0] > 0.1
    assert 'cmd_vel throttled' in driver.output()
    cmd.publish(Twist())                        # zero after motion: an acknowledged STOP
    assert wait_for(lambda: not any(robot.target_velocity), 10, spin=client.spin)
    # SLAM says the robot is 1.0 m further along x and 0.5 m further along y in map
    assert wait_for(lambda: len(client.odom) >= 2, 10, spin=client.spin)
    odom = client.odom[-1]
    slam = PoseWithCovarianceStamped()
    slam.header.stamp = odom.header.stamp
    slam.header.frame_id = 'map'
    slam.pose.pose.position.x = odom.pose.pose.position.x + 1.0
    slam.pose.pose.position.y = odom.pose.pose.position.y + 0.5
    slam.pose.pose.orientation = odom.pose.pose.orientation
    pose_pub = client.node.create_publisher(PoseWithCovarianceStamped, 'slam/pose', 10)
    # a pose published before discovery is lost (volatile QoS): the plan would then be taken
    # as already in odom (a CI dry run ended at the map-frame goal, 1.1 m off)
    assert wait_for(lambda: pose_pub.get_subscription_count() > 0, 10, spin=client.spin)
    pose_pub.publish(slam)
    client.spin(0.5)
    plan_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    plan = Path()
    plan.header.frame_id = 'map'
    for x in (2.0, 2.5, 3.0):
        p = PoseStamped()
        p.pose.position.x, p.pose.position.y = x, 1.25
        plan.poses.append(p)
    client.node.create_publisher(Path, 'plan', plan_qos).publish(plan)
    assert wait_for(lambda: client.status[-1].path_state == 3, 40, spin=client.spin), \
        driver.output()[-2000:]
    x, y, _ = sb.sim.true_pose                  # world = odom here (start pose at the origin)
    assert math.hypot(x - 2.0, y - 0.75) < 0.15


def test_map_frame_path_follows_map_to_odom_corrections(launch, sim_base, client, key_file):
    """SLAM moves map->odom mid-path (slip drift corrected): the rest is sent again, moved."""
    from geometry_msgs.msg import TransformStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from tf2_msgs.msg import TFMessage
    sb = sim_base(key_file.read_bytes(), speed=3.0)
    driver = launch('aslam_base_lora', 'base_driver',
                    driver_params(sb.link_path, key_file, path_refresh_m=0.05,
                                  path_refresh_period_s=1.0))
    tf_pub = client.node.create_publisher(
        TFMessage, '/tf', QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))

    def publish_map_odom(dy):
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = 'map', 'odom'
        t.transform.translation.y = dy
        t.transform.rotation.w = 1.0
        tf_pub.publish(TFMessage(transforms=[t]))

    assert wait_for(lambda: client.status and client.status[-1].link_up, 40, spin=client.spin)
    assert wait_for(lambda: tf_pub.get_subscription_count() > 0, 10, spin=client.spin)
    publish_map_odom(0.0)
    client.spin(0.3)
    path = zigzag_path(16, frame='map')
    for p in path.poses:                                 # straight down the corridor
        p.pose.position.y = 0.75
    handle = client.send(path)
    result_future = handle.get_result_async()
    robot = sb.sim.robot
    assert wait_for(lambda: robot.true_pose[0] > 1.0, 60, spin=client.spin)
    publish_map_odom(0.2)            # the odom origin sits 0.2 m further along map y
    assert wait_for(result_future.done, 60, spin=client.spin), driver.output()[-3000:]
    assert result_future.result().result.result_code == R.SUCCEEDED
    assert 'sent again as path' in driver.output()
    x, y, _ = sb.sim.true_pose                         # world = odom here
    assert abs(x - 3.2) < 0.2 and abs(y - 0.55) < 0.1, (x, y)
    fb = client.feedback[-1].feedback       # counted over the whole (thinned: 2 ends) path
    assert fb.waypoint_count == 2 and fb.path_id != client.feedback[0].feedback.path_id


def set_parameters(client, timeout=20.0, **values):
    """Set parameters of the running base_driver over DDS, as `ros2 param set` does."""
    return param_client.set_parameters(client.node, 'base_driver', client.spin, timeout,
                                       **values)


@pytest.mark.parametrize('values, reason', [
    ({'baud': 115200}, 'read-only'),
    ({'sf': 9}, 'read-only'),
    ({'use_sim_time': True}, 'only be set at start-up'),
    ({'path_simplify_tolerance_m': -1.0}, "'path_simplify_tolerance_m': must be >= 0"),
])
def test_parameter_sets_that_are_refused_say_why(launch, client, key_file, values, reason):
    """A read-only parameter, use_sim_time and a bad value: refused with the reason."""
    driver = launch('aslam_base_lora', 'base_driver',
                    {'port': '/tmp/nonexistent_tty', 'key_file': str(key_file)})
    (result,) = set_parameters(client, **values)
    assert not result.successful, driver.output()[-2000:]
    assert reason in result.reason
    assert 'parameters changed' not in driver.output()


def test_path_simplify_tolerance_applies_to_the_next_path(launch, client, key_file):
    """path_simplify_tolerance_m set over DDS thins the next path with the new value."""
    launch('aslam_base_lora', 'base_driver',
           {'port': '/tmp/nonexistent_tty', 'key_file': str(key_file)})
    path = zigzag_path(16)
    for p in path.poses:                                 # a straight line: 2 ends at 0.02 m
        p.pose.position.y = 0.75

    def waypoint_count():
        n = len(client.feedback)
        client.send(path)
        assert wait_for(lambda: len(client.feedback) > n, 10, spin=client.spin)
        return client.feedback[-1].feedback.waypoint_count

    assert waypoint_count() == 2
    (result,) = set_parameters(client, path_simplify_tolerance_m=0.0)
    assert result.successful, result.reason
    assert waypoint_count() == 16

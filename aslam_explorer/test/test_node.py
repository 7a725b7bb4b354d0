"""The explorer node over real DDS: Explore action, service and action calls, status, errors.

The test process plays the rest of the stack on the same DDS domain (map, scan, odometry,
frontier goal selection, the planner and the base's follow_path action), so this checks the
node's wiring and message conversions; tests/test_e2e_explore.py runs it with the real nodes.
"""

import json
import math
import os
import signal
import time

from action_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, TransformStamped
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters
from rclpy.action import ActionClient, ActionServer, CancelResponse
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.task import Future
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from aslam_common.ros.qos import MAP_QOS, TF_QOS
from aslam_msgs.action import Explore, FollowPath
from aslam_msgs.msg import ExplorationStatus
from aslam_msgs.srv import PlanPath, SaveMap, SelectGoal
from aslam_testing import action_answers, param_client, wait_for

try:
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None

MAP_TO_ODOM = (0.5, -0.3, 0.2)       # the fake SLAM's correction: odom differs from map


def _se2(a, b):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def _inv(a):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])




class FakeStack(Node):
    """Map, scan, odometry, frontier, planner and base, answering like the real nodes."""

    def __init__(self, context, goals, planner=True):
        super().__init__('fake_stack', context=context)
        self.robot = [0.0, 0.0]
        self.goals = list(goals)
        self.selects, self.plans, self.follows, self.saves = [], [], [], []
        self.path_frames, self.follow_speeds = [], []
        self.sensors_on = True
        self.slam_on = True                  # False: slam/pose stops (SLAM frozen)
        self.status, self.goal_poses = [], []
        self.map_pub = self.create_publisher(OccupancyGrid, 'map', MAP_QOS)
        self.scan_pub = self.create_publisher(LaserScan, 'scan', qos_profile_sensor_data)
        self.odom_pub = self.create_publisher(Odometry, 'odom', 10)
        self.pose_pub = self.create_publisher(PoseWithCovarianceStamped, 'slam/pose', 10)
        self.create_service(SelectGoal, 'frontier/select_goal', self.select)
        if planner:                          # else start_planner() later
            self.start_planner()
        self.create_service(SaveMap, 'slam/save_map', self.save)
        self.cancels = 0
        ActionServer(self, FollowPath, 'follow_path', execute_callback=self.follow_path,
                     cancel_callback=self.on_cancel)
        self.create_subscription(ExplorationStatus, 'exploration/status', self.status.append, 10)
        self.create_subscription(PoseStamped, 'goal_pose', self.goal_poses.append, 10)
        self.create_timer(0.1, self.publish_sensors)
        self.target = None
        self.arrived = None
        self.speed_mps = 1.0
        self.scan_obstacle = None            # m ahead of the robot, seen in the scan
        self.publish_map()

    def publish_map(self):
        grid = OccupancyGrid()
        grid.header.frame_id = 'map'
        grid.info.resolution, grid.info.width, grid.info.height = 0.1, 40, 20
        grid.info.origin.position.x, grid.info.origin.position.y = -1.0, -1.0
        data = np.full((20, 40), -1, np.int8)
        data[:, :10] = 0                     # x in [-1, 0): known
        grid.data = data.ravel().tolist()
        self.map_pub.publish(grid)

    def publish_sensors(self):
        if not self.sensors_on:
            return
        if self.target is not None:          # the base drives at 1 m/s toward the path end
            dx, dy = self.target[0] - self.robot[0], self.target[1] - self.robot[1]
            d = math.hypot(dx, dy)
            step = min(d, self.speed_mps * 0.1)
            if d > 0:
                self.robot[0] += step * dx / d
                self.robot[1] += step * dy / d
            if d <= 0.1 and not self.arrived.done():
                self.arrived.set_result(True)
        self.publish_map()
        stamp = self.get_clock().now().to_msg()
        self.scan_pub.publish(self.scan())
        odom = Odometry()
        odom.header.stamp = stamp
        ox, oy, oyaw = _se2(_inv(MAP_TO_ODOM), (*self.robot, 0.0))
        odom.pose.pose.position.x, odom.pose.pose.position.y = ox, oy
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = (
            math.sin(oyaw / 2), math.cos(oyaw / 2))
        self.odom_pub.publish(odom)
        pose = PoseWithCovarianceStamped()
        pose.header.stamp = stamp
        pose.header.frame_id = 'map'
        pose.pose.pose.position.x, pose.pose.pose.position.y = self.robot
        if self.slam_on:
            self.pose_pub.publish(pose)

    def scan(self):
        """Return the scan: empty, or returns scan_obstacle m ahead (+x, ±8°) when it is set."""
        msg = LaserScan()
        if self.scan_obstacle is None:
            return msg
        msg.header.frame_id = 'laser'
        msg.angle_min, msg.angle_increment = -math.pi, math.radians(0.5)
        msg.range_min, msg.range_max = 0.05, 30.0
        angles = msg.angle_min + msg.angle_increment * np.arange(720)
        msg.ranges = np.where(np.abs(angles) < math.radians(8.0), self.scan_obstacle,
                              np.inf).astype(np.float32).tolist()
        return msg

    def start_planner(self):
        self.create_service(PlanPath, 'planner/plan_path', self.plan)

    def select(self, req, res):
        self.selects.append(req)
        res.success = True
        if self.goals:
            res.goal.x, res.goal.y = self.goals.pop(0)
            res.weight = 3.5
        else:
            res.go_home, res.goal = True, req.home
        return res

    def plan(self, req, res):
        self.plans.append(req)
        res.success = not (req.goal.pose.position.x == 9.0)   # (9, 0) is unreachable
        res.message = '' if res.success else 'goal in an obstacle'
        res.path.header.frame_id = 'map'
        res.path.poses = [req.start, req.goal]
        res.length_m = math.dist((req.start.pose.position.x, req.start.pose.position.y),
                                 (req.goal.pose.position.x, req.goal.pose.position.y))
        return res

    def save(self, req, res):
        self.saves.append(req.path)
        res.success, res.yaml_path = True, req.path + '.yaml'
        return res

    def on_cancel(self, _request):
        self.cancels += 1
        self.target = None                   # the base stops
        if self.arrived is not None and not self.arrived.done():
            self.arrived.set_result(False)
        return CancelResponse.ACCEPT

    async def follow_path(self, goal_handle):
        path = goal_handle.request.path
        end = path.poses[-1].pose.position
        self.path_frames.append(path.header.frame_id)
        if path.header.frame_id == 'odom':      # the base drives odom paths: back to map here
            x, y, _ = _se2(MAP_TO_ODOM, (end.x, end.y, 0.0))
            end = type(end)(x=x, y=y)
        self.follows.append((round(end.x, 3), round(end.y, 3)))
        self.follow_speeds.append(goal_handle.request.max_speed_mps)
        self.target, self.arrived = (end.x, end.y), Future()
        if not await self.arrived:
            goal_handle.canceled()
            return FollowPath.Result(result_code=FollowPath.Result.CANCELLED)
        goal_handle.succeed()
        return FollowPath.Result(result_code=FollowPath.Result.SUCCEEDED)


@pytest.fixture
def explorer(launch):
    """Start the installed explorer with conftest's `launch` (stopped, log shown at teardown)."""
    return lambda params: launch('aslam_explorer', 'explorer', params)


def explore_client(stack, explorer_process):
    """Spin the fake stack; return (executor, Explore client, spin) once the server answers."""
    executor = SingleThreadedExecutor(context=stack.context)
    executor.add_node(stack)
    client = ActionClient(stack, Explore, 'explore')
    spin = lambda t: executor.spin_once(timeout_sec=t)  # noqa: E731
    assert wait_for(client.server_is_ready, 30, spin=spin), explorer_process.output()
    assert action_answers(client, 20, spin=spin), explorer_process.output()
    return executor, client, spin


@pytest.mark.timeout(90)
def test_explore_action_runs_the_loop_against_the_services(rclpy_context, explorer):
    explorer = explorer({
        'arrival_tolerance_m': 0.2, 'map_settle_s': 0.0, 'map_wait_s': 0.3,
        'request_timeout_s': 5.0, 'tick_period_s': 0.05})
    stack = FakeStack(rclpy_context, goals=[(9.0, 0.0), (1.5, 0.0), (1.5, 1.0)])
    executor, client, spin = explore_client(stack, explorer)

    feedback = []
    goal = Explore.Goal(use_aoi=True, aoi_x_min=-1.0, aoi_x_max=1.0, aoi_y_min=-1.0,
                        aoi_y_max=1.0, max_iterations=5, strategy='nearest',
                        save_map_path='/tmp/never/written')
    sent = client.send_goal_async(goal, feedback_callback=lambda fb: feedback.append(fb.feedback))
    assert wait_for(sent.done, 10, spin=spin)
    handle = sent.result()
    assert handle.accepted
    result_future = handle.get_result_async()
    assert wait_for(result_future.done, 60, spin=spin), explorer.output()
    result = result_future.result().result

    assert result.status == ExplorationStatus.DONE, result.message
    assert 'no frontier left' in result.message and 'back home' in result.message
    assert result.iterations == 2
    assert result.map_yaml_path == '/tmp/never/written.yaml'
    # known share of the AOI [-1, 1] x [-1, 1] on the fake map: x in [-1, 0) = half
    assert result.coverage_pct == pytest.approx(50.0, abs=0.1)
    assert 3.0 < result.distance_m < 5.0
    # the unreachable goal was sent back as failed, then the next goal was used
    assert [(p.x, p.y) for p in stack.selects[1].failed_goals] == [(9.0, 0.0)]
    assert stack.selects[0].strategy == 'nearest' and stack.selects[0].use_aoi
    # paths go to the base in odom, via map→odom estimated from slam/pose and /odom
    assert stack.path_frames == ['odom'] * 3
    assert stack.follows == [(1.5, 0.0), (1.5, 1.0), (0.0, 0.0)]   # the last one is home
    assert [(round(p.pose.position.x, 2), round(p.pose.position.y, 2))
            for p in stack.goal_poses] == [(1.5, 0.0), (1.5, 1.0), (0.0, 0.0)]
    states = {s.state_name for s in stack.status}
    assert {'SELECTING', 'MOVING', 'RETURNING_HOME'} <= states
    assert any(f.state_name == 'MOVING' and f.iteration >= 1 for f in feedback)
    assert 'iteration 1/5: goal (1.50, 0.00) weight 3.50' in explorer.output()
    executor.shutdown()
    stack.destroy_node()


def test_bad_parameter_stops_the_node_naming_it(explorer):
    node = explorer({'progress_timeout_s': 0.0})
    assert wait_for(lambda: not node.alive(), 20)
    assert node.proc.returncode == 2
    assert 'progress_timeout_s' in node.output()


@pytest.mark.timeout(60)
def test_cancelling_the_explore_goal_stops_the_base_and_aborts(rclpy_context, explorer):
    node = explorer({'tick_period_s': 0.05, 'map_settle_s': 0.0, 'map_wait_s': 0.3,
                     'segment_m': 0.0})
    stack = FakeStack(rclpy_context, goals=[(3.0, 0.0)])
    stack.speed_mps = 0.05                           # slow enough to be cancelled on the way
    executor, client, spin = explore_client(stack, node)
    sent = client.send_goal_async(Explore.Goal())
    assert wait_for(sent.done, 10, spin=spin) and sent.result().accepted
    handle = sent.result()
    assert wait_for(lambda: stack.follows, 20, spin=spin), node.output()
    cancel = handle.cancel_goal_async()
    assert wait_for(cancel.done, 10, spin=spin)
    result_future = handle.get_result_async()
    assert wait_for(result_future.done, 20, spin=spin), node.output()
    result = result_future.result().result
    assert result.status == ExplorationStatus.ABORTED and result.message == 'cancelled'
    assert wait_for(lambda: stack.cancels == 1, 10, spin=spin)
    assert stack.target is None and stack.robot[0] < 1.0
    executor.shutdown()
    stack.destroy_node()


@pytest.mark.timeout(60)
def test_something_in_the_scan_ahead_stops_the_base_until_it_is_gone(rclpy_context, explorer):
    node = explorer({'tick_period_s': 0.05, 'map_settle_s': 0.0, 'map_wait_s': 0.3,
                     'segment_m': 0.0, 'guard_clear_s': 0.3})
    stack = FakeStack(rclpy_context, goals=[(3.0, 0.0)])
    stack.speed_mps = 0.2
    executor, client, spin = explore_client(stack, node)
    sent = client.send_goal_async(Explore.Goal())
    assert wait_for(sent.done, 10, spin=spin) and sent.result().accepted
    assert wait_for(lambda: stack.follows and stack.target is not None, 20, spin=spin), \
        node.output()
    stack.scan_obstacle = 0.8                        # a person steps in 0.8 m ahead
    assert wait_for(lambda: stack.cancels == 1, 10, spin=spin), node.output()
    assert stack.target is None and len(stack.follows) == 1
    assert wait_for(lambda: stack.status and 'in the scan' in stack.status[-1].message, 10,
                    spin=spin)
    stopped_at = stack.robot[0]
    for _ in range(20):                              # still there: the base stays stopped
        spin(0.05)
    assert len(stack.follows) == 1 and stack.robot[0] == stopped_at
    stack.scan_obstacle = None                       # gone: a new path from where it stands
    assert wait_for(lambda: len(stack.follows) == 2, 10, spin=spin), node.output()
    assert abs(stack.plans[-1].start.pose.position.x - stopped_at) < 0.25
    executor.shutdown()
    stack.destroy_node()


def set_parameters(node, spin, **values):
    """Set parameters of /explorer through its SetParameters service, as `ros2 param set` does."""
    return param_client.set_parameters(node, 'explorer', spin, **values)


@pytest.mark.timeout(90)
def test_runtime_parameters_change_the_running_exploration(rclpy_context, explorer):
    node = explorer({'arrival_tolerance_m': 0.2, 'map_settle_s': 0.0, 'map_wait_s': 0.3,
                     'tick_period_s': 0.05, 'segment_m': 0.0})
    stack = FakeStack(rclpy_context, goals=[(1.5, 0.0), (1.5, 1.0), (0.5, 1.0), (0.5, 0.5)])
    stack.speed_mps = 0.5
    executor, client, spin = explore_client(stack, node)
    sent = client.send_goal_async(Explore.Goal())
    assert wait_for(sent.done, 10, spin=spin) and sent.result().accepted
    result_future = sent.result().get_result_async()

    assert wait_for(lambda: stack.follows, 20, spin=spin), node.output()
    assert all(r.successful for r in set_parameters(stack, spin, strategy='nearest',
                                                    max_speed_mps=0.3))
    # the next SelectGoal asks for the new strategy, the next path goes out at the new speed
    assert wait_for(lambda: len(stack.follows) >= 2, 20, spin=spin), node.output()
    assert [s.strategy for s in stack.selects[:2]] == ['paper', 'nearest']
    assert stack.follow_speeds[:2] == [0.0, pytest.approx(0.3)]
    # a cap at the goals dispatched so far: this goal is the last one, and no drive home
    assert all(r.successful for r in set_parameters(stack, spin, max_iterations=2,
                                                    return_home=False))
    assert wait_for(result_future.done, 40, spin=spin), node.output()
    result = result_future.result().result
    assert result.status == ExplorationStatus.DONE, result.message
    assert result.message == 'max_iterations (2) reached; home return disabled'
    assert result.iterations == 2 and len(stack.selects) == 2
    assert stack.follows == [(1.5, 0.0), (1.5, 1.0)]
    assert any(s.max_iterations == 2 and s.strategy == 'nearest' for s in stack.status)
    executor.shutdown()
    stack.destroy_node()


@pytest.mark.timeout(60)
def test_read_only_and_bad_parameter_sets_are_refused_with_the_reason(rclpy_context, explorer):
    node = explorer({})
    probe = Node('probe', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)
    spin = lambda t: executor.spin_once(timeout_sec=t)  # noqa: E731
    for values, reason in [({'strategy': 'bogus'}, "'bogus' is not one of paper, nearest"),
                           ({'max_iterations': 0}, 'must be >= 1'),
                           ({'segment_m': 1.0}, 'read-only'),
                           ({'use_sim_time': True}, 'only be set at start-up')]:
        (result,) = set_parameters(probe, spin, **values)
        assert not result.successful and reason in result.reason, (values, result.reason)
    client = probe.create_client(GetParameters, '/explorer/get_parameters')
    assert wait_for(client.service_is_ready, 10, spin=spin)
    future = client.call_async(GetParameters.Request(names=['strategy', 'max_iterations',
                                                            'segment_m']))
    assert wait_for(future.done, 10, spin=spin), node.output()
    values = [v.string_value or v.integer_value or v.double_value for v in future.result().values]
    assert values == ['paper', 50, 6.0]
    executor.shutdown()
    probe.destroy_node()


def status_of(stack, state):
    return [s for s in stack.status if s.state == state]


@pytest.mark.timeout(60)
def test_startup_timeout_set_while_waiting_ends_the_wait(rclpy_context, explorer):
    node = explorer({'autostart': True, 'tick_period_s': 0.05})   # no sensors ever come
    stack = FakeStack(rclpy_context, goals=[])
    stack.sensors_on = False
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(stack)
    spin = lambda t: executor.spin_once(timeout_sec=t)  # noqa: E731
    assert wait_for(lambda: status_of(stack, ExplorationStatus.PAUSED), 30, spin=spin), \
        node.output()
    assert set_parameters(stack, spin, startup_timeout_s=0.5)[0].successful
    assert wait_for(lambda: status_of(stack, ExplorationStatus.FAILED), 10, spin=spin), \
        node.output()
    assert 'within 0.5 s of the start' in status_of(stack, ExplorationStatus.FAILED)[0].message
    executor.shutdown()
    stack.destroy_node()


@pytest.mark.timeout(60)
def test_silence_limit_set_while_paused_applies_to_the_pause(rclpy_context, explorer):
    node = explorer({'tick_period_s': 0.05, 'map_settle_s': 0.0, 'map_wait_s': 0.3,
                     'scan_silence_s': 0.5, 'segment_m': 0.0})
    stack = FakeStack(rclpy_context, goals=[(3.0, 0.0)])
    stack.speed_mps = 0.05
    executor, client, spin = explore_client(stack, node)
    sent = client.send_goal_async(Explore.Goal())
    assert wait_for(sent.done, 10, spin=spin) and sent.result().accepted
    result_future = sent.result().get_result_async()
    assert wait_for(lambda: stack.follows, 20, spin=spin), node.output()
    stack.status.clear()
    stack.sensors_on = False                           # LiDAR, odometry and pose go silent
    assert wait_for(lambda: status_of(stack, ExplorationStatus.PAUSED), 10, spin=spin), \
        node.output()
    assert set_parameters(stack, spin, silence_limit_s=1.0)[0].successful   # was 60 s
    assert wait_for(result_future.done, 10, spin=spin), node.output()
    result = result_future.result().result
    assert result.status == ExplorationStatus.FAILED
    assert 'gave up after 1 s paused' in result.message, result.message
    executor.shutdown()
    stack.destroy_node()


@pytest.mark.timeout(60)
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_shutdown_aborts_the_active_explore_goal_and_stops_the_base(rclpy_context, explorer,
                                                                    sig):
    # issue 22, fault 5: a goal active at shutdown was never aborted; its client waited forever
    node = explorer({'tick_period_s': 0.05, 'map_settle_s': 0.0, 'map_wait_s': 0.3,
                     'segment_m': 0.0})
    stack = FakeStack(rclpy_context, goals=[(3.0, 0.0)])
    stack.speed_mps = 0.05                             # still driving when the signal comes
    executor, client, spin = explore_client(stack, node)
    sent = client.send_goal_async(Explore.Goal())
    assert wait_for(sent.done, 10, spin=spin) and sent.result().accepted
    result_future = sent.result().get_result_async()
    assert wait_for(lambda: stack.follows, 20, spin=spin), node.output()
    os.killpg(node.proc.pid, sig)
    signalled = time.monotonic()
    assert wait_for(result_future.done, 5, spin=spin), node.output()
    assert time.monotonic() - signalled < 5.0
    assert result_future.result().status == GoalStatus.STATUS_ABORTED
    assert 'shut down' in result_future.result().result.message
    assert wait_for(lambda: stack.cancels, 5, spin=spin), 'the base was not stopped'
    assert wait_for(lambda: not node.alive(), 10, spin=spin), node.output()
    executor.shutdown()
    stack.destroy_node()


@pytest.mark.timeout(60)
@pytest.mark.skipif(TFMessage is None, reason='tf2_msgs not installed')
def test_a_frozen_slam_correction_pauses_though_odometry_still_comes(rclpy_context, explorer):
    # issue 22, fault 1: /odom combined with the last map→odom looked like a fresh pose
    node = explorer({'tick_period_s': 0.05, 'map_settle_s': 0.0, 'map_wait_s': 0.3,
                     'segment_m': 0.0, 'map_to_odom_silence_s': 1.0, 'pose_silence_s': 30.0})
    stack = FakeStack(rclpy_context, goals=[(3.0, 0.0)])
    stack.speed_mps = 0.05
    tf_pub = stack.create_publisher(TFMessage, '/tf', TF_QOS)

    def publish_tf():
        if not stack.slam_on:
            return
        t = TransformStamped()
        t.header.stamp = stack.get_clock().now().to_msg()
        t.header.frame_id, t.child_frame_id = 'map', 'odom'
        t.transform.translation.x, t.transform.translation.y = MAP_TO_ODOM[:2]
        t.transform.rotation.z = math.sin(MAP_TO_ODOM[2] / 2)
        t.transform.rotation.w = math.cos(MAP_TO_ODOM[2] / 2)
        tf_pub.publish(TFMessage(transforms=[t]))
    stack.create_timer(0.05, publish_tf)
    executor, client, spin = explore_client(stack, node)
    sent = client.send_goal_async(Explore.Goal())
    assert wait_for(sent.done, 10, spin=spin) and sent.result().accepted
    result_future = sent.result().get_result_async()
    assert wait_for(lambda: stack.follows, 20, spin=spin), node.output()
    stack.status.clear()
    stack.slam_on = False                                # SLAM frozen: no /tf, no slam/pose
    assert wait_for(lambda: status_of(stack, ExplorationStatus.PAUSED), 10, spin=spin), \
        node.output()
    assert 'SLAM correction (/tf map→odom) silent for' in \
        status_of(stack, ExplorationStatus.PAUSED)[0].message
    assert wait_for(lambda: stack.cancels, 5, spin=spin), 'the base was not stopped'
    stack.slam_on = True
    assert wait_for(lambda: stack.status and stack.status[-1].state != ExplorationStatus.PAUSED,
                    10, spin=spin), node.output()
    sent.result().cancel_goal_async()
    assert wait_for(result_future.done, 10, spin=spin), node.output()
    executor.shutdown()
    stack.destroy_node()


def test_slam_lost_on_its_status_topic_pauses_and_stops_the_base(rclpy_context, explorer):
    # issue 21: /slam/status LOST: the base stops, the status says why; OK again: resumes
    node = explorer({'tick_period_s': 0.05, 'map_settle_s': 0.0, 'map_wait_s': 0.3,
                     'segment_m': 0.0, 'relocalise_wait_s': 30.0})
    stack = FakeStack(rclpy_context, goals=[(3.0, 0.0)])
    stack.speed_mps = 0.05
    slam_status = stack.create_publisher(String, 'slam/status', MAP_QOS)
    executor, client, spin = explore_client(stack, node)
    sent = client.send_goal_async(Explore.Goal())
    assert wait_for(sent.done, 10, spin=spin) and sent.result().accepted
    result_future = sent.result().get_result_async()
    assert wait_for(lambda: stack.follows, 20, spin=spin), node.output()
    stack.status.clear()
    slam_status.publish(String(data=json.dumps({'state': 'LOST', 'reason': 'inconsistent'})))
    assert wait_for(lambda: status_of(stack, ExplorationStatus.PAUSED), 10, spin=spin), \
        node.output()
    assert 'SLAM LOST (inconsistent); base stopped, re-localising' in \
        status_of(stack, ExplorationStatus.PAUSED)[0].message
    assert wait_for(lambda: stack.cancels, 5, spin=spin), 'the base was not stopped'
    slam_status.publish(String(data=json.dumps({'state': 'OK', 'reason': ''})))
    assert wait_for(lambda: stack.status and stack.status[-1].state != ExplorationStatus.PAUSED,
                    10, spin=spin), node.output()
    sent.result().cancel_goal_async()
    assert wait_for(result_future.done, 10, spin=spin), node.output()
    executor.shutdown()
    stack.destroy_node()


@pytest.mark.timeout(60)
def test_a_service_not_up_is_called_once_it_is_within_the_request_timeout(rclpy_context,
                                                                         explorer):
    # bench_faults: a planner frozen 25 s dropped out of DDS discovery; 'not available' was
    # retried 3 times 1 s apart and the exploration FAILED
    node = explorer({'tick_period_s': 0.05, 'map_settle_s': 0.0, 'map_wait_s': 0.3,
                     'request_timeout_s': 15.0, 'retry_delay_s': 0.2, 'segment_m': 0.0})
    stack = FakeStack(rclpy_context, goals=[(1.0, 0.0)], planner=False)
    executor, client, spin = explore_client(stack, node)
    sent = client.send_goal_async(Explore.Goal())
    assert wait_for(sent.done, 10, spin=spin) and sent.result().accepted
    assert wait_for(lambda: stack.selects, 10, spin=spin), node.output()
    wait_for(lambda: False, 3.0, spin=spin)          # 15 retry delays: the old give-up
    assert not status_of(stack, ExplorationStatus.FAILED), status_of(
        stack, ExplorationStatus.FAILED)[0].message
    stack.start_planner()
    assert wait_for(lambda: stack.plans, 10, spin=spin), node.output()
    assert wait_for(lambda: stack.follows, 10, spin=spin), node.output()
    sent.result().cancel_goal_async()
    executor.shutdown()
    stack.destroy_node()

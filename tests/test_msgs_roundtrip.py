"""Every aslam_msgs interface survives a real DDS round trip: topic, service and action."""

import math
import threading

from action_msgs.msg import GoalStatus
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Path
import pytest
import rclpy
from rclpy.action import ActionClient, ActionServer
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from aslam_msgs.action import Explore, FollowPath
from aslam_msgs.msg import BaseStatus, ExplorationStatus, Frontier, FrontierArray
from aslam_msgs.srv import PlanPath, SaveMap, SelectGoal
from aslam_testing import action_answers, first_answer, wait_for


@pytest.fixture
def nodes(rclpy_context):
    """Two nodes (server side and client side) on one executor spinning in a thread."""
    server = rclpy.create_node('roundtrip_server', context=rclpy_context)
    client = rclpy.create_node('roundtrip_client', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(server)
    executor.add_node(client)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield server, client
    executor.shutdown()
    thread.join(5)
    server.destroy_node()
    client.destroy_node()


def frontier_array():
    msg = FrontierArray()
    msg.header.frame_id = 'map'
    msg.strategy = 'paper'
    msg.candidate_cells = 42
    for i in range(3):
        msg.frontiers.append(Frontier(centroid=Point(x=1.0 + i, y=-2.0), best_cell=Point(x=1.5),
                                      size=7 + i, distance_m=2.5, weight=7 / math.sqrt(2.5),
                                      in_aoi=bool(i % 2), blacklisted=False))
    msg.selected = 1
    msg.goal = Point(x=2.0, y=-2.0)
    msg.compute_time_s = 0.004
    return msg


def publish_and_receive(server, client, msg_type, message):
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    received = []
    client.create_subscription(msg_type, 'roundtrip', received.append, qos)
    pub = server.create_publisher(msg_type, 'roundtrip', qos)
    assert wait_for(lambda: pub.get_subscription_count() > 0, 10), 'no DDS match'
    pub.publish(message)
    assert wait_for(lambda: received, 10), f'{msg_type.__name__} not received'
    return received[0]


@pytest.mark.parametrize('make', [
    frontier_array,
    lambda: ExplorationStatus(state=ExplorationStatus.MOVING, state_name='MOVING',
                              iteration=3, coverage_pct=55.5, aoi_cells=1000,
                              unknown_cells=445, goal=Point(x=3.0, y=1.0), strategy='paper'),
    lambda: BaseStatus(link_up=True, region='EU868', sub_band='g3', duty_cycle_limit=0.125,
                       airtime_used_s=1.25, airtime_left_s=358.75, frames_rejected=4,
                       battery_voltage=float('nan'), path_state=BaseStatus.PATH_FOLLOWING,
                       waypoint_index=5, waypoint_count=40),
], ids=['FrontierArray', 'ExplorationStatus', 'BaseStatus'])
def test_topic_roundtrip(nodes, make):
    server, client = nodes
    sent = make()
    got = publish_and_receive(server, client, type(sent), sent)
    if isinstance(sent, BaseStatus):
        assert math.isnan(got.battery_voltage)
        got.battery_voltage = sent.battery_voltage = 0.0
    assert got == sent


def call(client_node, srv_type, name, request):
    cli = client_node.create_client(srv_type, name)
    assert cli.wait_for_service(timeout_sec=10), f'{name} not available'
    answer = first_answer(cli, request, 20, spin=None)   # the test's handlers are idempotent
    assert answer is not None, f'{name} did not answer'
    return answer


def test_services_roundtrip(nodes):
    server, client = nodes

    def save_map(req, resp):
        resp.success = req.path.endswith('map') and abs(req.occupied_thresh - 0.65) < 1e-6
        resp.yaml_path = req.path + '.yaml'
        return resp

    def select_goal(req, resp):
        resp.success = True
        resp.go_home = len(req.failed_goals) == 2
        resp.goal = req.home if resp.go_home else req.robot
        resp.frontiers = frontier_array()
        return resp

    def plan_path(req, resp):
        resp.success = True
        resp.path.header.frame_id = 'map'
        resp.path.poses = [req.start, req.goal]
        resp.length_m = math.dist((req.start.pose.position.x, req.start.pose.position.y),
                                  (req.goal.pose.position.x, req.goal.pose.position.y))
        return resp

    server.create_service(SaveMap, 'save_map', save_map)
    server.create_service(SelectGoal, 'select_goal', select_goal)
    server.create_service(PlanPath, 'plan_path', plan_path)

    resp = call(client, SaveMap, 'save_map', SaveMap.Request(path='/tmp/x/map'))
    assert resp.success and resp.yaml_path == '/tmp/x/map.yaml'

    req = SelectGoal.Request(robot=Point(x=1.0), home=Point(x=0.0, y=0.0),
                             failed_goals=[Point(x=5.0), Point(y=5.0)], use_aoi=True,
                             aoi_x_max=30.0, aoi_y_min=-0.5, aoi_y_max=2.0)
    resp = call(client, SelectGoal, 'select_goal', req)
    assert resp.go_home and resp.goal == Point() and resp.frontiers == frontier_array()

    start, goal = PoseStamped(), PoseStamped()
    start.header.frame_id = goal.header.frame_id = 'map'
    goal.pose.position.x, goal.pose.position.y = 3.0, 4.0
    resp = call(client, PlanPath, 'plan_path', PlanPath.Request(start=start, goal=goal))
    assert resp.success and len(resp.path.poses) == 2 and abs(resp.length_m - 5.0) < 1e-9


def run_action(client_node, action_type, name, goal):
    feedback = []
    cli = ActionClient(client_node, action_type, name)
    assert cli.wait_for_server(timeout_sec=10), f'{name} action server not found'
    assert action_answers(cli, 10), f'{name} action server does not answer'
    send = cli.send_goal_async(goal, feedback_callback=lambda fb: feedback.append(fb.feedback))
    assert wait_for(send.done, 10)
    handle = send.result()
    assert handle.accepted
    result = handle.get_result_async()
    assert wait_for(result.done, 10)
    return result.result(), feedback


def test_actions_roundtrip(nodes):
    server, client = nodes

    def explore(goal_handle):
        req = goal_handle.request
        for i in range(3):
            goal_handle.publish_feedback(Explore.Feedback(iteration=i, coverage_pct=10.0 * i,
                                                          state=ExplorationStatus.MOVING))
        goal_handle.succeed()
        return Explore.Result(status=ExplorationStatus.DONE, iterations=req.max_iterations,
                              coverage_pct=99.8, message=req.strategy)

    def follow(goal_handle):
        n = len(goal_handle.request.path.poses)
        goal_handle.publish_feedback(FollowPath.Feedback(waypoint_index=n - 1, waypoint_count=n))
        goal_handle.succeed()
        return FollowPath.Result(result_code=FollowPath.Result.SUCCEEDED, path_id=n)

    ActionServer(server, Explore, 'explore', explore)
    ActionServer(server, FollowPath, 'follow_path', follow)

    result, feedback = run_action(client, Explore, 'explore',
                                  Explore.Goal(max_iterations=13, strategy='paper'))
    assert result.status == GoalStatus.STATUS_SUCCEEDED
    assert result.result.iterations == 13 and result.result.message == 'paper'
    assert wait_for(lambda: len(feedback) == 3, 5)
    assert [f.iteration for f in feedback] == [0, 1, 2]

    path = Path()
    path.poses = [PoseStamped() for _ in range(40)]
    result, feedback = run_action(client, FollowPath, 'follow_path', FollowPath.Goal(path=path))
    assert result.result.result_code == FollowPath.Result.SUCCEEDED
    assert result.result.path_id == 40

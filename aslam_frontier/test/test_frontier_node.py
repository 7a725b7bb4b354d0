"""The `frontier` node as a real process over DDS: the select_goal service and /frontiers."""

import array

from geometry_msgs.msg import Point
from nav_msgs.msg import OccupancyGrid
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import Marker, MarkerArray

from aslam_msgs.msg import FrontierArray
from aslam_msgs.srv import SelectGoal
from aslam_testing import first_answer, wait_for
from aslam_testing.param_client import ParameterClient

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RES = 0.1


def two_frontiers():
    g = np.zeros((40, 100), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 1
    for c0, fingers in ((10, 1), (70, 3)):
        g[20:31, c0:c0 + 5 * fingers + 2] = -1
        for f in range(fingers):
            g[20:28, c0 + 1 + 5 * f:c0 + 4 + 5 * f] = 0
    return g


def grid_msg(grid, origin=(-1.0, -2.0)):
    msg = OccupancyGrid()
    msg.header.frame_id = 'map'
    msg.info.resolution = RES
    msg.info.height, msg.info.width = grid.shape
    msg.info.origin.position.x, msg.info.origin.position.y = origin
    msg.info.origin.orientation.w = 1.0
    values = np.where(grid == 0, 0, np.where(grid == 1, 100, -1)).astype(np.int8)
    msg.data = array.array('b', values.tobytes())
    return msg


@pytest.fixture
def processes(launch):
    """Start installed nodes with conftest's `launch` (stopped, logs shown at teardown)."""
    return launch


@pytest.fixture
def client(rclpy_context):
    node = Node('frontier_test', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    node.spin = lambda period: executor.spin_once(timeout_sec=period)
    node.frontiers, node.markers = [], []
    node.create_subscription(FrontierArray, '/frontiers', node.frontiers.append, 10)
    node.create_subscription(MarkerArray, '/frontiers/markers', node.markers.append, 10)
    node.map_pub = node.create_publisher(OccupancyGrid, '/map', LATCHED)
    node.select = node.create_client(SelectGoal, '/frontier/select_goal')
    yield node
    executor.shutdown()
    node.destroy_node()


def call(node, request, timeout=20.0):
    future = node.select.call_async(request)
    assert wait_for(future.done, timeout, spin=node.spin), 'no answer from select_goal'
    return future.result()


def request(robot=(4.0, -0.5), home=(-0.5, -1.5), **fields):
    req = SelectGoal.Request(robot=Point(x=robot[0], y=robot[1]),
                             home=Point(x=home[0], y=home[1]))
    for key, value in fields.items():
        setattr(req, key, value)
    return req


def test_select_goal_service_and_frontiers(processes, client):
    frontier = processes('aslam_frontier', 'frontier', {'blacklist_radius_m': 1.0})
    assert wait_for(client.select.service_is_ready, 30.0, spin=client.spin), frontier.output()
    no_map = first_answer(client.select, request(), 20.0, client.spin)
    assert no_map is not None, 'no answer from select_goal'
    assert not no_map.success and 'no map' in no_map.message

    client.map_pub.publish(grid_msg(two_frontiers()))
    wait_for(lambda: call(client, request()).success, 10.0, period=0.2, spin=client.spin)
    res = call(client, request())
    assert res.success and not res.go_home and res.weight > 0
    assert res.frontiers.candidate_cells == 20 and len(res.frontiers.frontiers) == 7
    chosen = res.frontiers.frontiers[res.frontiers.selected]
    assert (chosen.best_cell.x, chosen.best_cell.y) == pytest.approx((res.goal.x, res.goal.y))
    assert chosen.weight == pytest.approx(res.weight)
    assert wait_for(lambda: client.frontiers and client.markers, 10.0, spin=client.spin)
    assert client.frontiers[-1].strategy == 'paper'
    assert client.markers[-1].markers[0].action == Marker.DELETEALL
    assert {m.ns for m in client.markers[-1].markers[1:]} >= {'candidates', 'clusters', 'goal'}

    failed = call(client, request(failed_goals=[res.goal]))
    assert failed.success and np.hypot(failed.goal.x - res.goal.x,
                                       failed.goal.y - res.goal.y) > 1.0
    cleared = call(client, request(clear_blacklist=True))
    assert (cleared.goal.x, cleared.goal.y) == pytest.approx((res.goal.x, res.goal.y))

    home = call(client, request(use_aoi=True, aoi_x_min=-1.0, aoi_x_max=-0.5,
                                aoi_y_min=-2.0, aoi_y_max=-1.5))
    assert home.success and home.go_home and (home.goal.x, home.goal.y) == (-0.5, -1.5)
    other = call(client, request(strategy='nearest'))
    assert other.success and other.frontiers.strategy == 'nearest'
    bad = call(client, request(strategy='bogus'))
    assert not bad.success and 'bogus' in bad.message
    assert frontier.alive()


def test_bad_parameter_is_a_startup_error(processes):
    frontier = processes('aslam_frontier', 'frontier', {'strategy': 'bogus'})
    assert wait_for(lambda: not frontier.alive(), 30.0)
    assert frontier.proc.returncode != 0 and 'strategy' in frontier.output()


def test_strategy_is_applied_at_runtime_and_bad_sets_are_refused(processes, client):
    frontier = processes('aslam_frontier', 'frontier')
    params = ParameterClient(client, 'frontier', client.spin)
    assert wait_for(client.select.service_is_ready, 30.0, spin=client.spin), frontier.output()
    client.map_pub.publish(grid_msg(two_frontiers()))
    assert wait_for(lambda: call(client, request()).success, 20.0, period=0.2,
                    spin=client.spin), frontier.output()
    assert call(client, request()).frontiers.strategy == 'paper'
    assert params.set_one('strategy', 'nearest').successful
    assert call(client, request()).frontiers.strategy == 'nearest'
    for name, value, reason in (
            ('strategy', 'bogus',
             "'bogus' is not one of paper, nearest, explore_lite, info_gain, aslam"),
            ('k', 3, 'read-only'),
            ('robot_radius_m', 0.3, 'read-only'),
            ('use_sim_time', True, 'only be set at start-up')):
        result = params.set_one(name, value)
        assert not result.successful and reason in result.reason, (name, result.reason)
    assert call(client, request()).frontiers.strategy == 'nearest'
    assert frontier.alive()

"""The `planner` node as a real process over DDS: plan_path service and the latched /plan."""

import array

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Path  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from aslam_msgs.srv import PlanPath  # noqa: E402
from aslam_testing import first_answer, wait_for  # noqa: E402
from aslam_testing.param_client import ParameterClient  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RES = 0.05


def office_msg():
    """Two rooms (6 x 4 m, origin (-1, -2)) joined by a 0.8 m door in the wall at x = 2 m."""
    g = np.zeros((80, 120), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    g[:, 60] = 100
    g[30:46, 60] = 0
    g[60:79, 90:119] = -1
    msg = OccupancyGrid()
    msg.header.frame_id = 'map'
    msg.info.resolution = RES
    msg.info.height, msg.info.width = g.shape
    msg.info.origin.position.x, msg.info.origin.position.y = -1.0, -2.0
    msg.info.origin.orientation.w = 1.0
    msg.data = array.array('b', g.tobytes())
    return msg


def pose(x, y, frame='map'):
    p = PoseStamped()
    p.header.frame_id = frame
    p.pose.position.x, p.pose.position.y = x, y
    p.pose.orientation.w = 1.0
    return p


@pytest.fixture
def processes(launch):
    """Start installed nodes with conftest's `launch` (stopped, logs shown at teardown)."""
    return launch


@pytest.fixture
def client(rclpy_context):
    node = Node('planner_test', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    node.spin = lambda period: executor.spin_once(timeout_sec=period)
    node.plans = []
    node.create_subscription(Path, '/plan', node.plans.append, LATCHED)
    node.map_pub = node.create_publisher(OccupancyGrid, '/map', LATCHED)
    node.pose_pub = node.create_publisher(PoseWithCovarianceStamped, '/slam/pose', 10)
    node.plan_client = node.create_client(PlanPath, '/planner/plan_path')
    yield node
    executor.shutdown()
    node.destroy_node()


def call(node, req, timeout=20.0):
    future = node.plan_client.call_async(req)
    assert wait_for(future.done, timeout, spin=node.spin), 'no answer from plan_path'
    return future.result()


def test_plan_path_service_and_latched_plan(processes, client):
    planner = processes('aslam_planner', 'planner', {'robot_radius_m': 0.25})
    assert wait_for(client.plan_client.service_is_ready, 30.0, spin=client.spin), \
        planner.output()
    req = PlanPath.Request(start=pose(0.0, -1.0), goal=pose(4.0, 0.5))
    no_map = first_answer(client.plan_client, req, 20.0, client.spin)
    assert no_map is not None, 'no answer from plan_path'
    assert 'no map' in no_map.message
    client.map_pub.publish(office_msg())
    assert wait_for(lambda: call(client, req).success, 10.0, period=0.2, spin=client.spin)
    res = call(client, req)
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in res.path.poses])
    assert res.path.header.frame_id == 'map' and len(xy) >= 3
    assert tuple(xy[0]) == (0.0, -1.0) and tuple(xy[-1]) == (4.0, 0.5)
    k = int(np.flatnonzero((xy[:-1, 0] < 2.0) & (xy[1:, 0] >= 2.0))[0])
    crossing_y = np.interp(2.0, xy[k:k + 2, 0], xy[k:k + 2, 1])
    assert -0.5 + 0.25 <= crossing_y <= 0.3 - 0.25 + 1e-6   # through the door, clear of jambs
    assert res.length_m == pytest.approx(np.hypot(*np.diff(xy, axis=0).T).sum())
    assert res.compute_time_s > 0
    assert wait_for(lambda: client.plans, 10.0, spin=client.spin)
    assert len(client.plans[-1].poses) == len(xy)

    wall = call(client, PlanPath.Request(start=pose(0.0, -1.0), goal=pose(2.0 + 0.025, 1.5)))
    assert not wall.success and 'lethal' in wall.message
    near = call(client, PlanPath.Request(start=pose(0.0, -1.0), goal=pose(2.0 + 0.025, 1.5),
                                         goal_tolerance_m=0.5))
    assert near.success
    unknown = PlanPath.Request(start=pose(0.0, -1.0), goal=pose(4.5, 1.5))
    assert not call(client, unknown).success
    unknown.unknown_policy = 'costly'
    assert call(client, unknown).success
    odom = call(client, PlanPath.Request(start=pose(0.0, -1.0, 'odom'), goal=pose(1.0, 0.0)))
    assert not odom.success and 'odom' in odom.message
    # no start frame: the robot pose from /slam/pose
    slam = PoseWithCovarianceStamped()
    slam.header.frame_id = 'map'
    slam.pose.pose.position.x, slam.pose.pose.position.y = 0.5, 1.0
    slam.pose.pose.orientation.w = 1.0
    frameless = PlanPath.Request(start=pose(0.0, -1.0, ''), goal=pose(1.0, 0.0))

    def from_slam_pose():
        client.pose_pub.publish(slam)
        r = call(client, frameless)
        return r.success and r.path.poses[0].pose.position.y == pytest.approx(1.0)
    assert wait_for(from_slam_pose, 10.0, period=0.2, spin=client.spin)
    assert planner.alive()


def test_bad_parameter_is_a_startup_error(processes):
    planner = processes('aslam_planner', 'planner', {'unknown_policy': 'maybe'})
    assert wait_for(lambda: not planner.alive(), 30.0)
    assert planner.proc.returncode != 0 and 'unknown_policy' in planner.output()


def test_robot_radius_is_applied_at_runtime_and_bad_sets_are_refused(processes, client):
    planner = processes('aslam_planner', 'planner')
    params = ParameterClient(client, 'planner', client.spin)
    assert wait_for(client.plan_client.service_is_ready, 30.0, spin=client.spin), \
        planner.output()
    client.map_pub.publish(office_msg())
    through_door = PlanPath.Request(start=pose(0.0, -1.0), goal=pose(4.0, 0.5))
    assert wait_for(lambda: call(client, through_door).success, 20.0, period=0.2,
                    spin=client.spin), planner.output()
    # the door is 0.8 m wide: a lethal radius of 0.45 + 0.04 m closes it for the next plan
    assert params.set_one('robot_radius_m', 0.45).successful
    closed = call(client, through_door)
    assert not closed.success and 'unreachable' in closed.message, closed.message
    assert params.set_one('robot_radius_m', 0.25).successful
    assert call(client, through_door).success
    assert params.set_one('inflation_margin_m', 0.2).successful
    assert not call(client, through_door).success
    assert params.set_one('inflation_margin_m', 0.04).successful
    assert call(client, through_door).success
    for name, value, reason in (('robot_radius_m', -1.0, 'must be >= 0'),
                                ('occupied_thresh', 50, 'read-only'),
                                ('use_sim_time', True, 'only be set at start-up')):
        result = params.set_one(name, value)
        assert not result.successful and reason in result.reason, (name, result.reason)
    assert call(client, through_door).success
    assert planner.alive()

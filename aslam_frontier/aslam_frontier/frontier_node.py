"""Node `frontier`: the paper's goal selection as a service, frontiers published for display.

Subscribes /map (reliable, transient local); serves ~/select_goal (aslam_msgs/SelectGoal);
after each selection publishes /frontiers (aslam_msgs/FrontierArray) and /frontiers/markers
(visualization_msgs/MarkerArray). The selection itself is aslam_frontier.core.goal_selection;
the reachability check uses aslam_planner's PathPlanner in-process with the same robot radius.
"""

import sys

from nav_msgs.msg import OccupancyGrid
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

from aslam_frontier.conversions import grid_from_msg, point, selection_markers, selection_to_msg
from aslam_frontier.core.goal_selection import GoalSelector, SelectionConfig
from aslam_frontier.core.reachability import FreeSpace
from aslam_frontier.core.strategies import STRATEGIES
from aslam_msgs.msg import FrontierArray
from aslam_msgs.srv import SelectGoal
from aslam_planner.core.costmap import CostmapConfig
from aslam_planner.core.path_planner import PathPlanner, PlannerConfig

MAP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

PARAMETERS = {
    'strategy': ('paper', 'default strategy: paper | nearest | explore_lite | info_gain'),
    'k': (7, 'number of k-means++ clusters (fewer candidates: one cluster each)'),
    'seed': (0, 'k-means++ seed'),
    'occupied_thresh': (65, 'OccupancyGrid value from which a cell is occupied'),
    'free_thresh': (25, 'OccupancyGrid value up to which a cell is free'),
    'robot_radius_m': (0.25, "robot radius [m] (keep equal to the planner's)"),
    'inflation_margin_m': (0.04, "clearance margin [m] (keep equal to the planner's)"),
    'snap_goals': (True, 'move goals without room for the robot to its nearest free space'),
    'goals_avoid_unknown': (True, 'snapped goals keep the robot radius + margin from unknown '
                            'cells next to obstacles too (a side not yet mapped)'),
    'snap_max_m': (1.0, 'farthest a goal may move when snapped [m]'),
    'frontier_fallback': (True, 'try straight frontier edges before going home'),
    'hysteresis': (True, 'keep an unreached goal unless a new one beats it by the margin'),
    'hysteresis_margin': (0.25, 'relative score margin a new goal needs to replace one'),
    'hysteresis_radius_m': (0.5, 'candidates this close to the previous goal count as it [m]'),
    'reached_radius_m': (0.5, 'robot this close to the previous goal: it was reached [m]'),
    'flip_guard': (True, 'finish the frontier near the robot before turning back to a region '
                   'left earlier (no shuttling between distant clusters)'),
    'flip_distance_m': (8.0, 'flip-flop guard: goals farther than this mean turning back; '
                        'candidates within it count as local [m]'),
    'flip_radius_m': (3.0, 'flip-flop guard: a goal this close to an earlier goal is in a '
                      'region visited before [m]'),
    'blacklist_radius_m': (1.0, 'candidates this close to a failed goal are skipped [m]'),
    'blacklist_expiry_s': (600.0, 'a failed goal is forgiven after this long [s] (0 = never); '
                           'longer than a trip across the map, or goals ping-pong'),
    'check_reachability': (True, 'plan a path to each goal before returning it'),
    'max_reachability_checks': (5, 'planner checks per selection before giving up'),
    'unknown_policy': ('lethal', 'unknown cells for the reachability check'),
    'potential_scale': (3.0, 'explore_lite: weight of the distance [1/m]'),
    'gain_scale': (1.0, 'explore_lite: weight of the frontier size [1/m]'),
    'info_radius_m': (3.0, 'info_gain: sensor range counted for unknown cells [m]'),
    'info_lambda': (0.2, 'info_gain: path-length decay [1/m]'),
    'map_frame': ('map', 'frame of /map and of every point'),
    'max_marker_points': (2000, 'candidate cells drawn at most in /frontiers/markers'),
}


class FrontierNode(Node):
    """Thin ROS wrapper around GoalSelector."""

    def __init__(self):
        super().__init__('frontier')
        for name, (default, text) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=text))
        self.declare_parameter('default_aoi', Parameter.Type.DOUBLE_ARRAY, ParameterDescriptor(
            description='area of interest [x_min, x_max, y_min, y_max] when a request has none'))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.params = p
        self.default_aoi = self._aoi_parameter()
        if not 0 <= p['free_thresh'] < p['occupied_thresh'] <= 100:
            raise ValueError('invalid free_thresh/occupied_thresh: need '
                             '0 <= free_thresh < occupied_thresh <= 100')
        clearance = p['robot_radius_m'] + p['inflation_margin_m']
        self.config = SelectionConfig(
            strategy=p['strategy'], k=p['k'], seed=p['seed'], snap_goals=p['snap_goals'],
            goal_clearance_m=clearance, goals_avoid_unknown=p['goals_avoid_unknown'],
            snap_max_m=p['snap_max_m'],
            frontier_fallback=p['frontier_fallback'], hysteresis=p['hysteresis'],
            hysteresis_margin=p['hysteresis_margin'],
            hysteresis_radius_m=p['hysteresis_radius_m'],
            reached_radius_m=p['reached_radius_m'], flip_guard=p['flip_guard'],
            flip_distance_m=p['flip_distance_m'], flip_radius_m=p['flip_radius_m'],
            blacklist_radius_m=p['blacklist_radius_m'],
            blacklist_expiry_s=p['blacklist_expiry_s'],
            max_reachability_checks=p['max_reachability_checks'],
            potential_scale=p['potential_scale'], gain_scale=p['gain_scale'],
            info_radius_m=p['info_radius_m'], info_lambda=p['info_lambda']).validate()
        self.selector = GoalSelector(self.config)
        self.planner = PathPlanner(PlannerConfig(CostmapConfig(
            p['robot_radius_m'], p['inflation_margin_m'], p['unknown_policy'])))
        self.grid = None
        self.free_space = None          # FreeSpace of self.grid, built at the first request
        self.bad_maps = 0
        self.create_subscription(OccupancyGrid, 'map', self.on_map, MAP_QOS)
        self.frontiers_pub = self.create_publisher(FrontierArray, 'frontiers', 10)
        self.markers_pub = self.create_publisher(MarkerArray, 'frontiers/markers', 10)
        self.create_service(SelectGoal, '~/select_goal', self.on_select_goal)
        self.get_logger().info(f'frontier ready: strategy {p["strategy"]}, K = {p["k"]}')

    def _aoi_parameter(self):
        try:
            value = self.get_parameter('default_aoi').value
        except ParameterUninitializedException:
            return None
        if value is None or len(value) == 0:
            return None
        if len(value) != 4 or not (value[0] < value[1] and value[2] < value[3]):
            raise ValueError(f'invalid default_aoi: {list(value)} '
                             '(expected [x_min, x_max, y_min, y_max] with min < max)')
        return tuple(float(v) for v in value)

    def on_map(self, msg):
        try:
            grid, geometry = grid_from_msg(msg, self.params['occupied_thresh'],
                                           self.params['free_thresh'])
        except ValueError as exc:
            self.bad_maps += 1
            self.get_logger().warning(f'ignored map #{self.bad_maps}: {exc}')
            return
        self.grid, self.geometry = grid, geometry
        self.free_space = None
        self.planner.set_map(grid, geometry)

    def now_s(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def on_select_goal(self, request, response):
        try:
            return self._select_goal(request, response)
        except Exception as exc:  # noqa: BLE001 (a bad request must not kill the node)
            self.get_logger().error(f'select_goal failed: {exc!r}')
            response.success, response.message = False, f'internal error: {exc!r}'
            return response

    def _select_goal(self, request, response):
        strategy = request.strategy or self.params['strategy']
        if strategy not in STRATEGIES:
            response.success, response.message = False, f'unknown strategy {strategy!r}'
            return response
        if self.grid is None:
            response.success, response.message = False, 'no map received yet'
            return response
        aoi = self.default_aoi
        if request.use_aoi:
            aoi = (request.aoi_x_min, request.aoi_x_max, request.aoi_y_min, request.aoi_y_max)
            if not (aoi[0] <= aoi[1] and aoi[2] <= aoi[3]):
                response.success, response.message = False, f'bad area of interest {aoi}'
                return response
        now = self.now_s()
        if request.clear_blacklist:
            self.selector.clear_blacklist()
        for failed in request.failed_goals:
            self.selector.report_failed((failed.x, failed.y), now)
        robot = (request.robot.x, request.robot.y)
        home = (request.home.x, request.home.y)
        if self.free_space is None:     # once per map: requests on the same map share it
            costmap, _ = self.planner.costmap('lethal')
            self.free_space = FreeSpace.from_costmap(costmap, self.grid,
                                                     self.config.unknown_clearance_m)
        free_space = self.free_space
        reachable = None
        if self.params['check_reachability']:
            def reachable(goal_xy):
                return self.planner.reachable(goal_xy, robot)
        result = self.selector.select(self.grid, self.geometry.resolution,
                                      self.geometry.origin_xy, robot, home, aoi, now, strategy,
                                      free_space=free_space, reachable=reachable)
        stamp = self.get_clock().now().to_msg()
        frame = self.params['map_frame']
        response.success = True
        response.message = result.message
        response.go_home = result.go_home
        response.goal = point(result.goal_xy)
        response.weight = result.weight
        response.frontiers = selection_to_msg(result, frame, stamp)
        self.frontiers_pub.publish(response.frontiers)
        self.markers_pub.publish(selection_markers(
            result, frame, stamp, self.selector.blacklist.points(now),
            self.config.blacklist_radius_m, self.params['max_marker_points']))
        self.get_logger().info(
            f'{strategy}: {result.candidate_count} candidates, '
            + ('home' if result.go_home else f'goal ({result.goal_xy[0]:.2f}, '
               f'{result.goal_xy[1]:.2f}) w={result.weight:.3g}')
            + f' [{result.message}] in {result.compute_time_s * 1e3:.1f} ms')
        return response


def main(args=None):
    rclpy.init(args=args)
    try:
        node = FrontierNode()
    except Exception as exc:  # bad parameters: say which, exit non-zero
        print(f'frontier: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:  # a take racing SIGINT's shutdown (rclpy): a clean stop
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

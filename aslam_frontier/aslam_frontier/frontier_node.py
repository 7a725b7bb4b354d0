"""Node `frontier`: the paper's goal selection as a service, frontiers published for display.

Subscribes /map (reliable, transient local); serves ~/select_goal (aslam_msgs/SelectGoal);
after each selection publishes /frontiers (aslam_msgs/FrontierArray) and /frontiers/markers
(visualization_msgs/MarkerArray). The selection itself is aslam_frontier.core.goal_selection;
the reachability check uses aslam_planner's PathPlanner in-process with the same robot radius.
"""

from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from aslam_common.ros.params import NodeParameters
from aslam_common.ros.qos import MAP_QOS
from aslam_common.ros.runner import main_for
from aslam_frontier.config import FrontierNodeConfig
from aslam_frontier.conversions import grid_from_msg, point, selection_markers, selection_to_msg
from aslam_frontier.core.goal_selection import GoalSelector, SelectionConfig
from aslam_frontier.core.reachability import FreeSpace
from aslam_frontier.core.strategies import STRATEGIES
from aslam_msgs.msg import FrontierArray
from aslam_msgs.srv import SelectGoal
from aslam_planner.core.path_planner import PathPlanner


class FrontierNode(Node):
    """Thin ROS wrapper around GoalSelector."""

    def __init__(self):
        super().__init__('frontier')
        self.params = NodeParameters(self, SelectionConfig, FrontierNodeConfig,
                                     on_change=self._on_params)
        node = self.params[FrontierNodeConfig]
        self.config = node.selection(self.params[SelectionConfig])
        self.selector = GoalSelector(self.config)
        self.planner = PathPlanner(node.planner())
        self.grid = None
        self.free_space = None          # FreeSpace of self.grid, built at the first request
        self.bad_maps = 0
        self.create_subscription(OccupancyGrid, 'map', self.on_map, MAP_QOS)
        self.frontiers_pub = self.create_publisher(FrontierArray, 'frontiers', 10)
        self.markers_pub = self.create_publisher(MarkerArray, 'frontiers/markers', 10)
        self.create_service(SelectGoal, '~/select_goal', self.on_select_goal)
        self.get_logger().info(f'frontier ready: strategy {self.config.strategy}, '
                               f'K = {self.config.k}')

    def _on_params(self, configs, names):
        """Apply a new default strategy to the next selection (the only runtime parameter)."""
        self.config = configs[FrontierNodeConfig].selection(configs[SelectionConfig])
        self.selector.config = self.config

    def on_map(self, msg):
        try:
            node = self.params[FrontierNodeConfig]
            grid, geometry = grid_from_msg(msg, node.occupied_thresh, node.free_thresh)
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
        node = self.params[FrontierNodeConfig]
        strategy = request.strategy or self.config.strategy
        if strategy not in STRATEGIES:
            response.success, response.message = False, f'unknown strategy {strategy!r}'
            return response
        if self.grid is None:
            response.success, response.message = False, 'no map received yet'
            return response
        aoi = node.aoi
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
        if node.check_reachability:
            def reachable(goal_xy):
                return self.planner.reachable(goal_xy, robot)
        result = self.selector.select(self.grid, self.geometry.resolution,
                                      self.geometry.origin_xy, robot, home, aoi, now, strategy,
                                      free_space=free_space, reachable=reachable)
        stamp = self.get_clock().now().to_msg()
        frame = node.map_frame
        response.success = True
        response.message = result.message
        response.go_home = result.go_home
        response.goal = point(result.goal_xy)
        response.weight = result.weight
        response.frontiers = selection_to_msg(result, frame, stamp)
        self.frontiers_pub.publish(response.frontiers)
        self.markers_pub.publish(selection_markers(
            result, frame, stamp, self.selector.blacklist.points(now),
            self.config.blacklist_radius_m, node.max_marker_points))
        self.get_logger().info(
            f'{strategy}: {result.candidate_count} candidates, '
            + ('home' if result.go_home else f'goal ({result.goal_xy[0]:.2f}, '
               f'{result.goal_xy[1]:.2f}) w={result.weight:.3g}')
            + f' [{result.message}] in {result.compute_time_s * 1e3:.1f} ms')
        return response


main = main_for(FrontierNode, 'frontier')

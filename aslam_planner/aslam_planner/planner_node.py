"""Node `planner`: A* paths on the inflated /map as a service; the last path on /plan.

Service ~/plan_path (aslam_msgs/PlanPath); subscribes /map (reliable, transient local), and /tf
and /slam/pose for the robot pose when a request's start has no frame_id; publishes /plan
(nav_msgs/Path, reliable, transient local). All planning is in aslam_planner.core.path_planner.
"""

import math
import sys

from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Path
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from aslam_msgs.srv import PlanPath

try:
    from tf2_msgs.msg import TFMessage
except ImportError:  # no tf2_msgs wheel on pip installs: the pose then comes from slam/pose
    TFMessage = None

from aslam_planner.conversions import grid_from_msg, path_to_msg, yaw_of
from aslam_planner.core.costmap import CostmapConfig
from aslam_planner.core.path_planner import PathPlanner, PlannerConfig

MAP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)

PARAMETERS = {
    'robot_radius_m': (0.25, 'robot radius [m]: cells closer to an obstacle are lethal'),
    'inflation_margin_m': (0.04, 'safety [m] added to robot_radius_m for the lethal radius '
                           '(keep small: the wall cost keeps paths off walls)'),
    'unknown_policy': ('lethal', 'unknown cells: free | lethal | costly'),
    'unknown_cost': (10.0, 'extra cost of an unknown cell under costly (free cell = 1)'),
    'wall_cost_weight': (5.0, 'extra cost next to the lethal radius, decaying to 0 (0 = off)'),
    'wall_cost_distance_m': (0.5, 'distance [m] beyond the lethal radius where wall cost ends'),
    'smoothing': (True, 'shortcut the A* path by line of sight, never closer to walls than '
                  'the A* path'),
    'shortcut_tolerance': (0.02, 'a shortcut may cost this fraction more than the A* path'),
    'waypoint_spacing_m': (0.0, 'max distance [m] between waypoints (0 = corners only)'),
    'start_escape_m': (0.5, 'a start in the inflation moves to a free cell this close [m]'),
    'centre_goals': (True, 'move a goal within its tolerance to the cell with the most room '
                     'from walls (and unknown cells, with goals_avoid_unknown)'),
    'goals_avoid_unknown': (True, 'centre_goals also keeps goals off unknown cells, where walls '
                            'may not be mapped yet (safer; sees less through doors)'),
    'occupied_thresh': (65, 'OccupancyGrid value from which a cell is occupied'),
    'free_thresh': (25, 'OccupancyGrid value up to which a cell is free'),
    'map_frame': ('map', 'frame of /map, paths and poses'),
    'odom_frame': ('odom', 'odometry frame (poses in it are moved to map_frame via /tf)'),
    'base_frame': ('base_link', 'robot frame, for the pose when a start has no frame_id'),
}


def _compose(a, b):
    """Return the 2-D pose a ∘ b, poses as (x, y, yaw)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


class PlannerNode(Node):
    """Thin ROS wrapper around PathPlanner."""

    def __init__(self):
        super().__init__('planner')
        for name, (default, text) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=text))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.params = p
        costmap = CostmapConfig(p['robot_radius_m'], p['inflation_margin_m'],
                                p['unknown_policy'], p['unknown_cost'], p['wall_cost_weight'],
                                p['wall_cost_distance_m'])
        self.planner = PathPlanner(PlannerConfig(costmap, p['smoothing'],
                                                 p['shortcut_tolerance'],
                                                 p['waypoint_spacing_m'], p['start_escape_m'],
                                                 p['centre_goals'],
                                                 p['goals_avoid_unknown']))
        if not 0 <= p['free_thresh'] < p['occupied_thresh'] <= 100:
            raise ValueError('invalid free_thresh/occupied_thresh: need '
                             '0 <= free_thresh < occupied_thresh <= 100')
        self.bad_maps = 0
        self.transforms = {}
        self.slam_pose = None
        self.plan_pub = self.create_publisher(Path, 'plan', MAP_QOS)
        self.create_subscription(OccupancyGrid, 'map', self.on_map, MAP_QOS)
        if TFMessage is not None:
            self.create_subscription(TFMessage, 'tf', self.on_tf, TF_QOS)
        self.create_subscription(PoseWithCovarianceStamped, 'slam/pose', self.on_slam_pose, 10)
        self.create_service(PlanPath, '~/plan_path', self.on_plan_path)
        self.get_logger().info(f'planner ready: radius {p["robot_radius_m"]} m + margin '
                               f'{p["inflation_margin_m"]} m, unknown {p["unknown_policy"]}')

    def on_map(self, msg):
        try:
            grid, geometry = grid_from_msg(msg, self.params['occupied_thresh'],
                                           self.params['free_thresh'])
        except ValueError as exc:
            self.bad_maps += 1
            self.get_logger().warning(f'ignored map #{self.bad_maps}: {exc}')
            return
        self.planner.set_map(grid, geometry)

    def on_tf(self, msg):
        for t in msg.transforms:
            tr = t.transform
            self.transforms[(t.header.frame_id, t.child_frame_id)] = (
                tr.translation.x, tr.translation.y, yaw_of(tr.rotation))

    def on_slam_pose(self, msg):
        pose = msg.pose.pose
        self.slam_pose = (pose.position.x, pose.position.y, yaw_of(pose.orientation))

    def _to_map(self, pose_stamped, what):
        """Return (x, y, yaw) in the map frame, or raise ValueError saying why not."""
        p = self.params
        frame = pose_stamped.header.frame_id.lstrip('/')
        pose = (pose_stamped.pose.position.x, pose_stamped.pose.position.y,
                yaw_of(pose_stamped.pose.orientation))
        map_odom = self.transforms.get((p['map_frame'], p['odom_frame']))
        if frame == '' and what == 'start':
            odom_base = self.transforms.get((p['odom_frame'], p['base_frame']))
            if map_odom is not None and odom_base is not None:
                return _compose(map_odom, odom_base)
            return self.slam_pose if self.slam_pose is not None else pose
        if frame in ('', p['map_frame']):
            return pose
        if frame == p['odom_frame']:
            if map_odom is None:
                raise ValueError(f'{what} is in {frame} but no {p["map_frame"]}->{frame} on /tf')
            return _compose(map_odom, pose)
        raise ValueError(f'{what} frame {frame!r} is neither {p["map_frame"]} nor '
                         f'{p["odom_frame"]}')

    def on_plan_path(self, request, response):
        try:
            return self._plan_path(request, response)
        except Exception as exc:  # noqa: BLE001 (a bad request must not kill the node)
            self.get_logger().error(f'plan_path failed: {exc!r}')
            response.success, response.message = False, f'internal error: {exc!r}'
            return response

    def _plan_path(self, request, response):
        try:
            start = self._to_map(request.start, 'start')
            goal = self._to_map(request.goal, 'goal')
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            return response
        result = self.planner.plan(start[:2], goal[:2], request.goal_tolerance_m,
                                   request.unknown_policy or None, request.escape)
        response.success, response.message = result.success, result.message
        response.compute_time_s = result.compute_time_s
        if result.success:
            final_yaw = goal[2] if request.goal.pose.orientation.w or \
                request.goal.pose.orientation.z else None
            response.path = path_to_msg(result.xy, self.params['map_frame'],
                                        self.get_clock().now().to_msg(), final_yaw)
            response.length_m = result.length_m
            self.plan_pub.publish(response.path)
        else:
            self.get_logger().info(f'no path: {result.message}')
        return response


def main(args=None):
    rclpy.init(args=args)
    try:
        node = PlannerNode()
    except Exception as exc:  # bad parameters: say which, exit non-zero
        print(f'planner: {exc}', file=sys.stderr)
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

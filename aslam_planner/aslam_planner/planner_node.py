"""Node `planner`: A* paths on the inflated /map as a service; the last path on /plan.

Service ~/plan_path (aslam_msgs/PlanPath); subscribes /map (reliable, transient local), and /tf
and /slam/pose for the robot pose when a request's start has no frame_id; publishes /plan
(nav_msgs/Path, reliable, transient local). All planning is in aslam_planner.core.path_planner.
"""

import math

from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Path
from rclpy.node import Node

from aslam_common.ros.params import NodeParameters
from aslam_common.ros.qos import MAP_QOS, TF_QOS
from aslam_common.ros.runner import main_for
from aslam_msgs.srv import PlanPath

try:
    from tf2_msgs.msg import TFMessage
except ImportError:  # no tf2_msgs wheel on pip installs: the pose then comes from slam/pose
    TFMessage = None

from aslam_common.ros.conversions import grid_from_msg, path_to_msg, yaw_of
from aslam_planner.config import PlannerNodeConfig
from aslam_planner.core.path_planner import PathPlanner, PlannerConfig


def _compose(a, b):
    """Return the 2-D pose a ∘ b, poses as (x, y, yaw)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


class PlannerNode(Node):
    """Thin ROS wrapper around PathPlanner."""

    def __init__(self):
        super().__init__('planner')
        self.params = NodeParameters(self, PlannerConfig, PlannerNodeConfig,
                                     on_change=self._on_params)
        self.planner = PathPlanner(self.params[PlannerConfig])
        self.bad_maps = 0
        self.transforms = {}
        self.slam_pose = None
        self.plan_pub = self.create_publisher(Path, 'plan', MAP_QOS)
        self.create_subscription(OccupancyGrid, 'map', self.on_map, MAP_QOS)
        if TFMessage is not None:
            self.create_subscription(TFMessage, 'tf', self.on_tf, TF_QOS)
        self.create_subscription(PoseWithCovarianceStamped, 'slam/pose', self.on_slam_pose, 10)
        self.create_service(PlanPath, '~/plan_path', self.on_plan_path)
        costmap = self.params[PlannerConfig].costmap
        self.get_logger().info(f'planner ready: radius {costmap.robot_radius_m} m + margin '
                               f'{costmap.inflation_margin_m} m, unknown '
                               f'{costmap.unknown_policy}')

    def _on_params(self, configs, names):
        """Apply robot_radius_m / inflation_margin_m: the next plan builds a new costmap."""
        self.planner.configure(configs[PlannerConfig])

    def on_map(self, msg):
        try:
            node = self.params[PlannerNodeConfig]
            grid, geometry = grid_from_msg(msg, node.occupied_thresh, node.free_thresh)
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
        p = self.params[PlannerNodeConfig]
        frame = pose_stamped.header.frame_id.lstrip('/')
        pose = (pose_stamped.pose.position.x, pose_stamped.pose.position.y,
                yaw_of(pose_stamped.pose.orientation))
        map_odom = self.transforms.get((p.map_frame, p.odom_frame))
        if frame == '' and what == 'start':
            odom_base = self.transforms.get((p.odom_frame, p.base_frame))
            if map_odom is not None and odom_base is not None:
                return _compose(map_odom, odom_base)
            return self.slam_pose if self.slam_pose is not None else pose
        if frame in ('', p.map_frame):
            return pose
        if frame == p.odom_frame:
            if map_odom is None:
                raise ValueError(f'{what} is in {frame} but no {p.map_frame}->{frame} on /tf')
            return _compose(map_odom, pose)
        raise ValueError(f'{what} frame {frame!r} is neither {p.map_frame} nor '
                         f'{p.odom_frame}')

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
            response.path = path_to_msg(result.xy, self.params[PlannerNodeConfig].map_frame,
                                        self.get_clock().now().to_msg(), final_yaw)
            response.length_m = result.length_m
            self.plan_pub.publish(response.path)
        else:
            self.get_logger().info(f'no path: {result.message}')
        return response


main = main_for(PlannerNode, 'planner')

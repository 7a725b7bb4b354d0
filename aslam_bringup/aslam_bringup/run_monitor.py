"""The demo's own node: sends the Explore goal and records what the run report needs.

It subscribes to the ground truth, SLAM's pose, the exploration status, the frontier
selections (for the goal weights), the simulator's collision counter and /clock. Everything
lands in plain Python lists; the demo turns them into files when the run is over.
"""

import math
import time

from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
from rclpy.action import ActionClient
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import UInt32

from aslam_bringup.run_record import RunRecord
from aslam_common.ros.conversions import stamp_s, yaw_of
from aslam_common.ros.qos import LATCHED_QOS
from aslam_msgs.action import Explore, FollowPath
from aslam_msgs.msg import ExplorationStatus, FrontierArray


class RunMonitor(Node, RunRecord):
    """Action client for /explore; records what the report needs (run_record.RunRecord)."""

    def __init__(self, context=None):
        super().__init__('aslam_demo', context=context)
        RunRecord.__init__(self)
        self.map_msg = None         # the latest /map, decoded only when coverage is sampled
        self._sampled_map = None
        self.sim_time = None
        self.status = None
        self.status_wall = -math.inf       # time.monotonic() the last status came
        self.pauses = []                   # [sim t from, to, first, last message]
        self.feedback = None
        self.explore = ActionClient(self, Explore, 'explore')
        self.follow = ActionClient(self, FollowPath, 'follow_path')    # to stop the base
        self.create_subscription(Odometry, 'sim/ground_truth', self.on_ground_truth, 50)
        self.create_subscription(PoseWithCovarianceStamped, 'slam/pose', self.on_slam_pose, 50)
        self.create_subscription(ExplorationStatus, 'exploration/status', self.on_status, 10)
        self.create_subscription(FrontierArray, 'frontiers', self.on_frontiers, 10)
        self.create_subscription(UInt32, 'sim/collisions', self.on_collisions, LATCHED_QOS)
        self.create_subscription(Clock, '/clock', self.on_clock, 10)
        self.create_subscription(OccupancyGrid, 'map', self.on_map, LATCHED_QOS)

    def on_map(self, msg):
        self.map_msg = msg          # decoded only when coverage is sampled (or saved at the end)

    def cancel_all_follow_goals(self):
        """Ask the base driver to cancel every FollowPath goal (the base stops); no wait.

        A cancel request with the zero goal id and zero stamp cancels all goals (action
        design), so this works when the explorer that sent them is gone.
        """
        from rclpy.action.client import ClientGoalHandle
        from unique_identifier_msgs.msg import UUID
        if not self.follow.server_is_ready():
            return None
        accepted = FollowPath.Impl.SendGoalService.Response(accepted=True)
        return ClientGoalHandle(self.follow, UUID(uuid=[0] * 16), accepted).cancel_goal_async()

    def robot_stopped(self, window_s=1.0, stopped_mps=0.02):
        """Return True when the true robot moved less than stopped_mps over the last window_s."""
        gt = self.ground_truth
        if len(gt) < 2 or gt[-1][0] - gt[0][0] < window_s:
            return False
        t1, x1, y1, _ = gt[-1]
        i = len(gt) - 1
        while i > 0 and t1 - gt[i][0] < window_s:
            i -= 1
        t0, x0, y0, _ = gt[i]
        return t1 > t0 and math.hypot(x1 - x0, y1 - y0) / (t1 - t0) < stopped_mps

    def sample_coverage(self, world, aoi, start_xy, robot_radius_m, only_new=False):
        """Append the latest map's coverage against ground truth to the timeline.

        A row pairs the coverage with the true path at the map's stamp (the last scan it
        holds), so "path to 95 %" is the path at the scan that crossed it, not the path
        when the demo got round to sampling. only_new skips a map already sampled.
        robot_radius_m is unused: reachable free space is not inflated (aslam_sim.metrics).
        """
        from aslam_sim import metrics
        del robot_radius_m
        msg = self.map_msg
        if msg is None or self.sim_time is None or (only_new and msg is self._sampled_map):
            return None
        self._sampled_map = msg
        info = msg.info
        data = np.asarray(msg.data, dtype=np.int8)
        cov = metrics.coverage(world, data, info.width, info.height, info.resolution,
                               (info.origin.position.x, info.origin.position.y), aoi=aoi,
                               start_xy=start_xy)
        self.add_coverage(cov, stamp_s(msg.header.stamp))
        return cov

    def on_clock(self, msg):
        self.sim_time = stamp_s(msg.clock)

    def on_ground_truth(self, msg):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.add_truth(stamp_s(msg.header.stamp), p.x, p.y, yaw_of(q))

    def on_slam_pose(self, msg):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.add_slam_pose(stamp_s(msg.header.stamp), p.x, p.y, yaw_of(q))

    def on_collisions(self, msg):
        self.collisions = int(msg.data)

    def on_frontiers(self, msg):
        if not msg.go_home and msg.selected >= 0:
            self.add_selection(msg.goal.x, msg.goal.y, msg.frontiers[msg.selected].weight)

    def on_status(self, msg):
        self.status = msg
        self.status_wall = time.monotonic()
        t = stamp_s(msg.header.stamp)
        if msg.state == ExplorationStatus.PAUSED and msg.iteration > 0:   # not the start-up
            if self.pauses and self.pauses[-1][1] is None:
                self.pauses[-1][3] = msg.message          # the ages grow: keep the latest too
            else:
                self.pauses.append([t, None, msg.message, msg.message])
        elif self.pauses and self.pauses[-1][1] is None:
            self.pauses[-1][1] = t
        self.add_status(t, msg.coverage_pct, msg.iteration, (msg.goal.x, msg.goal.y),
                        moving=msg.state == ExplorationStatus.MOVING,
                        returning_home=msg.state == ExplorationStatus.RETURNING_HOME)

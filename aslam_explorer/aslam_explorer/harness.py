"""A scripted stand-in for the explorer node: runs the core against policies in plain time.

The harness plays the part of the world around the state machine: sensors tick, the base
drives the robot along a straight line to the dispatched goal, and the frontier and planner
answer through policy callables a test replaces to inject faults. Plain Python, no ROS: the
explorer tests (``from aslam_explorer.harness import Harness``) and anyone trying a change to
the state machine drive it in simulated time. It lives here, not in aslam_testing, because
aslam_testing depending on aslam_explorer would close a dependency cycle (aslam_explorer,
aslam_planner and aslam_common test-depend on aslam_testing), which colcon refuses.
"""

import math

from aslam_explorer.core.explorer import Explorer
from aslam_explorer.core.types import (
    CancelFollow,
    ExplorerConfig,
    Finished,
    FollowCode,
    FollowPath,
    GoalDispatched,
    PlanPath,
    SaveMap,
    SelectGoal,
)


class Harness:
    """Drive an Explorer with simulated sensors, services and a base; record every command."""

    def __init__(self, goals=((2.0, 0.0), (2.0, 2.0)), config=None, start_xy=(0.0, 0.0),
                 speed_mps=0.5, dt=0.1, **config_overrides):
        base = config or ExplorerConfig(map_settle_s=0.0, map_wait_s=0.5)
        if config_overrides:
            base = ExplorerConfig(**{**base.__dict__, **config_overrides})
        self.ex = Explorer(base)
        self.t = 0.0
        self.dt = dt
        self.robot = list(start_xy)
        self.odom = list(start_xy)
        self.speed = speed_mps
        self.goals = list(goals)
        self.sensors = {'scan': True, 'odom': True, 'map': True, 'pose': True,
                        'map_to_odom': True, 'base': True}   # False: that input is silent
        self.slam = None               # (state, reason) fed as /slam/status; None: never
        self.yaw = 0.0                 # the robot's heading as the pose says (never changes)
        self.base = 'follow'           # follow | blocked | stuck | slow | silent
        self.follow = None             # (request_id, goal_xy) being driven
        self.selects, self.plans, self.follows, self.cancels = [], [], [], 0
        self.dispatched, self.saves, self.finished = [], [], []
        self.select_policy = self.next_goal
        self.plan_policy = lambda cmd: (True, math.dist(cmd.start_xy, cmd.goal_xy), '')
        self.save_policy = lambda cmd: (True, cmd.path + '.yaml', '')
        self.answers = []              # answers delivered at the next step, like async calls

    # default frontier: hand out self.goals in order, then go home
    def next_goal(self, cmd):
        if self.goals:
            return True, False, self.goals.pop(0), 1.0, ''
        return True, True, cmd.home_xy, 0.0, 'no frontier left'

    def start(self, **kwargs):
        self.execute(self.ex.start(self.t, **kwargs))

    def execute(self, cmds):
        for cmd in cmds:
            if isinstance(cmd, SelectGoal):
                self.selects.append(cmd)
                answer = self.select_policy(cmd)
                if answer is not None:
                    self.answers.append(lambda c=cmd, a=answer: self.ex.on_goal_selected(
                        self.t, c.request_id, *a))
            elif isinstance(cmd, PlanPath):
                self.plans.append(cmd)
                answer = self.plan_policy(cmd)
                if answer is not None:
                    ok, length, msg = answer
                    self.answers.append(lambda c=cmd, ok=ok, n=length, m=msg: (
                        self.ex.on_path_planned(self.t, c.request_id, ok, ('path', c.goal_xy),
                                                n, m)))
            elif isinstance(cmd, FollowPath):
                self.follows.append(cmd)
                goal = cmd.goal_xy
                if cmd.max_length_m > 0:        # the node sends only the first piece
                    d = math.dist(self.robot, goal)
                    if d > cmd.max_length_m:
                        f = cmd.max_length_m / d
                        goal = (self.robot[0] + f * (goal[0] - self.robot[0]),
                                self.robot[1] + f * (goal[1] - self.robot[1]))
                self.follow = (cmd.request_id, goal)
            elif isinstance(cmd, CancelFollow):
                self.cancels += 1
                self.follow = None
            elif isinstance(cmd, SaveMap):
                self.saves.append(cmd)
                answer = self.save_policy(cmd)
                if answer is not None:
                    self.answers.append(lambda c=cmd, a=answer: self.ex.on_map_saved(
                        self.t, c.request_id, *a))
            elif isinstance(cmd, GoalDispatched):
                self.dispatched.append(cmd)
            elif isinstance(cmd, Finished):
                self.finished.append(cmd)
            else:
                raise AssertionError(f'unknown command {cmd!r}')

    def step(self):
        self.t = round(self.t + self.dt, 9)
        answers, self.answers = self.answers, []
        for answer in answers:
            self.execute(answer())
        self._drive()
        if self.sensors['scan']:
            self.ex.on_scan(self.t)
        if self.sensors['map']:
            self.ex.on_map(self.t)
        if self.sensors['odom']:
            self.ex.on_odom(self.t, self.odom)
        if self.sensors['pose']:
            self.ex.on_pose(self.t, self.robot, self.yaw)
        if self.sensors['map_to_odom']:
            self.ex.on_map_to_odom(self.t)
        if self.sensors['base']:
            self.ex.on_base_status(self.t)
        if self.slam is not None:
            self.ex.on_slam_status(self.t, *self.slam)
        self.execute(self.ex.tick(self.t))

    def _drive(self):
        if self.follow is None or self.base in ('stuck', 'silent'):
            return
        rid, goal = self.follow
        if self.base == 'blocked':
            self.follow = None
            self.execute(self.ex.on_follow_result(self.t, rid, FollowCode.BLOCKED, 'obstacle'))
            return
        speed = self.speed * (0.05 if self.base == 'slow' else 1.0)
        dx, dy = goal[0] - self.robot[0], goal[1] - self.robot[1]
        d = math.hypot(dx, dy)
        step = min(d, speed * self.dt)
        if d > 0:
            for xy in (self.robot, self.odom):
                xy[0] += step * dx / d
                xy[1] += step * dy / d
        if d - step <= 1e-9:
            self.follow = None
            self.execute(self.ex.on_follow_result(self.t, rid, FollowCode.SUCCEEDED, ''))

    def run(self, max_t=600.0, until=None):
        """Step until Finished (or until(harness) is true); return the Finished command."""
        while self.t < max_t:
            self.step()
            if self.finished or (until is not None and until(self)):
                break
        return self.finished[-1] if self.finished else None


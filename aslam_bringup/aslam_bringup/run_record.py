"""What a run report needs, recorded as the run goes: plain Python, no ROS.

The demo's RunMonitor node feeds it from its subscriptions and explore_batch's Recorder from
the lockstep loop, so both write run.json from one set of rules: the true path travelled, the
goals dispatched (and whether the true robot reached them), the frontier weights, the
explorer's coverage every second and the coverage against ground truth of each map.
"""

import bisect
import math


class RunRecord:
    """Trajectories (t, x, y, yaw), status timeline, goals and coverage samples of one run."""

    def __init__(self):
        self.ground_truth, self.trajectory = [], []
        self.coverage_timeline = []                      # (sim t, explorer coverage %)
        self.truth_coverage_timeline = []                # aslam_sim.metrics.timeline_row
        self.dispatches = []                             # (sim t, iteration, x, y)
        self.selections = []                             # (x, y, weight) of chosen goals
        self.collisions = 0
        self.path_m = 0.0                                # true distance travelled so far
        self.path_log = ([], [])                         # (ground-truth stamps, path m then)
        self.exploration_path_m = None                   # true path until the return home

    def add_truth(self, t, x, y, yaw):
        """Record a ground-truth pose and the true path length up to it."""
        if self.ground_truth:
            _, x0, y0, _ = self.ground_truth[-1]
            self.path_m += math.hypot(x - x0, y - y0)
        self.ground_truth.append((t, float(x), float(y), float(yaw)))
        if not self.path_log[0] or t > self.path_log[0][-1]:
            self.path_log[0].append(t)
            self.path_log[1].append(self.path_m)

    def add_slam_pose(self, t, x, y, yaw):
        self.trajectory.append((t, float(x), float(y), float(yaw)))

    def add_selection(self, x, y, weight):
        """Record the weight the frontier selection gave the goal at (x, y)."""
        self.selections.append((float(x), float(y), float(weight)))

    def add_status(self, t, coverage_pct, iteration, goal_xy, moving, returning_home):
        """Record one exploration status: coverage each second, dispatches, the path home."""
        if not self.coverage_timeline or t - self.coverage_timeline[-1][0] >= 1.0:
            self.coverage_timeline.append((t, float(coverage_pct)))
        if returning_home and self.exploration_path_m is None:
            self.exploration_path_m = round(self.path_m, 3)
        if moving and (not self.dispatches or self.dispatches[-1][1] != iteration):
            self.dispatches.append((t, int(iteration), float(goal_xy[0]), float(goal_xy[1])))

    def add_coverage(self, cov, stamp_s):
        """Append a map's coverage (aslam_sim.metrics.Coverage) with the true path then.

        The row pairs the coverage with the true path at the map's stamp (the last scan it
        holds), so "path to 95 %" is the path at the scan that crossed it.
        """
        from aslam_sim import metrics
        self.truth_coverage_timeline.append(metrics.timeline_row(cov, stamp_s,
                                                                 self.path_at(stamp_s)))

    def path_at(self, t):
        """Return the true path [m] travelled by time t (interpolated in the ground truth)."""
        stamps, path = self.path_log
        i = bisect.bisect_right(stamps, t)
        if i == 0:
            return path[0] if path else self.path_m
        if i == len(stamps):
            return path[-1]
        f = (t - stamps[i - 1]) / (stamps[i] - stamps[i - 1])
        return path[i - 1] + f * (path[i] - path[i - 1])

    def weight_of(self, x, y):
        """Return the weight the frontier selection gave the goal at (x, y), None if unseen."""
        for gx, gy, w in reversed(self.selections):
            if math.hypot(gx - x, gy - y) < 1e-3:
                return w
        return None

    def goals(self, reach_tolerance_m):
        """Return [{iteration, x, y, weight, reached}]; reached = the true pose got there."""
        out = []
        for k, (t0, iteration, x, y) in enumerate(self.dispatches):
            t1 = self.dispatches[k + 1][0] if k + 1 < len(self.dispatches) else math.inf
            near = [math.hypot(gx - x, gy - y) for t, gx, gy, _ in self.ground_truth
                    if t0 <= t <= t1]
            out.append({'iteration': iteration, 'x': round(x, 3), 'y': round(y, 3),
                        'weight': self.weight_of(x, y),
                        'reached': bool(near) and min(near) <= reach_tolerance_m})
        return out

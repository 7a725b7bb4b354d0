"""Small watchers the exploration loop consults: sensor silence and progress toward a goal."""

import math

SENSOR_NAMES = {'scan': 'LiDAR (/scan)', 'odom': 'odometry (/odom)', 'map': 'map (/map)',
                'pose': 'SLAM pose (/slam/pose or /tf map→odom)',
                'map_to_odom': 'SLAM correction (/tf map→odom)',
                'base': 'base status (/base/status)'}
# Inputs a caller may never feed (a lockstep runner, a stack without /tf): watched only once
# seen, and never waited for at the start.
OPTIONAL_INPUTS = frozenset({'map_to_odom', 'base'})


class SensorWatchdog:
    """Remember when each input was last seen; say which are missing or silent.

    Every input in ``silence_s`` is watched; an optional one (``OPTIONAL_INPUTS``) only after
    it was seen once, so a caller that never feeds it is not paused for it.
    """

    def __init__(self, silence_s):
        self.silence_s = dict(silence_s)      # name -> allowed silence [s]; others: presence only
        self.seen = dict.fromkeys(SENSOR_NAMES)

    def mark(self, name, now):
        self.seen[name] = now

    def missing(self):
        """Return the required inputs never seen so far."""
        return [name for name, t in self.seen.items()
                if t is None and name not in OPTIONAL_INPUTS]

    def age(self, name, now):
        """Return the seconds since name was last seen (inf if never)."""
        t = self.seen[name]
        return math.inf if t is None else now - t

    def silent(self, now, skip=()):
        """Return the inputs silent for longer than allowed (but those in skip)."""
        return [name for name, limit in self.silence_s.items()
                if name not in skip
                and not (name in OPTIONAL_INPUTS and self.seen[name] is None)
                and self.age(name, now) > limit]

    def describe(self, names, now):
        """Return e.g. 'LiDAR (/scan) silent for 4.2 s' for each of names."""
        return ', '.join(f'{SENSOR_NAMES[n]} silent for {self.age(n, now):.1f} s'
                         for n in names)


class GoalMonitor:
    """Watch the robot approach one goal: arrived, stuck (no progress) or out of time.

    Progress is a new closest approach to the goal or an advance along the followed path.
    """

    def __init__(self, now, robot_xy, goal_xy, path_length_m, config):
        self.goal_xy = goal_xy
        self.config = config
        self.best_dist_m = math.dist(robot_xy, goal_xy)
        self.last_progress = now
        self.following = False
        self._along_key, self._best_along_m = None, 0.0
        expected_s = (config.arrival_timeout_factor * max(path_length_m, self.best_dist_m)
                      / config.nominal_speed_mps)
        self.deadline = now + min(max(expected_s, config.arrival_timeout_min_s),
                                  config.arrival_timeout_max_s)

    def started_following(self, now):
        """Restart the progress clock once the path is delivered and the base moves."""
        if not self.following:
            self.following = True
            self.last_progress = now

    def held(self, held_s):
        """Note held_s stopped for an obstruction (a person in the way): not stuck, not late.

        The progress clock and the arrival deadline move on by held_s: waiting for someone
        to step aside is no sign of a robot that cannot reach its goal.
        """
        self.last_progress += max(held_s, 0.0)
        self.deadline += max(held_s, 0.0)

    def advanced(self, now, key, along_m):
        """Count an advance along the followed path (key: its request id) as progress.

        A path around shelves or through a door behind the robot leads away from the goal
        for a while; the robot advancing along it is not stuck. A new path (key) starts over.
        """
        if key != self._along_key:
            self._along_key, self._best_along_m = key, along_m
        elif along_m > self._best_along_m + self.config.progress_min_m:
            self._best_along_m = along_m
            self.last_progress = now

    def update(self, now, robot_xy):
        """Return ('arrived' | 'stuck' | 'timeout' | None, distance left [m])."""
        d = math.dist(robot_xy, self.goal_xy)
        if d <= self.config.arrival_tolerance_m:
            return 'arrived', d
        if d < self.best_dist_m - self.config.progress_min_m:
            self.best_dist_m = d
            self.last_progress = now
        if now - self.last_progress > self.config.progress_timeout_s:
            return 'stuck', d
        if now > self.deadline:
            return 'timeout', d
        return None, d

"""The simulation loop: robot physics at a fixed sim dt, paced against the wall clock by speed.

Device emulators are plug-ins running their own threads: ``add_plugin(p)`` calls
``p.start(sim)``; ``close()`` calls ``p.stop()`` in reverse order. A plug-in reads the world
through the thread-safe methods here (``scan_from_robot``, ``true_pose``, ``wheel_angles_rad``,
``set_body_velocity``) and paces itself with ``sim.clock.wait_until`` / ``sim.clock.sleep``.
"""

import math
import threading
import time

import numpy as np

from .clock import SimClock
from .raycast import Scanner
from .robot import RobotBody

PHYSICS_DT_S = 0.01
# sleeping for less than this is not worth a context switch; the next step makes up for it
_MIN_SLEEP_S = 0.002


class Simulation:
    """World + robot + scanner + clock, stepped by run() (or step() in tests)."""

    def __init__(self, world, robot=None, scanner=None, clock=None, dt_s=PHYSICS_DT_S,
                 laser_mount=(0.0, 0.0, 0.0), max_lag_s=1.0, people=None):
        if not dt_s > 0:
            raise ValueError(f'dt_s must be > 0, got {dt_s}')
        self.world = world
        self.robot = robot if robot is not None else RobotBody(world)
        self.scanner = scanner if scanner is not None else Scanner(world)
        self.clock = clock if clock is not None else SimClock()
        self.dt_s = float(dt_s)
        self.people = people     # aslam_sim.people.People or None: stepped with the robot
        self.laser_mount = tuple(float(v) for v in laser_mount)
        self.max_lag_s = float(max_lag_s)
        self.lag_resets = 0          # times the loop fell > max_lag_s behind and gave up on it
        self.steps = 0
        self.lock = threading.RLock()
        self._scan_lock = threading.Lock()
        self.plugins = []
        self._closed = False

    # ---- thread-safe views for plug-ins and the node -------------------------------------

    @property
    def true_pose(self):
        with self.lock:
            return self.robot.true_pose

    @property
    def wheel_angles_rad(self):
        with self.lock:
            return self.robot.wheel_angles_rad.copy()

    def encoder_reading(self):
        """Return (wheel angles [rad], sim time [s]) of one physics state, read together.

        The firmware's odometry divides the angle change by the time between two readings;
        reading the clock first and the encoders later lets physics steps fall in between
        on a loaded machine (a drive at about 0.3 m/s reported 1.26 m/s).
        """
        with self.lock:
            return self.robot.wheel_angles_rad.copy(), self.clock.now()

    @property
    def collisions(self):
        with self.lock:
            return self.robot.collisions

    def people_discs(self):
        """Return the walking people as an (N, 3) array x, y, radius (empty without people)."""
        with self.lock:
            return self.people.discs() if self.people is not None else np.zeros((0, 3))

    def set_body_velocity(self, vx, vy, wz):
        """Command the body twist (body frame, m/s and rad/s; clipped to the robot's limits)."""
        with self.lock:
            self.robot.set_body_velocity(vx, vy, wz)

    def state(self):
        """Return a consistent snapshot dict of time, pose, twist, wheels and collisions."""
        with self.lock:
            r = self.robot
            return {'time_s': self.clock.now(), 'true_pose': r.true_pose,
                    'body_velocity': r.body_velocity,
                    'wheel_angles_rad': r.wheel_angles_rad.copy(),
                    'odom_pose': r.odom_pose, 'collisions': r.collisions,
                    'stopped_by_collision': r.stopped_by_collision,
                    'distance_travelled_m': r.distance_travelled_m,
                    'people_collisions': r.people_collisions,
                    'people_contacts': r.people_contacts}

    def laser_pose(self):
        """Return the laser's world pose from the true robot pose and laser_mount (x, y, yaw)."""
        x, y, th = self.true_pose
        mx, my, myaw = self.laser_mount
        c, s = math.cos(th), math.sin(th)
        return (x + c * mx - s * my, y + s * mx + c * my, th + myaw)

    def scan_from_robot(self, angles_rad=None):
        """Return ranges (m, inf = no return) seen now from the true laser pose, people too."""
        x, y, yaw = self.laser_pose()
        discs = self.people_discs() if self.people is not None else None
        with self._scan_lock:   # the scanner's random generator is not thread-safe
            return self.scanner.scan(x, y, yaw, angles_rad, discs=discs)

    # ---- stepping -------------------------------------------------------------------------

    def step(self):
        """Advance physics and sim time by one dt."""
        with self.lock:         # the clock moves with the state: snapshots see both at once
            if self.people is not None:
                x, y, _ = self.robot.true_pose
                self.people.step(self.dt_s, robot_disc=(x, y, self.robot.radius_m))
                self.robot.step(self.dt_s, self.people.discs())
            else:
                self.robot.step(self.dt_s)
            self.steps += 1
            self.clock.advance(self.dt_s)

    def run_unpaced(self, duration_s):
        """Step as fast as possible for duration_s of sim time (tests, batch runs)."""
        for _ in range(int(round(duration_s / self.dt_s))):
            self.step()

    def run(self, stop_event, until_s=None):
        """Step until stop_event is set (or sim time reaches until_s), paced by clock.speed.

        Sleeps dt/speed of wall time per step on average; when late it steps without
        sleeping to catch up, and if it falls more than max_lag_s behind it re-anchors
        (the backlog is dropped and lag_resets counts it).
        """
        wall0, sim0, speed = time.monotonic(), self.clock.now(), self.clock.speed
        while not stop_event.is_set():
            if until_s is not None and self.clock.now() >= until_s - 1e-9:
                break
            if self.clock.speed != speed:
                wall0, sim0, speed = time.monotonic(), self.clock.now(), self.clock.speed
            self.step()
            delay = wall0 + (self.clock.now() - sim0) / speed - time.monotonic()
            if delay >= _MIN_SLEEP_S:
                stop_event.wait(delay)
            elif -delay > self.max_lag_s:
                self.lag_resets += 1
                wall0, sim0 = time.monotonic(), self.clock.now()

    # ---- plug-ins -------------------------------------------------------------------------

    def add_plugin(self, plugin):
        """Start a plug-in (``plugin.start(sim)``); it is stopped by close()."""
        if self._closed:
            raise RuntimeError('simulation is closed')
        plugin.start(self)
        self.plugins.append(plugin)
        return plugin

    def close(self):
        """Stop every plug-in (reverse order, each once); errors are collected, not raised."""
        errors = []
        if self._closed:
            return errors
        self._closed = True
        while self.plugins:
            plugin = self.plugins.pop()
            try:
                plugin.stop()
            except Exception as exc:  # noqa: BLE001 - one broken plug-in must not block others
                errors.append((plugin, exc))
        return errors

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

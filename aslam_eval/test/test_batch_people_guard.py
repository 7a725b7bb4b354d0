"""explore_batch: a person stepping onto the path is seen in the scans and the robot stops.

A scripted person waits out of sight until the robot follows a path, then steps from the side
onto the path 1.3 m ahead of the robot at 1 m/s and stands there for a few seconds (yielding
to the robot, as aslam_sim.people.People does). With the scan guard (the default) the base is
stopped over LoRa before it gets there and the robot never moves into the person; with the
guard off (the old behaviour, the /map check alone) it does, so the scenario can fail.
"""

import dataclasses
import math

import numpy as np

from aslam_eval.batch.run import BatchRun, check_job
from aslam_explorer.core.blocked import distance_along_path

RADIUS_M = 0.2
SPEED_MPS = 1.0
AHEAD_M = 1.3
SIDE_M = 0.9
STAND_S = 6.0
CONTACT_MARGIN_M = 0.02


class SteppingPerson:
    """One person (the People interface: step, discs) who steps onto the followed path once."""

    def __init__(self, run):
        self.run = run
        self.xy = [28.0, 0.75]               # far down the corridor, out of the way
        self.target = self.home = None
        self.stood = 0.0
        self.entered_at = None               # when it started stepping in

    def discs(self):
        return np.array([[self.xy[0], self.xy[1], RADIUS_M]])

    def _trigger(self):
        ex, world = self.run.explorer, self.run.world
        path, robot = ex.follow_xy, ex.core.robot_xy
        if ex.follow is None or path is None or robot is None or self.run.now < 3.0:
            return
        seg = np.hypot(*np.diff(path, axis=0).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        at = distance_along_path(path, robot) + AHEAD_M
        if at + 0.5 > cum[-1]:
            return
        k = int(np.searchsorted(cum, at, side='right') - 1)
        p = path[k] + (at - cum[k]) / seg[k] * (path[k + 1] - path[k])
        d = (path[k + 1] - path[k]) / seg[k]
        for side in (1.0, -1.0):
            start = p + side * SIDE_M * np.array([-d[1], d[0]])
            line = [p + f * (start - p) for f in np.linspace(0.0, 1.0, 10)]
            if all(world.is_free_disc(q[0], q[1], RADIUS_M + 0.05) for q in line):
                self.home, self.target = start.tolist(), p.tolist()
                self.xy = list(self.home)
                self.entered_at = self.run.now
                return

    def step(self, dt_s, robot_disc=None):
        if self.target is None:
            if self.entered_at is None:
                self._trigger()
            return
        x, y = self.xy
        tx, ty = self.target
        d = math.hypot(tx - x, ty - y)
        if d < 1e-9:
            self.stood += dt_s
            if self.stood >= STAND_S:
                self.target, self.home = self.home, self.target
                self.stood = -math.inf            # walks off and stays there
            return
        f = min(1.0, SPEED_MPS * dt_s / d)
        nx, ny = x + f * (tx - x), y + f * (ty - y)
        rx, ry, rr = robot_disc
        reach = rr + RADIUS_M + CONTACT_MARGIN_M
        if math.hypot(nx - rx, ny - ry) < min(reach, math.hypot(x - rx, y - ry)):
            return                                # yields to the robot
        self.xy = [nx, ny]


def run_scenario(tmp_path, guard):
    job = check_job({'world': 'paper_corridor', 'strategy': 'paper', 'seed': 3,
                     'max_iterations': 2, 'out': str(tmp_path), 'max_sim_s': 45.0})
    run = BatchRun(job)
    core = run.explorer.core
    core.config = dataclasses.replace(core.config, scan_guard=guard)
    person = SteppingPerson(run)
    run.ws.people = person
    run.run()
    return run, person


def test_a_person_stepping_onto_the_path_stops_the_robot(tmp_path):
    run, person = run_scenario(tmp_path / 'guard', True)
    assert person.entered_at is not None, 'the robot never followed a path to step onto'
    body = run.ws.body
    assert body.people_collisions == 0
    assert run.explorer.core.progress.obstructions >= 1
    off, person_off = run_scenario(tmp_path / 'off', False)
    assert person_off.entered_at is not None
    assert off.ws.body.people_collisions >= 1     # without the guard it walks into them

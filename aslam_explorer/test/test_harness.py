"""The scripted stand-in for the explorer node (aslam_explorer.harness) itself."""

import math

from aslam_explorer.harness import Harness


def test_the_harness_drives_the_robot_to_the_dispatched_goal():
    h = Harness(goals=[(1.0, 1.0)], return_home=False)
    h.start()
    h.run()
    assert math.dist(h.robot, (1.0, 1.0)) <= h.ex.config.arrival_tolerance_m
    assert len(h.follows) == 1 and h.finished and h.t < 10.0

"""Baseline strategies score the same candidates: nearest, explore_lite, info_gain."""

import numpy as np
import pytest

from aslam_frontier.core.goal_selection import SelectionConfig, select_goal
from aslam_frontier.core.strategies import explore_lite_scores, unknown_within

RES = 0.1


def patch(g, r0, c0, fingers, length=8):
    """Add a ragged frontier (see test_goal_selection.patch)."""
    g[r0:r0 + length + 3, c0:c0 + 5 * fingers + 2] = -1
    for f in range(fingers):
        g[r0:r0 + length, c0 + 1 + 5 * f:c0 + 4 + 5 * f] = 0
    return g


def world():
    """Return a room with a small frontier behind a wall (near in x, far by path) and a big one."""
    g = np.zeros((40, 100), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 1
    patch(g, 20, 10, 1)                 # small frontier at x ~ 1.2 m, y 2.2-2.6 m
    patch(g, 20, 60, 3)                 # big frontier at x ~ 6.2-7.2 m
    g[1:18, 25] = 1                     # wall: from the robot at x = 3 m the small one
    g[18, 1:26] = 1                     # is reached only around x > 2.6 m, y > 1.9 m
    return g


@pytest.mark.parametrize('strategy', ['paper', 'nearest', 'explore_lite', 'info_gain', 'aslam'])
def test_every_strategy_returns_a_reachable_candidate(strategy):
    result = select_goal(world(), RES, (0.0, 0.0), (3.5, 1.0),
                         config=SelectionConfig(strategy=strategy))
    assert not result.go_home and result.strategy == strategy
    assert result.candidate_count == 20
    on_candidate = result.goal_xy in [tuple(p) for p in result.candidate_xy]
    assert on_candidate != result.snapped  # the small frontier's finger has no room: snapped


def test_nearest_measures_path_length_not_straight_distance():
    g = world()
    robot = (3.5, 1.0)
    straight_nearest = select_goal(g, RES, (0.0, 0.0), robot, config=SelectionConfig(
        strategy='paper', k=20))  # K = N: every candidate alone, w = 1 / sqrt(d)
    assert straight_nearest.goal_xy[0] < 2.0          # Euclidean-nearest: the small one
    nearest = select_goal(g, RES, (0.0, 0.0), robot, config=SelectionConfig(strategy='nearest'))
    assert nearest.goal_xy[0] > 5.0                   # by path the big one is closer
    assert nearest.weight < 0                         # score = -path length [m]
    assert -nearest.weight == pytest.approx(np.hypot(*np.subtract(nearest.goal_xy, robot)),
                                            rel=0.1)


def test_explore_lite_prefers_big_frontier_and_goes_near_its_centroid():
    xy = np.array([[1.0, 0.0], [5.0, 0.0], [5.0, 1.0], [5.0, 2.0]])
    labels = np.array([0, 1, 1, 1])
    centres = np.array([[1.0, 0.0], [5.0, 1.0]])
    scores = explore_lite_scores(xy, labels, centres, (0.0, 0.0), resolution=1.0,
                                 potential_scale=1.0, gain_scale=3.0)
    # cost_0 = 1 - 3 = -2, cost_1 = 5 - 9 = -4: the big cluster wins, at its centroid cell
    assert int(np.argmax(scores)) == 2
    assert scores[0] == pytest.approx(2.0)


def test_info_gain_counts_unknown_cells_in_a_disc():
    g = np.zeros((21, 21), np.int8)
    g[:, 11:] = -1
    counts = unknown_within(g, np.array([[10, 10], [10, 0]]), 1.0, 3.0)
    assert counts[1] == 0
    yy, xx = np.mgrid[-3:4, -3:4]
    assert counts[0] == ((yy ** 2 + xx ** 2 <= 9) & (xx >= 1)).sum()

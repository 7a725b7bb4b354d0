"""The ``aslam`` strategy: path-length travel cost, visible information, look-ahead tour."""

import numpy as np
import pytest

from aslam_common.grid import GridGeometry
from aslam_frontier.core.goal_selection import GoalSelector, SelectionConfig, select_goal
from aslam_frontier.core.reachability import FreeSpace
from aslam_frontier.core.strategies import MAX_TOUR_K, STRATEGIES, tour_lengths, visible_unknown

RES = 0.1


def behind_wall():
    """Return a 6 x 6 m room, unknown strips at both ends; the right one behind a long wall.

    From the robot at (3.0, 1.0) both strips are 2.4 m away in a straight line; the right one
    is reached only around the wall's end at y = 5.6 m (about 10 m of path).
    """
    g = np.zeros((60, 60), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 1
    g[1:59, 1:6] = -1                    # left unknown strip, x 0.1-0.6 m
    g[1:59, 54:59] = -1                  # right unknown strip, x 5.4-5.9 m
    g[0:54, 45] = 1                      # wall at x = 4.5 m, open only above y = 5.4 m
    return g


def corridor():
    """Return a 17 m corridor: frontiers at both ends and an unknown pocket near the robot.

    Robot at x = 5 m: the left end (x ~ 1 m) is 4 m away, the pocket above the corridor
    (x 8-9.5 m) about 3.3 m, the right end (x ~ 15.8 m) about 11 m.
    """
    g = np.ones((30, 170), np.int8)
    g[5:17, 1:169] = 0                   # corridor y 0.5-1.7 m
    g[5:17, 1:9] = -1                    # left end not seen yet
    g[5:17, 160:169] = -1                # right end not seen yet
    g[17:28, 80:96] = -1                 # an opening above the corridor, not seen yet
    return g


def test_aslam_is_a_strategy_and_not_the_default():
    assert 'aslam' in STRATEGIES
    assert SelectionConfig().strategy == 'paper'
    with pytest.raises(ValueError, match='tour_k'):
        SelectionConfig(tour_k=MAX_TOUR_K + 1).validate()


def test_goal_behind_a_wall_scores_lower_than_one_as_far_in_a_straight_line():
    g = behind_wall()
    robot = (3.0, 1.0)
    config = SelectionConfig(strategy='aslam', k=2, tour_k=2)
    result = select_goal(g, RES, (0.0, 0.0), robot, config=config)
    assert not result.go_home and result.goal_xy[0] < 1.5          # the open side
    weights = {c.centroid_xy[0] < 3.0: c.weight for c in result.clusters}
    assert weights[True] > 0 and weights[False] > 0                # both may be chosen
    assert weights[False] < 0.8 * weights[True]
    # the paper's straight-line weight cannot tell them apart (same size, same distance)
    paper = select_goal(g, RES, (0.0, 0.0), robot, config=SelectionConfig(k=2))
    w = sorted(c.weight for c in paper.clusters)
    assert w[0] == pytest.approx(w[1], rel=0.1)


def test_score_is_one_over_the_path_tour_not_the_straight_one():
    g = behind_wall()
    config = SelectionConfig(strategy='aslam', k=2, tour_k=2)
    result = select_goal(g, RES, (0.0, 0.0), (3.0, 1.0), config=config)
    geometry = GridGeometry(RES, (0.0, 0.0), g.shape)
    space = FreeSpace(g, geometry, config.goal_clearance_m)
    label, cell = space.component((3.0, 1.0), 0.5)
    best = [c for c in result.clusters if c.centroid_xy[0] < 3.0][0]
    other = [c for c in result.clusters if c.centroid_xy[0] > 3.0][0]
    cells = geometry.world_to_cell(np.array([best.best_xy, other.best_xy]))
    to_best, to_other = space.path_length_m(cell, label, cells)
    between = space.distances_from(cells[0], label, cells[1:])[0]
    # the winner's tour: robot -> left -> right; 1 / that path length
    assert 1.0 / result.weight == pytest.approx(to_best + between, rel=0.05)
    straight = np.hypot(*np.subtract(best.best_xy, (3.0, 1.0))) + np.hypot(
        *np.subtract(best.best_xy, other.best_xy))
    assert 1.0 / result.weight > straight + 2.0
    assert to_other > 1.8 * np.hypot(*np.subtract(other.best_xy, (3.0, 1.0)))


def test_tour_lengths_pick_the_cluster_that_starts_the_shorter_tour():
    # on a line: A at -3, B at +2.5, C at +6; the robot at 0
    pos = np.array([-3.0, 2.5, 6.0])
    pair = np.abs(pos[:, None] - pos[None, :])
    lengths, order = tour_lengths(np.abs(pos), pair, [0, 1, 2])
    assert order == [0, 1, 2]                        # A first, though B is nearer
    assert lengths == pytest.approx([3 + 5.5 + 3.5, 2.5 + 3.5 + 9, 6 + 3.5 + 5.5])
    # a cluster outside the tour visits all of it after itself
    lengths, order = tour_lengths(np.abs(pos), pair, [0, 2])
    assert lengths[1] == pytest.approx(2.5 + 3.5 + 9)
    assert order == [0, 2]
    with pytest.raises(ValueError):
        tour_lengths(np.zeros(6), np.zeros((6, 6)), range(6))


def test_look_ahead_goes_to_the_far_end_first_not_the_nearest_pocket():
    g = corridor()
    robot = (5.0, 1.05)
    nearest = select_goal(g, RES, (0.0, 0.0), robot,
                          config=SelectionConfig(strategy='nearest', k=3))
    assert 7.5 < nearest.goal_xy[0] < 10.0           # the pocket: nearest by path
    aslam = select_goal(g, RES, (0.0, 0.0), robot,
                        config=SelectionConfig(strategy='aslam', k=3, tour_k=3))
    assert aslam.goal_xy[0] < 2.0                    # the left end starts the shorter tour
    # without look-ahead (a tour of one cluster) aslam weighs information x path decay only
    greedy = select_goal(g, RES, (0.0, 0.0), robot,
                         config=SelectionConfig(strategy='aslam', k=3, tour_k=1))
    assert not greedy.go_home
    assert greedy.goal_xy != aslam.goal_xy


def test_visible_unknown_stops_at_walls():
    g = np.zeros((41, 41), np.int8)
    g[:, 25:] = -1                                   # unknown to the right
    open_view = visible_unknown(g, [(20, 20)], 1.0, 10.0)[0]
    g[:, 22] = 1                                     # a wall between the cell and it
    assert visible_unknown(g, [(20, 20)], 1.0, 10.0)[0] == 0
    assert open_view > 50


def test_blacklisted_clusters_are_left_out_of_the_tour():
    g = corridor()
    selector = GoalSelector(SelectionConfig(strategy='aslam', k=3, tour_k=3,
                                            hysteresis=False))
    first = selector.select(g, RES, (0.0, 0.0), (5.0, 1.05))
    selector.report_failed(first.goal_xy, 0.0)
    again = selector.select(g, RES, (0.0, 0.0), (5.0, 1.05))
    assert not again.go_home and np.hypot(*np.subtract(again.goal_xy, first.goal_xy)) > 1.0

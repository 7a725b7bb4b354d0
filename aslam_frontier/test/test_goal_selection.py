"""select_goal: exactly Algorithm 1 with the paper config, home fallback, and the removers."""

import numpy as np
import pytest
from sklearn.cluster import KMeans

from aslam_frontier.core.blacklist import Blacklist
from aslam_frontier.core.candidates import candidate_cells
from aslam_frontier.core.goal_selection import (
    GoalSelector,
    PreviousGoal,
    SelectionConfig,
    select_goal,
)

RES = 0.1
PAPER = SelectionConfig.paper()


def room(h=40, w=100):
    """Return a free h x w room (0.1 m cells) with a wall all round."""
    g = np.zeros((h, w), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 1
    return g


def patch(g, r0, c0, fingers, length=8):
    """Add an unknown block with free 3-wide fingers from row r0: a ragged frontier.

    Each finger's centre column holds length - 3 candidates (rows r0 + 2 .. r0 + length - 2).
    """
    g[r0:r0 + length + 3, c0:c0 + 5 * fingers + 2] = -1
    for f in range(fingers):
        c = c0 + 2 + 5 * f
        g[r0:r0 + length, c - 1:c + 2] = 0
    return g


def two_frontiers():
    """Small frontier (1 finger) near x = 1.2 m, big one (3 fingers) near x = 7.7 m."""
    return patch(patch(room(), 20, 10, 1), 20, 70, 3)


def algorithm1(grid, robot_xy, aoi=None, k=7, seed=0):
    """Return the goal of the paper's Algorithm 1 written out directly (the specification)."""
    cells = np.argwhere(candidate_cells(grid))
    if not len(cells):
        return None
    xy = np.stack([(cells[:, 1] + 0.5) * RES, (cells[:, 0] + 0.5) * RES], axis=1)
    k = min(k, len(xy))
    labels = np.arange(len(xy)) if k == len(xy) else KMeans(
        k, init='k-means++', n_init=1, random_state=seed).fit(xy).labels_
    w = np.bincount(labels)[labels] / np.sqrt(np.hypot(*(xy - robot_xy).T))
    if aoi is not None:
        inside = ((xy[:, 0] >= aoi[0]) & (xy[:, 0] <= aoi[1])
                  & (xy[:, 1] >= aoi[2]) & (xy[:, 1] <= aoi[3]))
        w[~inside] = 0
    if not (w > 0).any():
        return None
    return tuple(xy[np.argmax(w)])


@pytest.mark.parametrize('robot', [(1.0, 1.0), (5.0, 1.5), (9.0, 3.5)])
@pytest.mark.parametrize('config', [PAPER, SelectionConfig()], ids=['paper', 'default'])
def test_exactly_algorithm1_when_nothing_goes_wrong(robot, config):
    grid = two_frontiers()
    result = select_goal(grid, RES, (0.0, 0.0), robot, config=config)
    assert not result.go_home and not result.snapped and not result.fallback
    assert result.goal_xy == pytest.approx(algorithm1(grid, np.array(robot)))
    assert result.candidate_count == 20 and len(result.clusters) == 7
    assert sum(c.size for c in result.clusters) == 20


def test_area_of_interest_and_home_fallback():
    grid = two_frontiers()
    aoi = (0.0, 4.0, 0.0, 4.0)  # only the small frontier
    result = select_goal(grid, RES, (0.0, 0.0), (9.0, 1.0), aoi=aoi, config=PAPER)
    assert result.goal_xy[0] < 4.0
    assert result.goal_xy == pytest.approx(algorithm1(grid, np.array((9.0, 1.0)), aoi))
    outside = select_goal(grid, RES, (0.0, 0.0), (1.0, 1.0), (0.5, 0.7),
                          aoi=(0.0, 0.5, 0.0, 0.5), config=PAPER)
    assert outside.go_home and outside.goal_xy == (0.5, 0.7) and outside.weight == 0.0
    assert all(c.weight == 0 and not c.in_aoi for c in outside.clusters)


def test_fully_known_map_goes_home():
    result = select_goal(room(), RES, (0.0, 0.0), (1.0, 1.0), (0.2, 0.3))
    assert result.go_home and result.goal_xy == (0.2, 0.3) and result.candidate_count == 0


def test_fewer_candidates_than_k():
    grid = patch(room(), 20, 10, 1)  # 5 candidates, K = 7
    result = select_goal(grid, RES, (0.0, 0.0), (1.0, 1.0), config=PAPER)
    assert result.candidate_count == 5 and len(result.clusters) == 5
    # every cluster has C_k = 1: the nearest candidate wins
    assert result.goal_xy == pytest.approx((1.25, 2.25))


def test_blacklist_skips_failed_goal_until_expiry():
    grid = two_frontiers()
    selector = GoalSelector(SelectionConfig(blacklist_radius_m=1.0, blacklist_expiry_s=10.0))
    first = selector.select(grid, RES, (0.0, 0.0), (5.0, 1.5), now_s=0.0)
    selector.report_failed(first.goal_xy, now_s=1.0)
    second = selector.select(grid, RES, (0.0, 0.0), (5.0, 1.5), now_s=2.0)
    assert np.hypot(*np.subtract(second.goal_xy, first.goal_xy)) > 1.0
    assert any(c.blacklisted for c in second.clusters)
    selector.previous = None
    later = selector.select(grid, RES, (0.0, 0.0), (5.0, 1.5), now_s=11.5)
    assert later.goal_xy == pytest.approx(first.goal_xy)  # forgiven after 10 s


def test_blacklist_doubles_expiry_on_repeat_and_clears():
    blacklist = Blacklist(radius_m=0.5, expiry_s=10.0)
    blacklist.add((1.0, 1.0), 0.0)
    assert blacklist.mask([(1.2, 1.0), (2.0, 1.0)], 5.0).tolist() == [True, False]
    assert not blacklist.mask([(1.0, 1.0)], 10.5).any()
    blacklist.add((1.1, 1.0), 11.0)           # fails again: 20 s this time
    assert blacklist.mask([(1.0, 1.0)], 30.0).all()
    assert not blacklist.mask([(1.0, 1.0)], 31.5).any()
    blacklist.clear()
    assert len(blacklist) == 0


def test_all_candidates_blacklisted_goes_home():
    grid = patch(room(), 20, 10, 1)
    blacklist = Blacklist(radius_m=2.0, expiry_s=0.0)  # never expires
    blacklist.add((1.25, 2.5), 0.0)
    result = select_goal(grid, RES, (0.0, 0.0), (1.0, 1.0), blacklist=blacklist, now_s=1e6)
    assert result.go_home


def test_hysteresis_keeps_unreached_goal_unless_beaten_by_margin():
    grid = two_frontiers()
    robot = (5.0, 1.5)
    best = select_goal(grid, RES, (0.0, 0.0), robot, config=PAPER)
    others = sorted((c for c in best.clusters if c.best_xy != best.goal_xy),
                    key=lambda c: -c.weight)
    runner_up = others[0]
    ratio = best.weight / runner_up.weight
    previous = PreviousGoal(runner_up.best_xy, runner_up.best_xy, 'paper')
    keep = select_goal(grid, RES, (0.0, 0.0), robot, previous=previous,
                       config=SelectionConfig(hysteresis_margin=ratio - 1 + 0.01,
                                              hysteresis_radius_m=0.15))
    assert keep.kept_previous and keep.goal_xy == pytest.approx(runner_up.best_xy)
    switch = select_goal(grid, RES, (0.0, 0.0), robot, previous=previous,
                         config=SelectionConfig(hysteresis_margin=ratio - 1 - 0.01,
                                                hysteresis_radius_m=0.15))
    assert not switch.kept_previous and switch.goal_xy == pytest.approx(best.goal_xy)
    reached = PreviousGoal(runner_up.best_xy, robot, 'paper')  # robot is at the old goal
    fresh = select_goal(grid, RES, (0.0, 0.0), robot, previous=reached,
                        config=SelectionConfig(hysteresis_margin=10.0))
    assert fresh.goal_xy == pytest.approx(best.goal_xy)


def test_goal_without_room_for_the_robot_is_moved_to_free_space():
    grid = patch(room(), 20, 10, 1)
    grid[:, 15] = 1              # a wall 0.3 m right of the finger: no room for r = 0.3 m
    grid[5:8, 15] = 0            # with a door far below (too narrow, robot stays left)
    config = SelectionConfig(goal_clearance_m=0.35, snap_max_m=1.5)
    paper = select_goal(grid, RES, (0.0, 0.0), (0.6, 1.0), config=PAPER)
    result = select_goal(grid, RES, (0.0, 0.0), (0.6, 1.0), config=config)
    assert not result.go_home and result.snapped
    assert result.candidate == paper.candidate       # same candidate, moved goal
    moved = np.hypot(*np.subtract(result.goal_xy, paper.goal_xy))
    assert 0.0 < moved <= 1.5
    ix, iy = int(result.goal_xy[0] / RES), int(result.goal_xy[1] / RES)
    occupied = np.argwhere(grid == 1)
    clearance = np.hypot(*(occupied - (iy, ix)).T).min() * RES
    assert clearance >= 0.35 and grid[iy, ix] == 0


def test_goal_keeps_clear_of_the_unmapped_side_of_an_obstacle():
    grid = room()
    grid[17:24, 50] = 1          # a pot's face seen from the robot (left) ...
    grid[17:24, 51:55] = -1      # ... and its shadow: its far side may stand anywhere here
    robot = (1.0, 2.0)
    plain = select_goal(grid, RES, (0.0, 0.0), robot,
                        config=SelectionConfig(goals_avoid_unknown=False))
    result = select_goal(grid, RES, (0.0, 0.0), robot)
    assert not plain.go_home and not result.go_home
    assert result.candidate == plain.candidate       # the same frontier is chosen
    shadow = np.argwhere(grid == -1)

    def to_shadow(xy):
        return np.hypot(*(shadow - (xy[1] / RES - 0.5, xy[0] / RES - 0.5)).T).min() * RES

    assert to_shadow(plain.goal_xy) < 0.3            # the candidate itself: beside the shadow
    assert result.snapped and to_shadow(result.goal_xy) >= 0.3 - 1e-9
    ix, iy = int(result.goal_xy[0] / RES), int(result.goal_xy[1] / RES)
    assert grid[iy, ix] == 0


def test_unreachable_frontier_is_skipped():
    grid = two_frontiers()
    grid[:, 50] = 1                               # wall between robot and the big frontier
    robot = (8.0, 1.0)                            # robot on the big frontier's side
    grid[10:13, 50] = 0                           # a 0.3 m gap: too narrow for the robot
    paper = select_goal(grid, RES, (0.0, 0.0), robot, config=PAPER)
    result = select_goal(grid, RES, (0.0, 0.0), robot)
    assert result.goal_xy[0] > 5.0                # the reachable (big) frontier
    far = select_goal(grid, RES, (0.0, 0.0), robot, aoi=(0.0, 4.9, 0.0, 4.0))
    assert far.go_home and not select_goal(grid, RES, (0.0, 0.0), robot,
                                           aoi=(0.0, 4.9, 0.0, 4.0), config=PAPER).go_home
    assert paper.candidate_count == result.candidate_count


def test_planner_check_rejects_goal_and_tries_the_next():
    grid = two_frontiers()
    robot = (5.0, 1.5)
    best = select_goal(grid, RES, (0.0, 0.0), robot)
    asked = []

    def reachable(goal_xy):
        asked.append(goal_xy)
        return np.hypot(*np.subtract(goal_xy, best.goal_xy)) > 1.0

    result = select_goal(grid, RES, (0.0, 0.0), robot, reachable=reachable)
    assert len(asked) == 2 and np.hypot(*np.subtract(result.goal_xy, best.goal_xy)) > 1.0
    none = select_goal(grid, RES, (0.0, 0.0), robot, reachable=lambda g: False,
                       config=SelectionConfig(max_reachability_checks=3))
    assert none.go_home and '3 planner checks' in none.message


def test_frontier_fallback_on_straight_edges():
    grid = room()
    grid[25:39, 1:99] = -1                        # clean straight frontier: no candidates
    assert select_goal(grid, RES, (0.0, 0.0), (1.0, 1.0), config=PAPER).go_home
    result = select_goal(grid, RES, (0.0, 0.0), (1.0, 1.0))
    assert not result.go_home and result.fallback
    assert 2.0 <= result.goal_xy[1] <= 2.5


def test_bad_configuration_names_the_parameter():
    with pytest.raises(ValueError, match='strategy'):
        SelectionConfig(strategy='random').validate()
    with pytest.raises(ValueError, match='snap_max_m'):
        SelectionConfig(snap_max_m=-1.0).validate()
    with pytest.raises(ValueError, match='k'):
        SelectionConfig(k=0).validate()

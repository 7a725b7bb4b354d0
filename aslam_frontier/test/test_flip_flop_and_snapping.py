"""Flip-flop guard, line-of-sight snapping and blacklisted snapped goals, on hand-made grids."""

import numpy as np
import pytest

from aslam_common.grid import OCCUPIED
from aslam_frontier.core.blacklist import Blacklist
from aslam_frontier.core.candidates import candidate_cells
from aslam_frontier.core.goal_selection import GoalSelector, SelectionConfig, select_goal
from aslam_frontier.core.visibility import line_of_sight, visible_snap

RES = 0.1


def room(h=40, w=100):
    """Return a free h x w room (0.1 m cells) with a wall all round."""
    g = np.zeros((h, w), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 1
    return g


def patch(g, r0, c0, fingers, length=8):
    """Add an unknown block with free 3-wide fingers from row r0 (candidates on their axes)."""
    g[r0:r0 + length + 3, c0:c0 + 5 * fingers + 2] = -1
    for f in range(fingers):
        c = c0 + 2 + 5 * f
        g[r0:r0 + length, c - 1:c + 2] = 0
    return g


def test_flip_flop_guard_finishes_the_local_frontier_before_turning_back():
    # a big frontier far right (x ~ 7.7 m) and a small one far left (x ~ 1.2 m)
    grid = patch(patch(room(), 20, 5, 1), 20, 70, 3)
    config = SelectionConfig(k=2, flip_distance_m=3.0, flip_radius_m=1.5,
                             max_reachability_checks=0)
    selector = GoalSelector(config)
    first = selector.select(grid, RES, (0.0, 0.0), (6.0, 1.0))
    assert not first.go_home and first.goal_xy[0] > 6.5            # the big one
    # the robot went left (e.g. its goal there failed later); the big frontier still wins
    # on weight, but going back there would leave the small one for a second trip
    selector.previous = None
    left = selector.select(grid, RES, (0.0, 0.0), (2.5, 1.5))
    assert left.flip_guarded and left.goal_xy[0] < 2.5
    plain = select_goal(grid, RES, (0.0, 0.0), (2.5, 1.5), config=config)
    assert not plain.flip_guarded and plain.goal_xy[0] > 6.5        # without history: paper
    paper = select_goal(grid, RES, (0.0, 0.0), (2.5, 1.5), config=SelectionConfig.paper(),
                        visited=[first.goal_xy])
    assert not paper.flip_guarded and paper.goal_xy[0] > 6.5        # off in the paper config


def test_flip_flop_guard_leaves_when_nothing_is_left_locally():
    grid = patch(room(), 20, 70, 3)                 # only the far frontier
    config = SelectionConfig(flip_distance_m=3.0, flip_radius_m=1.5, max_reachability_checks=0)
    far = select_goal(grid, RES, (0.0, 0.0), (6.0, 1.0), config=config)
    back = select_goal(grid, RES, (0.0, 0.0), (2.5, 1.5), config=config, visited=[far.goal_xy])
    assert not back.go_home and not back.flip_guarded and back.goal_xy[0] > 6.5


def test_selector_forgets_its_history_when_the_exploration_ends():
    selector = GoalSelector(SelectionConfig(max_reachability_checks=0))
    selector.select(patch(room(), 20, 70, 3), RES, (0.0, 0.0), (3.0, 1.0))
    assert len(selector.visited) == 1
    assert selector.select(room(), RES, (0.0, 0.0), (3.0, 1.0)).go_home
    assert selector.visited == []


def test_line_of_sight_stops_at_walls_only():
    g = np.zeros((20, 20), np.int8)
    g[10, 2:18] = OCCUPIED
    g[5, :] = -1                                      # unknown does not block the view
    seen = line_of_sight(g, [(2, 5), (15, 5), (15, 19)], (15, 15))
    assert seen.tolist() == [False, True, True]
    labels = np.zeros((20, 20), np.int32)
    labels[3:8, 3:8] = 1                              # standing space below the wall
    labels[13:16, 0:2] = 1                            # and a little beside the goal's side
    assert visible_snap(g, labels, 1, (14, 10), 12.0) == (14, 1)
    assert visible_snap(g, labels, 1, (14, 10), 5.0) is None


def slot(lower_wall=True):
    """Return a room with a 0.5 m slot between walls (rows 20, 26): a frontier nobody fits in.

    Rows 22-24 of the slot are free, rows 21 and 25 unknown over columns 50-60: candidates on
    row 23 whose clearance (0.3 m) is too small for a 0.35 m robot.
    """
    g = room()
    g[26, 40:71] = OCCUPIED
    if lower_wall:
        g[20, 40:71] = OCCUPIED
    g[21, 50:61] = g[25, 50:61] = -1
    return g


def test_goal_is_not_snapped_through_a_wall():
    config = SelectionConfig(goal_clearance_m=0.35, max_reachability_checks=0,
                             frontier_fallback=False)
    ok = select_goal(slot(lower_wall=False), RES, (0.0, 0.0), (3.0, 1.0), config=config)
    assert not ok.go_home and ok.snapped and ok.goal_xy[1] < 2.3     # seen from below
    walled = slot()
    paper = select_goal(walled, RES, (0.0, 0.0), (3.0, 1.0), config=SelectionConfig.paper())
    assert not paper.go_home and paper.goal_xy[1] == pytest.approx(2.35)
    cut = select_goal(walled, RES, (0.0, 0.0), (3.0, 1.0), config=config)
    assert cut.go_home, (cut.goal_xy, cut.message)     # not from behind the wall


def test_snapped_goal_in_a_blacklisted_zone_is_skipped():
    # the walled slot is seen only along its axis: every candidate snaps to one of its mouths
    config = SelectionConfig(goal_clearance_m=0.35, snap_max_m=2.5, max_reachability_checks=0,
                             frontier_fallback=False)
    grid, blacklist = slot(), Blacklist(radius_m=1.0, expiry_s=100.0)
    first = select_goal(grid, RES, (0.0, 0.0), (3.0, 1.0), config=config)
    assert first.snapped and first.goal_xy[1] == pytest.approx(2.35)
    blacklist.add(first.goal_xy, 0.0)          # it failed; no candidate lies in its zone
    assert not blacklist.mask(first.candidate_xy, 1.0).any()
    second = select_goal(grid, RES, (0.0, 0.0), (3.0, 1.0), config=config,
                         blacklist=blacklist, now_s=1.0)
    assert second.snapped and abs(second.goal_xy[0] - first.goal_xy[0]) > 2.0   # other mouth
    blacklist.add(second.goal_xy, 1.0)
    third = select_goal(grid, RES, (0.0, 0.0), (3.0, 1.0), config=config, blacklist=blacklist,
                        now_s=2.0)
    assert third.go_home, third.goal_xy


@pytest.mark.parametrize('name', ['flip_distance_m', 'flip_radius_m'])
def test_bad_flip_parameters_are_named(name):
    with pytest.raises(ValueError, match=name):
        SelectionConfig(**{name: -1.0}).validate()


def test_failed_goal_stays_blacklisted_for_a_trip_across_the_map():
    # two frontiers 6.5 m apart; a goal that failed must not come back while the robot makes
    # a long trip to the other one and back (~300 s at 0.25 m/s on a big map): no ping-pong
    grid = patch(patch(room(), 20, 5, 1), 20, 70, 3)
    selector = GoalSelector(SelectionConfig(max_reachability_checks=0, blacklist_radius_m=2.0))
    first = selector.select(grid, RES, (0.0, 0.0), (6.0, 1.0), now_s=0.0)
    assert first.goal_xy[0] > 6.5
    selector.report_failed(first.goal_xy, 0.0)
    later = selector.select(grid, RES, (0.0, 0.0), (6.0, 1.0), now_s=300.0)
    assert later.goal_xy[0] < 2.5


def test_frontier_fallback_counts_only_unknown_cells_inside_the_aoi():
    # the AOI (y <= 2.45 m) is fully known; the straight frontier beyond its border looks
    # into space outside it (a room behind a doorway on the border): nothing to explore there
    grid = room()
    grid[25:39, 1:99] = -1
    outside = select_goal(grid, RES, (0.0, 0.0), (1.0, 1.0), aoi=(0.0, 10.0, 0.0, 2.45))
    assert outside.go_home, outside.goal_xy
    inside = select_goal(grid, RES, (0.0, 0.0), (1.0, 1.0), aoi=(0.0, 10.0, 0.0, 2.7))
    assert not inside.go_home and inside.fallback and 2.0 <= inside.goal_xy[1] <= 2.5


def test_frontier_fallback_even_when_algorithm_1_has_more_candidates_outside_the_aoi():
    # Algorithm 1 finds many candidates, all beyond the AOI; inside it only a patch of floor
    # with straight edges is left (a shadow behind a plant pot), fewer relaxed candidates than
    # that: the fallback must still go there instead of ending the exploration.
    grid = patch(room(), 25, 5, 6)
    grid[9:12, 50:56] = -1
    aoi = (0.0, 10.0, 0.0, 2.0)
    assert candidate_cells(grid).sum() > 20
    result = select_goal(grid, RES, (0.0, 0.0), (1.0, 1.0), aoi=aoi)
    assert not result.go_home and result.fallback, result.message
    assert abs(result.goal_xy[0] - 5.3) < 1.0 and result.goal_xy[1] <= 2.0

"""The scan guard: returns in the corridor of the path ahead stop the base; clear, it goes on."""

import math

import numpy as np
import pytest

from aslam_explorer.core.explorer import Explorer
from aslam_explorer.core.scan_guard import (
    RecentObstacles,
    explained_by_map,
    find_obstruction,
    scan_points,
)
from aslam_explorer.core.types import CancelFollow, ExplorerConfig, FollowPath, Phase, PlanPath
from aslam_explorer.core.watch import scan_commands

PATH = np.column_stack([np.linspace(0.0, 5.0, 101), np.zeros(101)])     # along +x
HALF_M, AHEAD_M = 0.45, 1.0


def disc(cx, cy, r=0.2, n=40):
    """Return points on the near half of a person's outline (what a scan from x < cx sees)."""
    a = np.linspace(0.5 * math.pi, 1.5 * math.pi, n)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


def test_scan_points_put_returns_in_the_map_frame():
    pts = scan_points([1.0, np.inf, 2.0, 0.01], [0.0, 0.5, math.pi / 2, 1.0],
                      (1.0, 2.0, math.pi / 2), (0.1, 0.0, 0.0), range_min_m=0.05)
    np.testing.assert_allclose(pts, [[1.0, 3.1], [-1.0, 2.1]], atol=1e-9)


def test_a_person_ahead_on_the_path_obstructs_it():
    found = find_obstruction(PATH, (0.5, 0.0), disc(1.3, 0.1), HALF_M, AHEAD_M)
    assert found is not None and found.returns >= 3
    assert 0.55 < found.ahead_m < 0.65 and abs(found.where_xy[0] - 1.1) < 0.01


def test_beside_beyond_and_behind_the_corridor_is_clear():
    robot = (0.5, 0.0)
    assert find_obstruction(PATH, robot, disc(1.3, 0.9), HALF_M, AHEAD_M) is None   # beside
    assert find_obstruction(PATH, robot, disc(2.2, 0.0), HALF_M, AHEAD_M) is None   # beyond
    behind = np.column_stack([np.full(10, 0.3), np.linspace(-0.2, 0.2, 10)])
    assert find_obstruction(PATH, robot, behind, HALF_M, AHEAD_M) is None
    # the same points just ahead of the robot do obstruct it; two returns are noise
    assert find_obstruction(PATH, robot, behind + [0.4, 0.0], HALF_M, AHEAD_M) is not None
    assert find_obstruction(PATH, robot, behind[:2] + [0.4, 0.0], HALF_M, AHEAD_M) is None


def test_the_corridor_follows_the_path_round_a_corner():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]])
    person = disc(1.0, 1.6) + [0.2, 0.0]             # ahead after the corner, 1.4 m on
    assert find_obstruction(path, (0.5, 0.0), person, HALF_M, 2.0) is not None
    assert find_obstruction(path, (0.5, 0.0), person, HALF_M, 0.9) is None


def wall_map():
    """Return a 6 x 2 m /map (0.05 m cells, origin (-0.5, -1)) with a wall row at y = 0.35 m."""
    data = np.zeros((40, 120), np.int8)
    data[27, :] = 100
    return data, 0.05, (-0.5, -1.0)


def test_returns_on_a_mapped_wall_are_explained_and_a_remembered_person_is_not():
    data, res, origin = wall_map()
    wall = np.column_stack([np.linspace(0.6, 1.4, 30), np.full(30, 0.36)])
    assert explained_by_map(wall, data, res, origin, 0.1).all()
    assert find_obstruction(PATH, (0.5, 0.0), wall, HALF_M, AHEAD_M) is not None
    assert find_obstruction(PATH, (0.5, 0.0), wall, HALF_M, AHEAD_M,
                            (data, res, origin)) is None
    # a person seen obstructing, then mapped by SLAM (standing still): still a person
    person = disc(1.3, 0.0)
    recent = RecentObstacles(keep_s=10.0)
    assert find_obstruction(PATH, (0.5, 0.0), person, HALF_M, AHEAD_M, (data, res, origin),
                            recent=recent, now=1.0) is not None
    mapped = data.copy()
    for x, y in person:
        mapped[int((y - origin[1]) / res), int((x - origin[0]) / res)] = 100
    grid = (mapped, res, origin)
    assert find_obstruction(PATH, (0.5, 0.0), person, HALF_M, AHEAD_M, grid) is None
    assert find_obstruction(PATH, (0.5, 0.0), person, HALF_M, AHEAD_M, grid,
                            recent=recent, now=5.0) is not None
    assert find_obstruction(PATH, (0.5, 0.0), person, HALF_M, AHEAD_M, grid,
                            recent=recent, now=16.0) is None      # forgotten after keep_s


def following_explorer(**overrides):
    """Return (explorer, t, FollowPath) with a goal 4 m ahead being followed."""
    ex = Explorer(ExplorerConfig(map_settle_s=0.0, map_wait_s=0.0, **overrides))
    t = 0.0
    ex.start(t, home_xy=(0.0, 0.0))
    for name in ('scan', 'odom', 'map'):
        getattr(ex, 'on_' + name)(t) if name != 'odom' else ex.on_odom(t, (0.0, 0.0))
    ex.on_pose(t, (0.0, 0.0), 0.0)
    cmds = ex.tick(t) + ex.tick(t)
    select = next(c for c in cmds if type(c).__name__ == 'SelectGoal')
    cmds = ex.on_goal_selected(t, select.request_id, True, False, (4.0, 0.0))
    plan = next(c for c in cmds if isinstance(c, PlanPath))
    cmds = ex.on_path_planned(t, plan.request_id, True, PATH, 5.0)
    follow = next(c for c in cmds if isinstance(c, FollowPath))
    ex.on_follow_feedback(t, follow.request_id, True)
    return ex, t, follow


def test_the_core_stops_waits_for_a_clear_corridor_and_plans_again():
    ex, t, follow = following_explorer(guard_clear_s=0.5, guard_wait_s=5.0)
    assert ex.guarding and ex.phase == Phase.MOVING
    cmds = ex.on_path_obstructed(t + 1.0, (1.1, 0.0), 0.6)
    assert cmds == [CancelFollow()] and ex.progress.obstructions == 1
    assert 'base stopped' in ex.message and ex.guarding          # held: still checked
    assert ex.on_path_obstructed(t + 1.2, (1.0, 0.0), 0.5) == []  # no second stop
    assert ex.on_path_clear(t + 1.4) == []
    assert ex.on_path_obstructed(t + 1.6, (1.0, 0.0), 0.5) == []  # back: the clock restarts
    assert ex.on_path_clear(t + 1.8) == []
    assert ex.on_path_clear(t + 2.2) == []
    cmds = ex.on_path_clear(t + 2.35)
    assert len(cmds) == 1 and isinstance(cmds[0], PlanPath) and cmds[0].goal_xy == (4.0, 0.0)
    assert ex.req.kind == 'replan' and ex.phase == Phase.MOVING
    cmds = ex.on_path_planned(t + 2.4, cmds[0].request_id, True, PATH, 4.0)
    assert [type(c) for c in cmds] == [FollowPath] and ex.goal.hold is None
    assert ex.progress.iteration == 1                           # the same goal, no new one


def _feed(ex, now, xy=(0.0, 0.0)):
    for name in ('scan', 'map', 'map_to_odom'):
        getattr(ex, 'on_' + name)(now)
    ex.on_odom(now, xy)
    ex.on_pose(now, xy, 0.0)


def test_waiting_for_a_person_is_not_counted_as_no_progress():
    # a person standing in the way for 40 s (> progress_timeout_s, 30 s): the goal stays
    ex, t, _ = following_explorer(guard_clear_s=0.5, guard_wait_s=60.0)
    ex.on_path_obstructed(t + 1.0, (1.1, 0.0), 0.6)
    for now in np.arange(t + 2.0, t + 41.0, 1.0):
        _feed(ex, now)
        ex.on_path_obstructed(now, (1.1, 0.0), 0.6)
        assert ex.tick(now) == []
    _feed(ex, t + 41.0)
    ex.on_path_clear(t + 41.0)
    cmds = ex.on_path_clear(t + 41.6)
    follow = next(c for c in ex.on_path_planned(t + 41.7, cmds[0].request_id, True, PATH, 4.0)
                  if isinstance(c, FollowPath))
    ex.on_follow_feedback(t + 41.8, follow.request_id, True)
    for now in (t + 42.0, t + 45.0):                 # driving again, not yet any closer
        _feed(ex, now)
        assert not any(isinstance(c, CancelFollow) for c in ex.tick(now)), ex.message
    assert ex.progress.goals_failed == 0 and ex.phase == Phase.MOVING
    for now in np.arange(t + 46.0, t + 80.0, 1.0):   # then truly stuck: it still ends
        _feed(ex, now)
        ex.tick(now)
    assert ex.progress.goals_failed == 1 and 'no progress' in ex.message


def test_still_obstructed_it_plans_anyway_then_gives_the_goal_up():
    ex, t, _ = following_explorer(guard_wait_s=2.0, max_replans_per_goal=1)
    ex.on_path_obstructed(t + 1.0, (1.1, 0.0), 0.6)
    ex.on_odom(t + 2.0, (0.0, 0.0))
    ex.on_scan(t + 2.0)
    ex.on_pose(t + 2.0, (0.0, 0.0), 0.0)
    assert ex.tick(t + 2.0) == []
    for now in (t + 2.5, t + 3.0):
        for name in ('scan', 'map', 'map_to_odom'):
            getattr(ex, 'on_' + name)(now)
        ex.on_odom(now, (0.0, 0.0))
        ex.on_pose(now, (0.0, 0.0), 0.0)
    cmds = ex.tick(t + 3.0)
    assert [type(c) for c in cmds] == [PlanPath] and 'still obstructed' in ex.message
    follow = next(c for c in ex.on_path_planned(t + 3.1, cmds[0].request_id, True, PATH, 4.0)
                  if isinstance(c, FollowPath))
    ex.on_path_obstructed(t + 3.5, (1.1, 0.0), 0.6)             # the same person again
    for name in ('scan', 'map', 'map_to_odom'):
        getattr(ex, 'on_' + name)(t + 5.6)
    ex.on_odom(t + 5.6, (0.0, 0.0))
    ex.on_pose(t + 5.6, (0.0, 0.0), 0.0)
    cmds = ex.tick(t + 5.6)                                     # budget spent: goal failed
    assert ex.phase == Phase.SETTLING and ex.progress.goals_failed == 1
    assert follow.request_id != ex.req.follow_id


def test_the_guard_off_never_stops_the_base():
    ex, t, _ = following_explorer(scan_guard=False)
    assert not ex.guarding
    assert ex.on_path_obstructed(t + 1.0, (1.1, 0.0), 0.6) == []


def test_scan_commands_turn_one_scan_into_a_stop():
    ex, t, follow = following_explorer()
    angles = np.radians(np.arange(-180.0, 180.0, 0.5))
    ranges = np.full(len(angles), np.inf)
    assert scan_commands(ex, PATH, ranges, angles, None, t + 0.2) == []
    ranges[np.abs(angles) < 0.15] = 0.9                         # a person 0.9 m ahead
    cmds = scan_commands(ex, PATH, ranges, angles, None, t + 0.4)
    assert cmds == [CancelFollow()] and ex.goal.hold is not None
    assert scan_commands(ex, None, ranges, angles, None, t + 0.6) == []


def test_things_on_free_cells_are_remembered_new_walls_on_unknown_ones_are_not():
    data, res, origin = wall_map()
    data[:, 60:] = -1                                  # x >= 2.5 m not seen yet
    recent = RecentObstacles(keep_s=10.0)
    walker = disc(1.5, -0.7)                           # beside the corridor, on free cells
    new_wall = np.column_stack([np.full(20, 2.8), np.linspace(-0.9, -0.3, 20)])
    assert find_obstruction(PATH, (0.5, 0.0), np.vstack([walker, new_wall]), HALF_M, AHEAD_M,
                            (data, res, origin), recent=recent, now=1.0) is None
    assert recent.contains(walker, 1.0).all() and not recent.contains(new_wall, 1.0).any()
    # the walker mapped where it stood (a ghost) is still not explained by the map
    for x, y in walker:
        data[int((y - origin[1]) / res), int((x - origin[0]) / res)] = 100
    assert explained_by_map(walker, data, res, origin, 0.1).all()
    assert recent.contains(walker, 2.0).all() and not recent.contains(walker, 11.5).any()


def test_a_wall_mapped_late_is_forgotten_after_keep_s():
    data, res, origin = wall_map()
    data[27, :] = 0                                    # the wall not in the map yet
    wall = np.column_stack([np.linspace(0.6, 1.4, 30), np.full(30, 0.36)])
    recent = RecentObstacles(keep_s=10.0)
    grid = (data, res, origin)
    assert find_obstruction(PATH, (0.5, 0.0), wall, HALF_M, AHEAD_M, grid, recent=recent,
                            now=1.0) is not None
    data[27, :] = 100                                  # SLAM maps it
    for now in (2.0, 6.0, 10.0):                       # still remembered, not refreshed
        assert find_obstruction(PATH, (0.5, 0.0), wall, HALF_M, AHEAD_M, grid, recent=recent,
                                now=now) is not None
    assert find_obstruction(PATH, (0.5, 0.0), wall, HALF_M, AHEAD_M, grid, recent=recent,
                            now=11.5) is None


def feed(ex, now):
    """Keep every input fresh at now (no pause)."""
    for name in ('scan', 'map', 'map_to_odom'):
        getattr(ex, 'on_' + name)(now)
    ex.on_odom(now, (2.0, 0.0))
    ex.on_pose(now, (2.0, 0.0), 0.0)


def test_people_in_the_way_home_do_not_use_up_the_home_attempts():
    ex = Explorer(ExplorerConfig(map_settle_s=0.0, map_wait_s=0.0, guard_wait_s=1.0,
                                 max_replans_per_goal=0, home_retry_s=1.0))
    ex.start(0.0, home_xy=(0.0, 0.0))
    feed(ex, 0.0)
    cmds = ex.tick(0.0) + ex.tick(0.0)
    select = next(c for c in cmds if type(c).__name__ == 'SelectGoal')
    plan = next(c for c in ex.on_goal_selected(0.0, select.request_id, True, True, (0, 0))
                if isinstance(c, PlanPath))
    assert ex.phase == Phase.RETURNING_HOME and ex.home.attempts == 1
    t = 0.0
    for round_ in range(ex.config.max_home_attempts + 1):
        cmds = ex.on_path_planned(t, plan.request_id, True, PATH[::-1] * [0.4, 0], 2.0)
        assert any(isinstance(c, FollowPath) for c in cmds)
        assert ex.on_path_obstructed(t + 0.2, (1.5, 0.0), 0.5) == [CancelFollow()]
        t += 1.5
        feed(ex, t)
        assert ex.tick(t) == []                       # waits home_retry_s, no attempt spent
        t += 1.5
        feed(ex, t)
        plan = next(c for c in ex.tick(t) if isinstance(c, PlanPath))
        spent = ex.home.attempts - 1
        assert spent == (0 if round_ < ex.config.max_home_attempts else 1)
    assert ex.home.waits == ex.config.max_home_attempts and ex.phase == Phase.RETURNING_HOME


def test_a_short_first_step_of_the_path_does_not_turn_the_corridor_round():
    # the planner's first step from the start cell: 3 cm down, then the path goes along +x
    path = np.array([[0.0, 0.0], [0.0, -0.03], [0.6, -0.1], [2.0, -0.1]])
    person = disc(0.4, 0.3)                            # 0.2 m ahead, beside the path
    assert find_obstruction(path, (0.0, 0.0), person, HALF_M, AHEAD_M) is not None
    behind = disc(-0.45, 0.0)
    assert find_obstruction(path, (0.0, 0.0), behind, HALF_M, AHEAD_M) is None


def test_something_that_never_moves_is_not_remembered_for_good():
    recent = RecentObstacles(keep_s=10.0)
    spot = np.array([[1.0, 1.0]])
    for now in np.arange(0.0, 29.0, 0.2):             # seen so in every scan for 29 s
        recent.add(spot, now)
        assert recent.contains(spot, now).all()
    recent.add(spot, 30.2)
    assert not recent.contains(spot, 30.2).any()      # MAX_AGE x keep_s after the first


# ---- the fast versions against the cell-by-cell ones they replaced ------------------------

def _explained_cell_by_cell(points, data, resolution, origin_xy, near_m, occupied=65):
    pts = np.asarray(points, float).reshape(-1, 2)
    out = np.zeros(len(pts), bool)
    h, w = data.shape
    col = np.floor((pts[:, 0] - origin_xy[0]) / resolution).astype(np.int64)
    row = np.floor((pts[:, 1] - origin_xy[1]) / resolution).astype(np.int64)
    m = int(math.ceil(max(near_m, 0.0) / resolution))
    for dy in range(-m, m + 1):
        for dx in range(-m, m + 1):
            if (max(abs(dx), abs(dy)) - 1) * resolution > near_m and (dx or dy):
                continue
            r, c = row + dy, col + dx
            ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            hit = np.zeros(len(pts), bool)
            hit[ok] = data[r[ok], c[ok]] >= occupied
            out |= hit
    return out


def _contains_one_by_one(recent, points, now):
    keys = recent._keys(points)
    never = (-math.inf, -math.inf)
    return np.array([any(recent._live(recent.cells.get((ix + dx, iy + dy), never), now)
                         for dx in (-1, 0, 1) for dy in (-1, 0, 1))
                     for ix, iy in keys.tolist()], bool).reshape(len(keys))


@pytest.mark.parametrize('seed', range(6))
def test_explained_by_map_equals_the_cell_by_cell_test(seed):
    rng = np.random.default_rng(seed)
    h, w = rng.integers(5, 60, size=2)
    data = rng.choice([-1, 0, 100, 70, 30], size=(h, w), p=[0.3, 0.5, 0.1, 0.05, 0.05])
    data = data.astype(np.int8)
    res, origin = float(rng.choice([0.05, 0.1, 0.07])), tuple(rng.uniform(-2, 2, 2))
    # points on, around and far off the grid
    pts = np.column_stack([rng.uniform(origin[0] - 1, origin[0] + w * res + 1, 400),
                           rng.uniform(origin[1] - 1, origin[1] + h * res + 1, 400)])
    for near_m in (0.0, 0.04, 0.1, 0.2, 0.33):
        assert np.array_equal(explained_by_map(pts, data, res, origin, near_m),
                              _explained_cell_by_cell(pts, data, res, origin, near_m))
    far = pts + 100.0
    assert not explained_by_map(far, data, res, origin, 0.2).any()


@pytest.mark.parametrize('seed', range(4))
def test_recent_contains_equals_the_one_by_one_lookup(seed):
    rng = np.random.default_rng(seed)
    recent = RecentObstacles(cell_m=0.05, keep_s=2.0)
    for t in range(12):
        recent.add(rng.uniform(-1, 1, size=(rng.integers(0, 30), 2)), float(t) * 0.5)
    pts = rng.uniform(-1.2, 1.2, size=(500, 2))
    for now in (5.5, 6.0, 7.0, 9.0, 30.0):
        assert np.array_equal(recent.contains(pts, now), _contains_one_by_one(recent, pts, now))
    assert recent.contains(np.zeros((0, 2)), 5.5).shape == (0,)

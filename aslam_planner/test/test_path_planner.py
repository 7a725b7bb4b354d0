"""PathPlanner on maps: clearance along paths, tolerance, start escape, unknown policies."""



import numpy as np  # noqa: E402
import pytest  # noqa: E402

from aslam_common.grid import GridGeometry  # noqa: E402
from aslam_planner.core.costmap import CostmapConfig  # noqa: E402
from aslam_planner.core.path_planner import PathPlanner, PlannerConfig  # noqa: E402

RES = 0.05
ORIGIN = (-1.0, -2.0)


def office():
    """Return a 6 x 4 m two-room map: a wall at x = 2 m with a 0.8 m door, unknown strip."""
    g = np.zeros((80, 120), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 1
    g[:, 60] = 1
    g[30:46, 60] = 0                  # door: y from -0.5 to 0.3 m
    g[60:79, 90:119] = -1             # unknown corner
    return g


def planner(**costmap):
    p = PathPlanner(PlannerConfig(CostmapConfig(**costmap)))
    grid = office()
    p.set_map(grid, GridGeometry(RES, ORIGIN, grid.shape))
    return p, grid


def min_clearance_m(grid, xy):
    """Return the least distance [m] from points sampled along polyline xy to an occupied cell."""
    occupied = (np.argwhere(grid == 1) + 0.5) * RES + np.array([ORIGIN[1], ORIGIN[0]])
    pts = np.concatenate([np.linspace(a, b, 50) for a, b in zip(xy[:-1], xy[1:])])
    d = np.hypot(pts[:, None, 0] - occupied[None, :, 1], pts[:, None, 1] - occupied[None, :, 0])
    return d.min()


def test_path_through_the_door_keeps_clearance():
    p, grid = planner(robot_radius_m=0.25, inflation_margin_m=0.05)
    result = p.plan((0.0, -1.0), (4.0, 0.5))
    assert result.success, result.message
    assert tuple(result.xy[0]) == (0.0, -1.0) and tuple(result.xy[-1]) == (4.0, 0.5)
    assert 3 <= len(result.xy) <= 6                     # corners only
    assert result.length_m >= np.hypot(4.0, 1.5)
    assert min_clearance_m(grid, result.xy) >= 0.25    # the robot never touches a wall
    assert result.compute_time_s > 0


def test_too_narrow_door_fails_clearly():
    p, _ = planner(robot_radius_m=0.45)
    result = p.plan((0.0, -1.0), (4.0, 0.5))
    assert not result.success and 'unreachable' in result.message


def test_escape_plans_with_the_robot_radius_alone_where_the_margin_closes_the_door():
    p, grid = planner(robot_radius_m=0.38, inflation_margin_m=0.06)
    assert not p.plan((0.0, -1.0), (4.0, 0.5)).success
    result = p.plan((0.0, -1.0), (4.0, 0.5), escape=True)
    assert result.success, result.message
    assert min_clearance_m(grid, result.xy) >= 0.38 - 1e-6   # the robot still fits
    assert not p.plan((0.0, -1.0), (4.0, 0.5)).success      # the default is unchanged


def test_goal_tolerance_and_lethal_goal():
    p, _ = planner()
    wall_goal = (2.0 + 0.5 * RES, 1.0)                 # on the wall cell
    assert not p.plan((0.0, -1.0), wall_goal).success
    near = p.plan((0.0, -1.0), wall_goal, goal_tolerance_m=0.5)
    assert near.success and np.hypot(*(near.xy[-1] - wall_goal)) <= 0.5
    outside = p.plan((0.0, -1.0), (10.0, 0.0), goal_tolerance_m=0.5)
    assert not outside.success and 'goal' in outside.message


def test_start_grazing_a_wall_escapes():
    p, _ = planner()
    start = (1.85, -1.0)                               # 0.15 m from the wall: in the inflation
    result = p.plan(start, (0.5, -1.0))
    assert result.success and tuple(result.xy[0]) == start
    inside = p.plan((2.0 + 0.5 * RES, -1.5), (0.5, -1.0))
    assert inside.success                              # even from a wall cell (map noise)


def test_unknown_policies():
    p, _ = planner()
    into_unknown = (4.5, 1.5)                          # inside the unknown corner
    assert not p.plan((0.0, -1.0), into_unknown).success                  # lethal (default)
    assert p.plan((0.0, -1.0), into_unknown, unknown_policy='costly').success
    free = p.plan((0.0, -1.0), into_unknown, unknown_policy='free')
    assert free.success
    bad = p.plan((0.0, -1.0), into_unknown, unknown_policy='maybe')
    assert not bad.success and 'unknown_policy' in bad.message


def test_no_map_and_bad_input():
    p = PathPlanner()
    assert p.plan((0, 0), (1, 1)).message == 'no map yet'
    p, _ = planner()
    assert not p.plan((np.nan, 0.0), (1.0, 1.0)).success
    assert not p.plan((-5.0, 0.0), (1.0, 1.0)).success
    assert p.reachable((0.5, 0.5), (0.0, -1.0))


def test_waypoint_spacing():
    p = PathPlanner(PlannerConfig(waypoint_spacing_m=0.2))
    grid = office()
    p.set_map(grid, GridGeometry(RES, ORIGIN, grid.shape))
    result = p.plan((0.0, -1.0), (4.0, 0.5))
    assert np.hypot(*np.diff(result.xy, axis=0).T).max() <= 0.2 + 1e-9
    with pytest.raises(ValueError, match='waypoint_spacing_m'):
        PlannerConfig(waypoint_spacing_m=-1.0).validate()

"""Narrow passages: lethal only at robot radius + safety, paths centred by the wall cost.

The shipped configuration (aslam_bringup/config) is what these tests hold to account: the old
hard margin (0.25 + 0.18 m) closed 0.6 m doors; the wall cost, not the margin, keeps the path
off walls.
"""

import dataclasses
import pathlib

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
from scipy import ndimage
import yaml

from aslam_common.grid import GridGeometry
from aslam_planner.core.astar import plan
from aslam_planner.core.costmap import CostmapConfig, build_costmap
from aslam_planner.core.path_planner import PathPlanner, PlannerConfig
from aslam_planner.core.smoothing import line_cells, shortcut

RES = 0.05
CONFIG = pathlib.Path(__file__).resolve().parents[2] / 'aslam_bringup' / 'config'
UP = 5                                  # supersampling of the exact surface distance


def shipped(node):
    """Return the ros__parameters a node gets from the shipped robot.yaml, then its own YAML."""
    params = {}
    for name, section in (('robot', '/**'), (node, node)):
        doc = yaml.safe_load((CONFIG / f'{name}.yaml').read_text())
        params.update(doc[section]['ros__parameters'] or {})
    return params


def planner_params():
    """Return the planner's costmap and smoothing settings: code defaults, then shipped YAML."""
    return {**dataclasses.asdict(CostmapConfig()), 'smoothing': PlannerConfig().smoothing,
            **shipped('planner')}


def shipped_planner():
    p = planner_params()
    costmap = CostmapConfig(p['robot_radius_m'], p['inflation_margin_m'], p['unknown_policy'],
                            wall_cost_weight=p['wall_cost_weight'],
                            wall_cost_distance_m=p['wall_cost_distance_m'])
    return PathPlanner(PlannerConfig(costmap, smoothing=p['smoothing']))


def surface_clearance_m(grid, xy):
    """Return the exact distance [m] from points along polyline xy to the occupied squares."""
    occupied = np.kron(grid == 1, np.ones((UP, UP), bool))
    dist = ndimage.distance_transform_edt(~occupied) * RES / UP
    pts = np.concatenate([np.linspace(a, b, max(2, int(np.hypot(*(b - a)) / 0.005)))
                          for a, b in zip(xy[:-1], xy[1:])])
    ix = np.floor(pts[:, 0] / RES * UP).astype(int)
    iy = np.floor(pts[:, 1] / RES * UP).astype(int)
    return dist[iy, ix]


def door_world(gap_m=0.6, thickness_cells=1):
    """Return a 4 x 3 m room split at x = 2 m by a wall with one door of gap_m (edge to edge)."""
    g = np.zeros((60, 80), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 1
    g[:, 40:40 + thickness_cells] = 1
    cells = int(round(gap_m / RES))
    g[25:25 + cells, 40:40 + thickness_cells] = 0     # door from y = 1.25 m
    return g, 1.25 + gap_m / 2


def test_shipped_lethal_radius_is_radius_plus_small_safety():
    planner, frontier = planner_params(), shipped('frontier')
    assert planner['robot_radius_m'] == frontier['robot_radius_m']
    assert planner['inflation_margin_m'] == frontier['inflation_margin_m']   # same lethal radius
    assert 0.0 < planner['inflation_margin_m'] <= 0.05
    assert planner['wall_cost_weight'] > 0.0 and planner['wall_cost_distance_m'] >= 0.3


def test_shipped_config_passes_doors_through_their_middle():
    for gap, thickness in ((0.6, 1), (0.6, 4), (0.9, 4)):   # thin doors, short passages
        grid, door_y = door_world(gap, thickness)
        p = shipped_planner()
        p.set_map(grid, GridGeometry(RES, (0.0, 0.0), grid.shape))
        result = p.plan((1.0, 0.8), (3.0, 2.2))
        assert result.success, result.message
        clear = surface_clearance_m(grid, result.xy)
        assert clear.min() >= 0.25                          # the robot never touches a wall
        pts = np.concatenate([np.linspace(a, b, 200) for a, b in zip(result.xy[:-1],
                                                                     result.xy[1:])])
        in_door = pts[(pts[:, 0] > 2.0) & (pts[:, 0] < 2.0 + thickness * RES)]
        assert np.abs(in_door[:, 1] - door_y).max() <= RES    # centred (0.9 m: +-0.15 free)


def test_too_narrow_door_stays_closed():
    grid, _ = door_world(0.5)
    p = shipped_planner()
    p.set_map(grid, GridGeometry(RES, (0.0, 0.0), grid.shape))
    assert not p.plan((1.0, 0.8), (3.0, 2.2)).success


def test_path_keeps_off_walls_where_there_is_room():
    grid = np.zeros((50, 160), np.int8)                 # a 2.4 m wide, 8 m long hall
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    p = shipped_planner()
    p.set_map(grid, GridGeometry(RES, (0.0, 0.0), grid.shape))
    result = p.plan((0.5, 0.45), (7.5, 0.45))            # both ends 0.4 m from the wall
    assert result.success
    xy = result.xy
    pts = np.concatenate([np.linspace(a, b, 100) for a, b in zip(xy[:-1], xy[1:])])
    middle = pts[(pts[:, 0] > 2.0) & (pts[:, 0] < 6.0)]
    preferred = p.config.costmap.preferred_clearance_m
    # the wall's face is at y = 0.05 m; integer costs round the last 0.05 m of wall cost away
    assert (middle[:, 1] - 0.05 >= preferred - 2 * RES).all()


def test_goal_next_to_a_wall_moves_to_room_within_tolerance():
    grid, _ = door_world(0.6)
    p = shipped_planner()
    p.set_map(grid, GridGeometry(RES, (0.0, 0.0), grid.shape))
    goal = (1.0, 0.36)                                   # 0.31 m from the lower wall's face
    moved = p.plan((1.0, 1.5), goal, goal_tolerance_m=0.25)
    assert moved.success and np.hypot(*(moved.xy[-1] - goal)) <= 0.25
    assert moved.xy[-1][1] > goal[1] + 0.1               # away from the wall
    exact = p.plan((1.0, 1.5), goal)                     # no tolerance: exactly there
    assert exact.success and tuple(exact.xy[-1]) == goal


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_shortcut_never_cuts_closer_to_walls_than_the_astar_path(seed):
    rng = np.random.default_rng(seed)
    grid = np.zeros((60, 60), np.int8)
    for _ in range(6):                                   # wall segments with ends to round
        y, x = rng.integers(5, 55, size=2)
        length = int(rng.integers(5, 25))
        if rng.random() < 0.5:
            grid[y, x:x + length] = 1
        else:
            grid[y:y + length, x] = 1
    config = CostmapConfig(robot_radius_m=0.1, inflation_margin_m=0.02)
    cm = build_costmap(grid, GridGeometry(RES, (0.0, 0.0), grid.shape), config)
    free = np.argwhere(cm.cost > 0)
    start, goal = free[rng.integers(len(free), size=2)]
    found = plan(cm.cost, start, goal)
    if found is None:
        return
    cells = found.cells
    kept = shortcut(cm.cost, cells, 0.02, cm.clearance, config.preferred_clearance_m)
    assert kept[0] == 0 and kept[-1] == len(cells) - 1
    along = np.minimum(cm.clearance[cells[:, 0], cells[:, 1]], config.preferred_clearance_m)
    for i, j in zip(kept[:-1], kept[1:]):
        if j > i + 1:
            line = line_cells(cells[i], cells[j])
            assert cm.clearance[line[:, 0], line[:, 1]].min() >= along[i:j + 1].min()


def test_frontier_goal_steps_back_from_the_unknown():
    grid, _ = door_world(0.6)
    grid[:, 60:79] = -1                                  # the right room's far half unseen
    p = shipped_planner()
    p.set_map(grid, GridGeometry(RES, (0.0, 0.0), grid.shape))
    goal = (2.95, 1.5)                                   # 0.05 m from the unknown at x = 3 m
    result = p.plan((1.0, 1.5), goal, goal_tolerance_m=0.25)
    assert result.success and np.hypot(*(result.xy[-1] - goal)) <= 0.25
    assert result.xy[-1][0] <= 3.0 - 0.19                # backed off by ~the tolerance
    keep = PathPlanner(PlannerConfig(p.config.costmap, goals_avoid_unknown=False))
    keep.set_map(grid, GridGeometry(RES, (0.0, 0.0), grid.shape))
    near = keep.plan((1.0, 1.5), goal, goal_tolerance_m=0.25)
    assert near.success and np.hypot(*(near.xy[-1] - goal)) <= RES     # room enough: stays

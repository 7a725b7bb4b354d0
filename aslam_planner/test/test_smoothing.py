"""Shortcutting keeps segments on traversable cells and no costlier; waypoint spacing."""



from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
import numpy as np  # noqa: E402

from aslam_common.grid import GridGeometry  # noqa: E402
from aslam_planner.core.astar import plan  # noqa: E402
from aslam_planner.core.costmap import CostmapConfig, build_costmap  # noqa: E402
from aslam_planner.core.smoothing import (  # noqa: E402
    path_length_m,
    segment_cells,
    segment_cost,
    shortcut,
    space_waypoints,
)


def test_open_grid_path_becomes_one_segment():
    cost = np.full((30, 30), 10, np.int32)
    found = plan(cost, (2, 3), (25, 17))
    corners = shortcut(cost, found.cells)
    assert corners.tolist() == [0, len(found.cells) - 1]


def test_l_corridor_keeps_the_corner_and_stays_inside():
    cost = np.zeros((30, 30), np.int32)
    cost[2:6, 2:28] = 10
    cost[2:28, 22:28] = 10
    found = plan(cost, (3, 3), (26, 24))
    corners = found.cells[shortcut(cost, found.cells)]
    assert 3 <= len(corners) < len(found.cells) // 4
    for a, b in zip(corners[:-1], corners[1:]):
        cells = segment_cells(a, b)
        assert (cost[cells[:, 0], cells[:, 1]] > 0).all()


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_shortcut_segments_are_clear_and_not_much_costlier(seed):
    rng = np.random.default_rng(seed)
    grid = np.zeros((40, 40), np.int8)
    grid[rng.random((40, 40)) < 0.03] = 1                # scattered obstacles
    cost = build_costmap(grid, GridGeometry(0.05, (0.0, 0.0), grid.shape),
                         CostmapConfig(robot_radius_m=0.05, inflation_margin_m=0.0)).cost
    free = np.argwhere(cost > 0)
    start, goal = free[rng.integers(len(free), size=2)]
    found = plan(cost, start, goal)
    if found is None:
        return
    kept = shortcut(cost, found.cells, tolerance=0.02)
    assert kept[0] == 0 and kept[-1] == len(found.cells) - 1 and (np.diff(kept) > 0).all()
    for i, j in zip(kept[:-1], kept[1:]):
        cells = segment_cells(found.cells[i], found.cells[j])
        assert j == i + 1 or (cost[cells[:, 0], cells[:, 1]] > 0).all()
    total = sum(segment_cost(cost, found.cells[i], found.cells[j])
                for i, j in zip(kept[:-1], kept[1:]))
    assert total <= found.cost * 1.02 + 1e-6


def test_space_waypoints():
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.25]])
    assert space_waypoints(xy, 0.0) is xy or np.array_equal(space_waypoints(xy, 0.0), xy)
    spaced = space_waypoints(xy, 0.3)
    steps = np.hypot(*np.diff(spaced, axis=0).T)
    assert steps.max() <= 0.3 + 1e-9 and len(spaced) == 1 + 4 + 1
    assert path_length_m(spaced) == path_length_m(xy) == 1.25

"""A* returns Dijkstra's optimal cost on random grids; blocked, unreachable and trivial cases."""



from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
import numpy as np  # noqa: E402

from aslam_common.grid import GridGeometry  # noqa: E402
from aslam_planner.core.astar import CARDINAL, DIAGONAL, GridAStar, path_cost, plan  # noqa: E402
from aslam_planner.core.costmap import CostmapConfig, build_costmap  # noqa: E402
from aslam_planner.core.dijkstra import dijkstra_cost, grid_graph  # noqa: E402


def random_grid(seed, h, w, blocked):
    rng = np.random.default_rng(seed)
    cost = rng.integers(1, 7, size=(h, w)).astype(np.int32) * 10
    cost[rng.random((h, w)) < blocked] = 0
    return cost, rng


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 30), st.integers(3, 30), st.floats(0.0, 0.45))
def test_astar_cost_equals_dijkstra(seed, h, w, blocked):
    cost, rng = random_grid(seed, h, w, blocked)
    search, graph = GridAStar(cost), grid_graph(cost)
    for _ in range(4):   # one GridAStar reused: the reset between searches must be complete
        start = (int(rng.integers(h)), int(rng.integers(w)))
        goal = (int(rng.integers(h)), int(rng.integers(w)))
        result = search.plan(start, goal)
        best = dijkstra_cost(cost, start, goal, graph)
        if start == goal and cost[goal] > 0:
            assert result.cost == 0
        elif not np.isfinite(best) or cost[goal] <= 0:
            assert result is None
        else:
            assert result is not None and result.cost == best
            cells = result.cells
            assert tuple(cells[0]) == start and tuple(cells[-1]) == goal
            assert (np.abs(np.diff(cells, axis=0)).max(axis=1) == 1).all()  # 8-connected steps
            assert (cost[cells[1:, 0], cells[1:, 1]] > 0).all()
            assert path_cost(cost, cells) == result.cost


def test_open_grid_cost_is_octile():
    cost = np.full((20, 30), 10, np.int32)
    result = plan(cost, (0, 0), (5, 12))
    assert result.cost == 10 * (5 * DIAGONAL + 7 * CARDINAL)


def test_blocked_goal_wall_and_outside():
    cost = np.full((10, 10), 10, np.int32)
    cost[:, 5] = 0
    assert plan(cost, (0, 0), (0, 9)) is None        # wall splits the grid
    assert plan(cost, (0, 0), (0, 5)) is None        # goal on a blocked cell
    assert plan(cost, (0, 0), (10, 0)) is None       # goal outside
    assert plan(cost, (-1, 0), (1, 1)) is None       # start outside
    cost[9, 5] = 10
    detour = plan(cost, (0, 0), (0, 9))
    assert detour is not None and tuple(detour.cells[9]) == (9, 5)


def test_start_on_blocked_cell_leaves_it():
    cost = np.full((5, 5), 10, np.int32)
    cost[2, 2] = 0
    result = plan(cost, (2, 2), (2, 4))
    assert result is not None and result.cost == 2 * CARDINAL * 10


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000))
def test_astar_cost_equals_dijkstra_on_wall_cost_grids(seed):
    """The costmap's steep wall cost (up to 1 + weight near walls) keeps A* optimal."""
    rng = np.random.default_rng(seed)
    grid = np.zeros((30, 40), np.int8)
    grid[rng.random(grid.shape) < 0.04] = 1
    cost = build_costmap(grid, GridGeometry(0.05, (0.0, 0.0), grid.shape),
                         CostmapConfig(robot_radius_m=0.05, inflation_margin_m=0.02)).cost
    assert len(np.unique(cost[cost > 0])) > 5          # many distinct wall-cost levels
    search, graph = GridAStar(cost), grid_graph(cost)
    free = np.argwhere(cost > 0)
    for _ in range(3):
        start, goal = (tuple(int(v) for v in free[rng.integers(len(free))]) for _ in range(2))
        result = search.plan(start, goal)
        best = dijkstra_cost(cost, start, goal, graph)
        if not np.isfinite(best):
            assert result is None
        else:
            assert result is not None and result.cost == best

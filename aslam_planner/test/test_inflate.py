"""Inflation by the robot radius and the wall-distance cost of the costmap."""



import numpy as np  # noqa: E402
import pytest  # noqa: E402

from aslam_common.grid import GridGeometry, ternary_grid  # noqa: E402
from aslam_planner.core.costmap import COST_SCALE, CostmapConfig, build_costmap  # noqa: E402
from aslam_planner.core.inflate import clearance_m, inflate  # noqa: E402

RES = 0.05


def test_ternary_thresholds():
    data = np.array([-1, 0, 25, 26, 64, 65, 100, 50])
    assert ternary_grid(data).tolist() == [-1, 0, 0, -1, -1, 1, 1, -1]
    assert ternary_grid(data, occupied_thresh=50, free_thresh=10).tolist() == \
        [-1, 0, -1, -1, 1, 1, 1, 1]


def test_clearance_and_lethal_radius():
    grid = np.zeros((21, 21), np.int8)
    grid[10, 10] = 1
    clear = clearance_m(grid, RES)
    assert clear[10, 10] == 0 and clear[10, 15] == pytest.approx(0.25)
    assert clear[13, 14] == pytest.approx(0.25)
    lethal = inflate(grid, RES, 0.25)
    assert lethal[10, 14] and not lethal[10, 15] and not lethal[13, 14]
    assert lethal.sum() == sum(1 for i in range(21) for j in range(21)
                               if (i - 10) ** 2 + (j - 10) ** 2 < 25)
    assert inflate(grid, RES, 0.0)[10, 10]   # an occupied cell is lethal at any radius
    assert np.isinf(clearance_m(np.zeros((3, 3), np.int8), RES)).all()


def test_costmap_policies_and_wall_cost():
    grid = np.zeros((40, 40), np.int8)
    grid[:, 0] = 1
    grid[:, 30:] = -1
    geo = GridGeometry(RES, (0.0, 0.0), grid.shape)
    config = CostmapConfig(robot_radius_m=0.2, inflation_margin_m=0.05, wall_cost_weight=4.0,
                           wall_cost_distance_m=0.5, unknown_policy='lethal')
    cm = build_costmap(grid, geo, config)
    assert (cm.cost[:, :5] == 0).all() and (cm.cost[:, 5] > 0).all()   # 0.25 m: first free
    assert cm.cost[0, 5] == COST_SCALE * 5                              # 1 + weight at the edge
    assert cm.cost[0, 15] == COST_SCALE                                 # 0.75 m: no wall cost
    assert (np.diff(cm.cost[0, 5:16]) <= 0).all()                       # decays off the wall
    assert (cm.cost[:, 30:] == 0).all()
    free = build_costmap(grid, geo, CostmapConfig(unknown_policy='free'))
    assert (free.cost[:, 30:] == COST_SCALE).all()
    costly = build_costmap(grid, geo, CostmapConfig(unknown_policy='costly', unknown_cost=9.0))
    assert (costly.cost[:, 30:] == 10 * COST_SCALE).all()
    assert cm.connected((5, 5), (39, 29)) and not cm.connected((5, 5), (5, 35))


def test_bad_config_names_parameter():
    with pytest.raises(ValueError, match='unknown_policy'):
        CostmapConfig(unknown_policy='maybe').validate()
    with pytest.raises(ValueError, match='robot_radius_m'):
        CostmapConfig(robot_radius_m=-0.1).validate()

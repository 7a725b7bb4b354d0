"""The check that the rest of the followed path crosses a lethal cell of the latest map."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_explorer.core.blocked import (
    first_blocked_point,
    remaining_path,
    sample_polyline,
)

RES = 0.05
LETHAL_M = 0.25 + 0.04          # the planner's defaults: robot radius + inflation margin
PATH = [(0.5, 1.5), (1.5, 1.5), (2.5, 1.5)]


def free_map(size_m=3.0):
    n = int(round(size_m / RES))
    return np.zeros((n, n), np.int8)


def wall_at_y(data, y_m, x0_m, x1_m):
    """Mark occupied (100) the row of cells at y_m between x0_m and x1_m."""
    iy = int(y_m / RES)
    data[iy, int(x0_m / RES):int(x1_m / RES)] = 100
    return data


def check(data, robot_xy=(0.5, 1.5), path=PATH):
    return first_blocked_point(path, robot_xy, data, RES, (0.0, 0.0), LETHAL_M)


def test_a_path_clear_on_the_old_map_is_blocked_by_a_newly_mapped_wall():
    old = free_map()
    assert check(old) is None                                   # planned on this: clear
    new = wall_at_y(old.copy(), 1.5 + 0.15, 1.2, 1.8)           # wall 0.15 m beside the path
    where = check(new)
    assert where is not None
    assert where[1] == pytest.approx(1.5) and 0.85 < where[0] < 1.2  # where it enters


def test_a_wall_beyond_the_lethal_radius_leaves_the_path_clear():
    new = wall_at_y(free_map(), 1.5 + 0.45, 0.0, 3.0)           # 0.45 m away > 0.29 m + cells
    assert check(new) is None


def test_unknown_cells_and_points_outside_the_map_are_not_lethal():
    data = free_map()
    data[:, 40:] = -1                                           # the end of the path unknown
    assert check(data) is None
    assert check(free_map(), path=[(0.5, 1.5), (5.0, 1.5)]) is None


def test_the_part_behind_the_robot_is_not_checked():
    data = wall_at_y(free_map(), 1.5 + 0.1, 1.0, 1.2)           # wall on the first leg
    assert check(data, robot_xy=(0.5, 1.5)) is not None
    assert check(data, robot_xy=(1.5, 1.5)) is None             # the robot has passed it


def test_lethal_cells_where_the_robot_already_is_do_not_count_only_a_wall_ahead():
    data = wall_at_y(free_map(), 1.5 + 0.2, 0.3, 0.7)           # the robot grazes this wall
    assert check(data) is None
    wall_at_y(data, 1.5 - 0.2, 2.0, 2.2)                        # and one ahead
    where = check(data)
    assert where is not None and where[0] > 1.6


def test_inside_the_inflation_a_path_leading_nearer_the_wall_is_blocked():
    # A wall mapped late, the robot already 0.25 m from it (inside the 0.29 m inflation):
    # the path ahead running on to 0.20 m from it must count (three_rooms: it ran into it).
    data = wall_at_y(free_map(), 1.5 + 0.25, 0.3, 0.8)
    assert check(data) is None                                  # beside it, as far as now
    wall_at_y(data, 1.5 + 0.2, 0.9, 1.3)                         # and nearer, ahead
    where = check(data)
    assert where is not None
    assert where[1] == pytest.approx(1.5) and 0.6 < where[0] < 1.0


def test_inside_the_inflation_a_path_leading_away_from_the_wall_is_clear():
    data = wall_at_y(free_map(), 1.5 + 0.2, 0.0, 3.0)            # grazing a long wall
    assert check(data, path=[(0.5, 1.5), (0.5, 0.5), (2.5, 0.5)]) is None
    assert check(data, path=[(0.5, 1.5), (2.5, 1.5)]) is None    # along it, no nearer


def test_remaining_path_starts_at_the_waypoint_nearest_the_robot():
    assert remaining_path(PATH, (1.4, 1.6)).tolist() == [[1.5, 1.5], [2.5, 1.5]]
    assert remaining_path([], (0.0, 0.0)).shape == (0, 2)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=6),
       st.floats(0.01, 0.5))
def test_samples_keep_the_ends_and_are_never_farther_apart_than_the_step(points, step):
    path = np.asarray(points, float)
    samples = sample_polyline(path, step)
    assert np.allclose(samples[0], path[0]) and np.allclose(samples[-1], path[-1])
    assert np.all(np.hypot(*np.diff(samples, axis=0).T) <= step + 1e-9)


def test_frontier_seen_counts_unknown_cells_near_the_candidate_in_the_aoi():
    from aslam_explorer.core.coverage import frontier_seen
    grid = np.zeros((40, 40), np.int8)
    grid[20, 29] = -1                                 # one unknown cell 0.9 m from (2.05, 2.05)
    at = (2.05, 2.05)
    assert frontier_seen(grid, 0.1, (0.0, 0.0), at, max_unknown=0) is False
    assert frontier_seen(grid, 0.1, (0.0, 0.0), at, radius_m=0.85, max_unknown=0)
    grid[:, 25:] = -1                                 # unknown from x = 2.5 m on: a frontier
    assert not frontier_seen(grid, 0.1, (0.0, 0.0), at)
    assert frontier_seen(grid, 0.1, (0.0, 0.0), at, aoi=(0.0, 2.45, 0.0, 4.0))  # none inside
    grid[:, 25:] = 0
    assert frontier_seen(grid, 0.1, (0.0, 0.0), at)
    # beyond the grid's extent counts as unknown (the map has not grown there)
    assert not frontier_seen(grid, 0.1, (0.0, 0.0), (3.85, 2.05))


def test_frontier_seen_ignores_unknown_cells_that_walls_enclose():
    from aslam_explorer.core.coverage import frontier_seen
    grid = np.zeros((40, 40), np.int8)
    grid[18:25, 26:33] = 100                          # a pot 0.6 m from the candidate...
    grid[19:24, 27:32] = -1                           # ... whose inside is never observed
    at = (2.05, 2.05)
    assert frontier_seen(grid, 0.1, (0.0, 0.0), at)   # 25 unknown cells, none on a frontier
    grid[21, 26] = 0                                  # a gap in its rim: 1 cell on a frontier
    assert frontier_seen(grid, 0.1, (0.0, 0.0), at, max_unknown=1)
    assert not frontier_seen(grid, 0.1, (0.0, 0.0), at, max_unknown=0)
    grid[18:25, 26:33] = 0                            # the rim gone: its unknown is open space
    grid[19:24, 27:32] = -1
    assert not frontier_seen(grid, 0.1, (0.0, 0.0), at)
    # values between the free and occupied thresholds are not free
    grid[18:25, 26:33] = 50
    grid[19:24, 27:32] = -1
    assert frontier_seen(grid, 0.1, (0.0, 0.0), at)

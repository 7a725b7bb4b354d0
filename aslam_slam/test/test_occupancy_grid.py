"""Occupancy grid: ray updates, growth keeping old cells aligned, ROS values, bounds."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_slam.core.occupancy_grid import GridConfig, OccupancyGrid


def _value_at(grid, values, x, y):
    ix, iy = grid.world_to_cell(x, y)
    return values[int(iy), int(ix)]


def test_one_ray_clears_its_cells_and_marks_the_hit():
    g = OccupancyGrid(GridConfig(resolution_m=0.1, hit_free_margin_m=0.0))
    g.integrate((0.05, 0.05), np.array([[2.05, 0.05]]), np.array([True]))
    v = g.to_ros_values()
    assert _value_at(g, v, 2.05, 0.05) == 100
    for x in np.arange(0.05, 2.0, 0.1):
        assert _value_at(g, v, x, 0.05) == 0
    assert _value_at(g, v, 2.25, 0.05) == -1          # behind the hit: unknown
    assert _value_at(g, v, 1.0, 0.55) == -1           # beside the ray: unknown
    assert g.scans_integrated == 1


def test_free_only_rays_clear_up_to_their_end_without_an_obstacle():
    g = OccupancyGrid(GridConfig(resolution_m=0.1))
    g.integrate((0.05, 0.05), np.array([[0.05, 1.05]]), np.array([False]))
    v = g.to_ros_values()
    assert _value_at(g, v, 0.05, 1.05) == 0
    assert (v == 100).sum() == 0


def test_repeated_misses_erode_a_wall_but_one_pass_does_not():
    g = OccupancyGrid(GridConfig(resolution_m=0.1, hit_free_margin_m=0.0))
    g.integrate((0.05, 0.05), np.array([[1.05, 0.05]]), np.array([True]))
    g.integrate((0.05, 0.05), np.array([[2.05, 0.05]]), np.array([True]))   # passes through
    assert _value_at(g, g.to_ros_values(), 1.05, 0.05) == 100
    for _ in range(3):
        g.integrate((0.05, 0.05), np.array([[2.05, 0.05]]), np.array([True]))
    assert _value_at(g, g.to_ros_values(), 1.05, 0.05) == 0


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-30, 30), st.floats(-30, 30)), min_size=2, max_size=6))
def test_growth_keeps_cells_in_place(origins):
    """However the grid grows, a cell keeps its value at its world position."""
    g = OccupancyGrid(GridConfig(resolution_m=0.1, grow_margin_m=1.0))
    end = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    g.integrate(origins[0], end + origins[0], np.ones(3, bool))
    first = g.to_ros_values()
    iy, ix = np.nonzero(first >= 0)
    centres = np.column_stack((g.origin_xy[0] + (ix + 0.5) * g.resolution,
                               g.origin_xy[1] + (iy + 0.5) * g.resolution))
    before = first[iy, ix]
    for o in origins[1:]:
        g.integrate(o, end + o, np.ones(3, bool))
    after = g.to_ros_values()
    far = np.array([min(np.hypot(c[0] - o[0], c[1] - o[1]) for o in origins[1:]) > 1.6
                    for c in centres])
    got = np.array([_value_at(g, after, *c) for c in centres])
    assert np.array_equal(got[far], before[far])
    ox, oy = g.origin_xy
    for o in origins:        # every ray origin is inside the grid
        assert ox <= o[0] < ox + g.width * g.resolution
        assert oy <= o[1] < oy + g.height * g.resolution


def test_ros_values_trinary_and_graded():
    g = OccupancyGrid(GridConfig(resolution_m=0.1))
    g.integrate((0.05, 0.05), np.array([[1.05, 0.05]]), np.array([True]))
    tri = g.to_ros_values(0.65, 0.25, trinary=True)
    graded = g.to_ros_values(trinary=False)
    assert set(np.unique(tri)) == {-1, 0, 100}
    assert graded.dtype == np.int8
    assert graded[~g.observed].tolist() == [-1] * int((~g.observed).sum())
    hit = _value_at(g, graded, 1.05, 0.05)
    assert 85 <= hit <= 90                                # p = 0.88 after one hit
    assert _value_at(g, graded, 0.55, 0.05) <= 25         # free after one pass


def test_far_rays_are_clipped_so_memory_stays_bounded():
    g = OccupancyGrid(GridConfig(resolution_m=0.1, max_side_m=20.0))
    g.integrate((0.0, 0.0), np.array([[5.0, 0.0], [500.0, 0.0]]), np.array([True, True]))
    assert g.clipped_rays == 1
    assert max(g.shape) * g.resolution <= 20.0
    g.integrate((0.0, 0.0), np.array([[np.nan, 1.0]]), np.array([True]))   # ignored
    with pytest.raises(ValueError):
        OccupancyGrid(GridConfig(resolution_m=0.0))


def test_mixed_evidence_is_occupied_on_the_default_map_and_unknown_in_a_trinary_band():
    from aslam_slam.config import SlamNodeConfig
    defaults = {'occupied_thresh': SlamNodeConfig().occupied_thresh,
                'free_thresh': SlamNodeConfig().free_thresh}
    g = OccupancyGrid(GridConfig(resolution_m=0.1, hit_free_margin_m=0.0))
    g.integrate((0.05, 0.05), np.array([[1.05, 0.05]]), np.array([True]))   # one hit ...
    for _ in range(2):                                                       # ... two passes
        g.integrate((0.05, 0.05), np.array([[2.05, 0.05]]), np.array([True]))
    assert 0.25 < _value_at(g, g.probabilities(), 1.05, 0.05) < 0.65
    published = g.to_ros_values(defaults['occupied_thresh'], defaults['free_thresh'])
    assert _value_at(g, published, 1.05, 0.05) == 100      # never a false frontier at a wall
    assert _value_at(g, published, 0.55, 0.05) == 0
    assert _value_at(g, g.to_ros_values(0.65, 0.25), 1.05, 0.05) == -1


def test_the_margin_before_a_hit_is_observed_but_keeps_its_evidence():
    """The stretch just before a hit is observed, with its evidence unchanged.

    The last hit_free_margin_m of a hit beam is not cleared (pose noise must not erode the
    wall), but the beam did cross it: published free, not unknown, and not occupied (that
    would make every wall a cell thicker and close narrow passages).
    """
    g = OccupancyGrid(GridConfig(resolution_m=0.05, hit_free_margin_m=0.1))
    g.integrate((0.025, 0.025), np.array([[1.025, 0.025]]), np.array([True]))
    v = g.to_ros_values(occupied_thresh=0.25, free_thresh=0.25)
    assert _value_at(g, v, 1.025, 0.025) == 100                 # the hit
    assert _value_at(g, v, 0.975, 0.025) == 0                   # crossed: p = 0.5, free
    assert _value_at(g, v, 0.825, 0.025) == 0                   # cleared
    assert _value_at(g, v, 1.075, 0.025) == -1                  # behind the hit
    assert g.logodds[g.world_to_cell(0.975, 0.025)[::-1]] == 0.0
    assert _value_at(g, g.to_ros_values(), 0.975, 0.025) == 0   # at 0.65 / 0.25 too
    assert g.to_ros_values(trinary=False)[g.world_to_cell(0.975, 0.025)[::-1]] == 50
    # a later hit there makes it occupied as usual: the margin never hides a wall
    g.integrate((0.025, 0.025), np.array([[0.975, 0.025]]), np.array([True]))
    assert _value_at(g, g.to_ros_values(0.25, 0.25), 0.975, 0.025) == 100


@pytest.mark.parametrize('depth, vote, thick', [(0.0, False, 'all'), (0.02, False, 'some'),
                                               (0.0, True, 'all'), (0.02, True, 'none')])
def test_a_wall_on_a_cell_border_marks_one_cell_with_hit_depth_and_vote(depth, vote, thick):
    """Range noise puts half the hits of a wall on a cell border into the free cell in front.

    Plain, that cell is occupied too (walls a cell thicker, narrow doors closed). Pushing
    each hit hit_depth_m along its beam leaves the few returns short by more than that; the
    vote (a cell is hit only if more beams end in it than go on through it) drops those.
    """
    g = OccupancyGrid(GridConfig(resolution_m=0.05, hit_depth_m=depth, hit_vote=vote))
    rng = np.random.default_rng(0)
    ys = np.linspace(-0.5, 0.5, 50)
    for _ in range(20):
        end = np.column_stack((1.0 + rng.normal(0.0, 0.01, ys.size), ys))   # wall at x = 1
        g.integrate((0.0, 0.0), end, np.ones(ys.size, bool))
    v = g.to_ros_values(occupied_thresh=0.25, free_thresh=0.25)
    rows = slice(int(g.world_to_cell(0.0, -0.4)[1]), int(g.world_to_cell(0.0, 0.4)[1]))
    wall, front = int(g.world_to_cell(1.025, 0.0)[0]), int(g.world_to_cell(0.975, 0.0)[0])
    assert (v[rows, wall] == 100).all()                          # the wall cells
    occupied = int((v[rows, front] == 100).sum())               # the free cells in front
    assert occupied + int((v[rows, front] == 0).sum()) == 17
    assert {'all': occupied == 17, 'some': 0 < occupied < 17, 'none': occupied == 0}[thick]
    assert _value_at(g, v, 0.5, 0.0) == 0


def test_hit_depth_must_stay_below_the_resolution():
    with pytest.raises(ValueError, match='hit_depth_m'):
        GridConfig(resolution_m=0.05, hit_depth_m=0.05).validate()
    with pytest.raises(ValueError, match='hit_depth_m'):
        GridConfig(hit_depth_m=-0.01).validate()

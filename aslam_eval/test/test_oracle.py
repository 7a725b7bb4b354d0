"""Oracle tour: hand-made worlds with known answers, the tour heuristics, visibility, cache."""

import math

import numpy as np
import pytest
import yaml

from aslam_eval import oracle
from aslam_sim.metrics import reachable_free_mask
from aslam_sim.raycast import cast_rays
from aslam_sim.world import World
from aslam_testing import ROOT

SHORT = oracle.SensorModel(max_range_m=10.0, no_return_clear_m=10.0)


def corridor_world(length_m=40.0, width_m=1.5, res=0.05):
    """Return a straight corridor from x = 0 to length_m, start 1 m from its west end."""
    occ = np.zeros((int(width_m / res) + 2, int(length_m / res) + 2), bool)
    return World(occ, res, (-res, -res), start_pose=(1.0, width_m / 2, 0.0), name='corridor')


def two_rooms_world():
    """Return two 5 m x 5 m rooms joined by a 1 m door, the start in the west room."""
    res = 0.05
    occ = np.zeros((102, 204), bool)                    # 10.1 m x 5 m inside the border ring
    occ[:, 101:103] = True                              # the dividing wall, 0.1 m thick
    occ[40:60, 101:103] = False                         # the door: y in [1.95, 2.95)
    return World(occ, res, (-res, -res), start_pose=(1.0, 1.0, 0.0), name='two_rooms')


@pytest.fixture(autouse=True)
def cache_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv('ASLAM_CACHE', str(tmp_path / 'cache'))


def test_a_straight_corridor_needs_a_tour_to_one_range_from_its_end():
    tour = oracle.compute_oracle_tour(corridor_world(), sensor=SHORT)
    # 99 % of 40 m seen with 10 m beams: the farthest viewpoint is at x >= 29.6, and a
    # shorter tour can not see the east end; a straight run from x = 1 is about 28.6 m
    far = max(x for x, _ in tour.viewpoints)
    assert far >= 29.5
    assert 28.4 <= tour.length_m <= 30.5
    assert tour.seen_pct >= 99.0
    xs = [tour.viewpoints[i][0] for i in tour.order]
    assert xs == sorted(xs)                             # one way, no back and forth


def test_the_tour_enters_both_rooms_and_sees_99_percent():
    world = two_rooms_world()
    tour = oracle.compute_oracle_tour(world)
    assert tour.seen_pct >= 99.0
    east = [x > 5.1 for x, _ in tour.viewpoints]
    assert any(east) and tour.length_m > 4.0
    # the polyline passes the door, not the wall
    path = np.asarray(tour.path_xy)
    crossing = path[np.argmin(np.abs(path[:, 0] - 5.05))]
    assert 1.95 <= crossing[1] <= 2.95


def test_the_oracle_is_no_longer_than_a_nearest_viewpoint_greedy():
    for world in (two_rooms_world(), World.builtin('small_rooms')):
        scene = oracle.Scene(world)
        tour = oracle.compute_oracle_tour(world)
        greedy_m, stops, seen = oracle.nearest_view_tour_length(scene)
        assert seen >= 99.0 and stops >= 1
        assert tour.length_m <= greedy_m + 1e-6
        assert tour.length_m <= tour.nn_length_m + 1e-6


def random_instances(n_instances=40, seed=0):
    rng = np.random.default_rng(seed)
    for i in range(n_instances):
        n = int(rng.integers(3, 25))
        if i % 2:
            xy = rng.uniform(0, 50, (n, 2))
            yield np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        else:                                           # not even metric
            d = rng.uniform(1, 100, (n, n))
            d = np.minimum(d, d.T)
            np.fill_diagonal(d, 0.0)
            yield d


def test_2opt_and_or_opt_never_lengthen_the_tour():
    for dist in random_instances():
        nn = oracle.nearest_neighbour_order(dist)
        base = oracle.open_tour_length(dist, nn)
        two = oracle.two_opt(dist, nn)
        assert sorted(two) == sorted(nn) == list(range(1, len(dist)))
        assert oracle.open_tour_length(dist, two) <= base + 1e-9
        orr = oracle.or_opt(dist, two)
        assert sorted(orr) == sorted(nn)
        assert oracle.open_tour_length(dist, orr) <= oracle.open_tour_length(dist, two) + 1e-9
        assert oracle.open_tour_length(dist, oracle.improve_order(dist, nn)) <= base + 1e-9


def test_2opt_untangles_a_crossing():
    xy = np.array([[0, 0], [1, 0], [3, 0], [2, 0], [4, 0]], float)    # 0 1 3 2 4 on a line
    dist = np.abs(xy[:, None, 0] - xy[None, :, 0])
    assert oracle.open_tour_length(dist, [1, 2, 3, 4]) == 6.0
    assert oracle.two_opt(dist, [1, 2, 3, 4]) == [1, 3, 2, 4]


def test_beam_visibility_agrees_with_the_raycaster_cell_by_cell():
    world = World.builtin('small_rooms')
    reach = reachable_free_mask(world)
    iy, ix = np.nonzero(reach)
    px, py = world.cell_center(ix, iy)
    sensor = oracle.SensorModel()
    for vx, vy in ((1.0, 1.0), (5.5, 4.5), (3.0, 2.5)):
        lengths = oracle.visible_lengths(world, vx, vy, 2000, sensor)
        beams = oracle.seen_from(vx, vy, lengths, px, py)
        # exact: one ray straight at each cell centre
        d = np.hypot(px - vx, py - vy)
        r = cast_rays(world, vx, vy, np.arctan2(py - vy, px - vx), sensor.max_range_m)
        exact = np.where(np.isfinite(r), r >= d - 1e-9, d <= sensor.no_return_clear_m)
        assert exact.sum() > 1000
        assert np.mean(beams == exact) >= 0.98
        assert (beams & ~exact).sum() <= 0.02 * exact.sum()


def test_glass_stops_the_oracle_s_view():
    res = 0.05
    occ = np.zeros((42, 82), bool)
    glass = np.zeros_like(occ)
    occ[:, 40:42] = glass[:, 40:42] = True             # a glass wall from floor to ceiling
    occ[:22, 40:42] = False                            # ... but for a 1 m gap at the bottom
    glass[:22, 40:42] = False
    world = World(occ, res, (-res, -res), start_pose=(1.0, 1.5, 0.0), glass=glass)
    lengths = oracle.visible_lengths(world, 1.0, 1.5, 720)
    assert lengths[360] == pytest.approx(1.95 - 1.0)    # the beam along +x stops at the glass
    tour = oracle.compute_oracle_tour(world)
    assert any(x > 2.0 for x, _ in tour.viewpoints)     # it must go round the glass


def test_the_cache_returns_the_same_tour_and_keys_on_start_and_world(monkeypatch, tmp_path):
    world = two_rooms_world()
    first = oracle.oracle_tour(world, world.start_pose)
    files = list((tmp_path / 'cache').glob('*.json'))
    assert len(files) == 1
    monkeypatch.setattr(oracle, 'compute_oracle_tour',
                        lambda *a, **k: pytest.fail('recomputed despite the cache'))
    again = oracle.oracle_tour(world, world.start_pose)
    assert again == first
    assert oracle.tour_length_m(world, world.start_pose) == first.length_m
    key = oracle.cache_key(world, world.start_pose)
    assert key != oracle.cache_key(world, (1.5, 1.0, 0.0))
    assert key != oracle.cache_key(world, world.start_pose, SHORT)
    other = two_rooms_world()
    other.occupied[50, 50] = True
    assert key != oracle.cache_key(other, world.start_pose)


def test_a_corrupt_cache_file_is_recomputed_and_rewritten(tmp_path):
    world = corridor_world(length_m=6.0)
    path = tmp_path / 'cache' / f'{oracle.cache_key(world, world.start_pose)}.json'
    path.parent.mkdir(parents=True)
    path.write_text('{"length_m": ')
    tour = oracle.oracle_tour(world)
    assert tour.seen_pct >= 99.0 and path.read_text().startswith('{"length_m": ')
    assert oracle.oracle_tour(world) == tour
    assert not list(path.parent.glob('*.tmp'))


def test_robot_geometry_matches_robot_yaml():
    params = yaml.safe_load((ROOT / 'aslam_bringup' / 'config' / 'robot.yaml').read_text())
    p = params['/**']['ros__parameters']
    assert oracle.ROBOT_RADIUS_M == p['robot_radius_m']
    assert oracle.INFLATION_MARGIN_M == p['inflation_margin_m']


def test_a_boxed_in_start_gives_an_empty_tour():
    occ = np.ones((20, 20), bool)
    world = World(occ, 0.1, (0.0, 0.0), start_pose=(1.0, 1.0, 0.0))
    tour = oracle.compute_oracle_tour(world)
    assert tour.length_m == 0.0 and tour.viewpoints == [] and tour.seen_pct == 0.0
    assert math.isfinite(tour.compute_s)


def test_scans_at_the_viewpoints_build_a_map_with_99_percent_reachable_coverage():
    from aslam_common import se2
    from aslam_sim.metrics import coverage
    from aslam_sim.raycast import Scanner
    from aslam_slam.core.occupancy_grid import OccupancyGrid
    from aslam_slam.core.scan_points import scan_to_rays

    for world in (World.builtin('small_rooms'), two_rooms_world()):
        tour = oracle.compute_oracle_tour(world)
        scanner = Scanner(world, n_beams=720, glass_transmit_prob=0.0)
        grid = OccupancyGrid()
        for x, y in [world.start_pose[:2]] + [tour.viewpoints[i] for i in tour.order]:
            rays = scan_to_rays(scanner.scan(x, y, 0.0), scanner.angles_rad, 0.05, 30.0,
                                no_return_clear_m=oracle.SensorModel().no_return_clear_m)
            grid.integrate((x, y), se2.transform_points((x, y, 0.0), rays.end_xy), rays.hit)
        data = grid.to_ros_values()
        cov = coverage(world, data.ravel(), data.shape[1], data.shape[0], grid.resolution,
                       grid.origin_xy)
        assert cov.reachable_pct >= 99.0, world.name


def test_space_behind_a_door_too_narrow_for_the_robot_is_seen_as_far_as_possible():
    world = two_rooms_world()
    world.occupied[40:60, 101:103] = True
    world.occupied[45:51, 101:103] = False               # a 0.3 m slot: free, not passable
    tour = oracle.compute_oracle_tour(world)
    assert tour.stats['visible_pct'] < 95.0               # a fan through the slot only
    assert all(x < 5.05 for x, _ in tour.viewpoints)      # nobody stands in the east room
    assert 0.99 * tour.stats['visible_pct'] <= tour.seen_pct < 99.0
    assert tour.length_m < 15.0                          # peeks through the slot, no more

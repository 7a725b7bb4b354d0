"""Generated buildings: every kind passes its checks over many seeds, determinism, bounds, I/O."""

import numpy as np
import pytest

from aslam_eval import worldgen
from aslam_eval.worldgen import checks
from aslam_eval.worldgen.plan import Plan, Rect
from aslam_sim.world import World

KINDS = sorted(worldgen.KINDS)
SEEDS = range(20)


def small_size(seed):
    """Return a size per seed between 10 x 10 and 26 x 22 m: many seeds stay fast."""
    return 10.0 + (seed * 7) % 17, 10.0 + (seed * 5) % 13


@pytest.mark.parametrize('kind', KINDS)
def test_every_seed_passes_the_checks(kind):
    for seed in SEEDS:
        world = worldgen.generate(kind, seed, small_size(seed))
        problems, stats = checks.check(world)
        assert problems == [], (kind, seed, problems)
        assert world.meta['kind'] == kind and world.meta['seed'] == seed
        assert world.meta['connected_share'] >= checks.MIN_CONNECTED_SHARE
        x, y, _ = world.start_pose
        assert world.is_free_disc(x, y, checks.INFLATED_RADIUS_M)
        doors = world.meta['door_width_m']
        assert not doors or 0.8 - 1e-9 <= doors[0] <= doors[1] <= 1.2 + 1e-9, doors
        openings = world.meta['opening_width_m']
        assert not openings or 2.0 - 1e-9 <= openings[0] <= openings[1] <= 4.0 + 1e-9


@pytest.mark.parametrize('kind', KINDS)
def test_sizes_drawn_by_seed_are_within_bounds_and_build(kind):
    sizes = [worldgen.pick_size(kind, seed) for seed in range(200)]
    w = np.array([s[0] for s in sizes])
    h = np.array([s[1] for s in sizes])
    assert w.min() >= 10.0 and h.min() >= 10.0 and w.max() <= 80.0 and h.max() <= 60.0
    assert len(set(sizes)) > 100                    # the seed really picks the size
    world = worldgen.generate(kind, 3)
    assert world.meta['size_m'] == list(worldgen.pick_size(kind, 3))
    height, width = world.occupied.shape
    assert (width * 0.05, height * 0.05) == pytest.approx(tuple(world.meta['size_m']))


def test_largest_building_passes_and_counts_its_rooms():
    world = worldgen.generate('mixed', 5, (80, 60))
    assert world.occupied.shape == (1200, 1600) and world.resolution == 0.05
    assert world.meta['rooms'] > 20 and world.meta['doors'] > 20
    assert world.meta['free_m2'] > 2000


def test_same_inputs_same_world_other_seed_other_world():
    a = worldgen.generate('office', 11, (24, 18))
    b = worldgen.generate('office', 11, (24, 18))
    c = worldgen.generate('office', 12, (24, 18))
    assert np.array_equal(a.occupied, b.occupied) and np.array_equal(a.glass, b.glass)
    assert a.start_pose == b.start_pose and a.meta == b.meta
    assert not np.array_equal(a.occupied, c.occupied)


@pytest.mark.parametrize('kind, seed, size, message', [
    ('castle', 1, None, 'unknown kind'),
    ('office', -1, None, 'seed'),
    ('office', 1.5, None, 'seed'),
    ('office', 1, (9.0, 20.0), 'outside'),
    ('office', 1, (20.0, 61.0), 'outside'),
    ('office', 1, ('a', 'b'), 'two numbers'),
])
def test_bad_inputs_raise_a_clear_error(kind, seed, size, message):
    with pytest.raises(worldgen.WorldGenError, match=message):
        worldgen.generate(kind, seed, size)


def test_kinds_contain_what_they_promise():
    office = worldgen.generate('office', 2, (30, 20)).meta
    assert office['rooms'] >= 6 and office['corridors'] >= 1 and office['doors'] >= 6
    # loops: most office floors have at least one way round
    loops = [worldgen.generate('office', s, (30, 20)).meta['loops'] for s in range(5)]
    assert sum(n > 0 for n in loops) >= 3, loops
    warehouse = worldgen.generate('warehouse', 2, (40, 30))
    assert warehouse.meta['halls'] == 1
    # racks: many occupied cells inside the hall, far from the outer wall
    inner = warehouse.occupied[60:-60, 60:-60]
    assert inner.mean() > 0.15
    hall = worldgen.generate('hall', 4, (30, 20))
    assert hall.meta['halls'] >= 1 and hall.occupied[20:-20, 20:-20].any()
    assert any(worldgen.generate(k, s, (30, 20)).glass.any()
               for k in KINDS for s in range(3))


def test_doors_are_between_0_8_and_1_2_m_and_the_checks_catch_a_closed_room():
    rng = np.random.default_rng(0)
    plan = Plan(200, 100, 0.05, rng)
    a = plan.add_space(Rect(5, 5, 95, 95), 'corridor')
    b = plan.add_space(Rect(98, 5, 195, 95), 'room')
    assert plan.door(a, b, plan.cells(0.8))
    (_, _, opening), = plan.doors
    assert opening.h * 0.05 == pytest.approx(0.8) and opening.w == 3
    world = World(plan.occupied, 0.05, (0.0, 0.0), start_pose=(2.5, 2.5, 0.0))
    spaces = [(s.rect, s.kind) for s in plan.spaces]
    assert checks.check(world, spaces)[0] == []
    plan.solid(opening)                              # close the door again
    world = World(plan.occupied, 0.05, (0.0, 0.0), start_pose=(2.5, 2.5, 0.0))
    problems = checks.check(world, spaces)[0]
    assert any('not reachable' in p for p in problems), problems
    assert any('connected to the start' in p for p in problems), problems


def test_checks_refuse_a_start_in_a_wall_and_an_open_border():
    occupied = np.zeros((100, 100), bool)
    occupied[:, 50] = True
    world = World(occupied, 0.05, (0.0, 0.0), start_pose=(2.52, 2.5, 0.0))
    problems = checks.check(world)[0]
    assert any('clearance' in p for p in problems)
    assert any('border' in p for p in problems)


def test_written_yaml_loads_with_start_pose_glass_and_meta(tmp_path):
    world = worldgen.generate('mixed', 1, (36, 24))
    path = worldgen.write(world, tmp_path / 'out', 'm1')
    assert path == str(tmp_path / 'out' / 'm1.yaml')
    back = World.load(path)
    assert back.start_pose == pytest.approx(world.start_pose)
    assert np.array_equal(back.occupied, world.occupied)
    assert np.array_equal(back.glass, world.glass)
    assert back.meta == world.meta
    assert back.meta['generator_version'] == worldgen.GENERATOR_VERSION

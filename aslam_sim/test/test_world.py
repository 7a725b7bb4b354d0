"""Tests for aslam_sim.world and the built-in worlds."""


import numpy as np
from PIL import Image
import pytest
import yaml

from aslam_sim import worlds
from aslam_sim.world import World, WorldError

REAL_MAPS = ['turtlebot3_world', 'warehouse', 'three_rooms', 'lse_arena', 'cave', 'maze_small']


def _handmade(tmp_path, pixels, **meta):
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(tmp_path / 'hand.pgm', format='PPM')
    doc = {'image': 'hand.pgm', 'resolution': 0.5, 'origin': [-1.0, 2.0, 0.0], 'negate': 0,
           'occupied_thresh': 0.65, 'free_thresh': 0.196}
    doc.update(meta)
    (tmp_path / 'hand.yaml').write_text(yaml.safe_dump(doc))
    return tmp_path / 'hand.yaml'


# a 5 x 4 image, top row first: one black pixel top-left of the interior, one grey (unknown)
HAND = [[254, 254, 254, 254, 254],
        [254, 0, 254, 254, 254],
        [254, 254, 254, 205, 254],
        [254, 254, 254, 254, 254]]


def test_handmade_pgm_row_flip_origin_and_border(tmp_path):
    w = World.from_yaml(_handmade(tmp_path, HAND))
    assert w.occupied.shape == (4, 5)
    assert w.resolution == 0.5 and w.origin_xy == (-1.0, 2.0)
    # image row 1 (from the top) is world row iy = 2; the border ring is wall
    interior = w.occupied[1:-1, 1:-1]
    assert interior.tolist() == [[False, False, True], [True, False, False]]
    assert w.occupied[0].all() and w.occupied[-1].all()
    assert w.occupied[:, 0].all() and w.occupied[:, -1].all()
    # the black pixel's cell centre in world coordinates
    assert w.cell_center(1, 2) == (-1.0 + 0.75, 2.0 + 1.25)
    assert w.is_occupied_at(-0.25, 3.25) and not w.is_occupied_at(0.25, 3.25)


def test_handmade_negate_and_thresholds(tmp_path):
    # negate: white is occupied, black is free
    w = World.from_yaml(_handmade(tmp_path, HAND, negate=1))
    assert not w.occupied[2, 1] and w.occupied[1, 2]
    # with free_thresh 0.25 the grey pixel (occ 0.196) is free instead of unknown-as-wall
    w = World.from_yaml(_handmade(tmp_path, HAND, free_thresh=0.25))
    assert not w.occupied[1, 3]


def test_world_to_cell_is_vectorised_and_floors():
    w = World.builtin('small_rooms')
    ix, iy = w.world_to_cell(np.array([-0.2, -0.2 + 0.049, -0.2 + 0.051]), np.array([0, 0, 0]))
    assert ix.tolist() == [0, 0, 1]
    assert iy.tolist() == [4, 4, 4]
    x, y = w.cell_center(ix, iy)
    np.testing.assert_allclose(x, [-0.175, -0.175, -0.125])


@pytest.mark.parametrize('name', REAL_MAPS)
def test_real_maps_load_with_a_free_start(shared_dir, name):
    w = World.load(str(shared_dir / 'data' / 'maps' / f'{name}.yaml'))
    assert w.name == name
    assert w.occupied.any() and (~w.occupied).any()
    # maze_small's corridors (0.18 m at 0.03 m/px) are too narrow for a 0.25 m robot
    radius = 0.25 if name != 'maze_small' else 0.01
    assert w.is_free_disc(w.start_pose[0], w.start_pose[1], radius)
    assert w.reachable_mask(w.start_pose[:2], radius).sum() > 100
    x_min, x_max, y_min, y_max = w.aoi
    assert x_max > x_min and y_max > y_min


@pytest.mark.parametrize('name', ['turtlebot3_world', 'warehouse', 'three_rooms'])
def test_real_map_round_trip_preserves_every_cell(shared_dir, tmp_path, name):
    w = World.load(shared_dir / 'data' / 'maps' / f'{name}.yaml')
    back = World.load(w.save_yaml(tmp_path / f'{name}.yaml'))
    np.testing.assert_array_equal(back.occupied, w.occupied)
    assert back.resolution == w.resolution and back.origin_xy == w.origin_xy
    assert back.start_pose == w.start_pose and back.aoi == w.aoi


def test_builtin_round_trip_keeps_glass_start_and_aoi(tmp_path):
    w = World.builtin('paper_corridor')
    path = w.save_yaml(tmp_path / 'pc.yaml')
    back = World.load(path)
    np.testing.assert_array_equal(back.occupied, w.occupied)
    np.testing.assert_array_equal(back.glass, w.glass)
    assert back.glass.any()
    assert (back.name, back.start_pose, back.aoi) == (w.name, w.start_pose, w.aoi)
    # the saved file is a plain nav2 map: every cell 0 or 100
    meta = yaml.safe_load(open(path))
    assert meta['mode'] == 'trinary' and meta['image'] == 'pc.pgm'


def test_load_rejects_unknown_names_and_bad_files(tmp_path):
    with pytest.raises(WorldError, match='unknown world'):
        World.load('no_such_world')
    (tmp_path / 'bad.yaml').write_text('image: nothing.pgm\nresolution: 0.05\n')
    with pytest.raises(WorldError, match='nothing.pgm'):
        World.load(tmp_path / 'bad.yaml')


def _free_segment(w, x0, x1, y):
    xs = np.arange(x0, x1, w.resolution / 2)
    return not w.is_occupied_at(xs, np.full_like(xs, y)).any()


def test_paper_corridor_geometry():
    w = World.builtin('paper_corridor')
    assert w.resolution == 0.05
    assert w.start_pose == (0.0, 0.0, 0.0)
    assert w.aoi == (0.0, 30.0, -0.5, 2.0)
    x_min, x_max, y_min, y_max = w.bounds()
    assert 29.0 <= x_max - x_min <= 33.0 and 8.5 <= y_max - y_min <= 9.5
    # the corridor is free wall to wall except the pots; a 1.2 m lane in the middle is clear
    for y in np.arange(0.15, 1.35, 0.1):
        assert _free_segment(w, -0.9, 29.9, y), y
    # the AOI interior is almost all free (pots are clutter, not walls)
    free_share = (w.aoi_mask() & w.free_mask()).sum() / w.aoi_mask().sum()
    assert 0.95 < free_share <= 1.0
    assert w.is_free_disc(0.0, 0.0, 0.3)
    assert w.glass.any() and not (w.glass & ~w.occupied).any()


def test_paper_corridor_clear_width_at_every_x():
    w = World.builtin('paper_corridor')
    h, wd = w.shape
    xs, ys = w.cell_center(np.arange(wd), np.arange(h))
    rows = (ys > -0.5) & (ys < 2.0)
    for ix in np.flatnonzero((xs > -0.9) & (xs < 29.9)):
        column = w.occupied[rows, ix]
        # longest free run across the corridor at this x
        run = best = 0
        for occ in column:
            run = 0 if occ else run + 1
            best = max(best, run)
        assert best * w.resolution >= 1.2, xs[ix]


def test_paper_corridor_doors_connect_every_room():
    w = World.builtin('paper_corridor')
    reach = w.reachable_mask(w.start_pose[:2], 0.25)
    assert reach[w.world_to_cell(0.0, 0.0)[::-1]]
    # a point in the middle of each side room is reachable for a 0.25 m robot
    upper_mid = (worlds.CORRIDOR_Y[1] + worlds.WALL_M + 1.0)
    lower_mid = (worlds.CORRIDOR_Y[0] - worlds.WALL_M - 1.2)
    edges_y = [(worlds.UPPER_ROOM_EDGES, upper_mid), (worlds.LOWER_ROOM_EDGES, lower_mid)]
    for edges, y in edges_y:
        for x0, x1 in zip(edges[:-1], edges[1:]):
            ix, iy = w.world_to_cell((x0 + x1) / 2, y)
            assert reach[iy, ix], (x0, x1, y)
    # and the doors are about 0.9 m wide
    for x0, x1 in worlds.upper_doors():
        assert _free_segment(w, x0 + 0.03, x1 - 0.03, worlds.CORRIDOR_Y[1] + 0.07)
        assert w.is_occupied_at(x0 - 0.1, worlds.CORRIDOR_Y[1] + 0.07)


def test_paper_corridor_has_pots_along_the_walls():
    w = World.builtin('paper_corridor')
    for x in worlds.UPPER_POTS_X:
        assert w.is_occupied_at(x, worlds.CORRIDOR_Y[1] - 0.22)
    for x in worlds.LOWER_POTS_X:
        assert w.is_occupied_at(x, worlds.CORRIDOR_Y[0] + 0.22)
    # the paper's straight start: 4 m ahead of (0, 0) clear for the robot's disc
    assert all(w.is_free_disc(x, 0.0, 0.25) for x in np.arange(0.0, 4.0, 0.05))


def test_small_rooms_is_connected_and_small():
    w = World.builtin('small_rooms')
    x_min, x_max, y_min, y_max = w.aoi
    assert (x_max - x_min, y_max - y_min) == (8.0, 6.0)
    assert w.is_free_disc(*w.start_pose[:2], 0.3)
    reach = w.reachable_mask(w.start_pose[:2], 0.25)
    for x, y in [(2.0, 2.0), (6.0, 1.5), (6.0, 4.5)]:   # one point per room
        ix, iy = w.world_to_cell(x, y)
        assert reach[iy, ix], (x, y)
    # doors are at least 1 m wide: a 0.5 m robot passes, a 1.2 m one does not
    assert w.reachable_mask(w.start_pose[:2], 0.5)[w.world_to_cell(6.0, 4.5)[::-1]]
    assert not w.reachable_mask(w.start_pose[:2], 0.6)[w.world_to_cell(6.0, 4.5)[::-1]]


def test_is_free_disc_is_exact_at_a_wall():
    occ = np.zeros((40, 40), bool)
    occ[:, 20:] = True          # wall from x = 1.0 m (resolution 0.05, origin 0)
    w = World(occ, 0.05, (0.0, 0.0), start_pose=(0.5, 1.0, 0.0))
    assert w.is_free_disc(0.74, 1.0, 0.25)
    assert not w.is_free_disc(0.76, 1.0, 0.25)
    assert not w.is_free_disc(-5.0, 1.0, 0.25)     # outside the raster
    # centre x = 0.525, wall edge at 1.0: clearance is that minus half a cell diagonal's slack
    assert 0.45 < w.clearance_m()[20, 10] <= 0.475


def test_reachable_mask_empty_when_boxed_in():
    occ = np.zeros((30, 30), bool)
    occ[10:20, 10] = occ[10:20, 19] = occ[10, 10:20] = occ[19, 10:20] = True
    w = World(occ, 0.1, (0.0, 0.0), start_pose=(0.5, 0.5, 0.0))
    inside = w.reachable_mask((1.45, 1.45), 0.6)
    assert not inside.any()
    assert w.reachable_mask((0.5, 0.5), 0.2).sum() > 100


def test_reachable_floor_mask_is_cached_per_start_and_radius_and_returned_as_a_copy():
    occ = np.zeros((30, 30), bool)
    occ[:, 15] = True                                   # a wall splits the room
    w = World(occ, 0.1, (0.0, 0.0), start_pose=(0.5, 0.5, 0.0))
    left = w.reachable_floor_mask((0.5, 0.5), 0.2)
    assert left[:, :15].sum() > 300 and not left[:, 15:].any()
    fresh = World(occ, 0.1, (0.0, 0.0)).reachable_floor_mask((0.5, 0.5), 0.2)
    assert np.array_equal(left, fresh)
    left[:] = False                                     # the caller's copy, not the cache
    assert np.array_equal(w.reachable_floor_mask((0.5, 0.5), 0.2), fresh)
    right = w.reachable_floor_mask((2.5, 0.5), 0.2)
    assert right[:, 16:].sum() > 300 and not right[:, :15].any()
    assert w.reachable_floor_mask((0.5, 0.5), 0.4).sum() < w.reachable_floor_mask(
        (0.5, 0.5), 0.2).sum() + 1


@pytest.mark.parametrize('seed', [0, 1])
def test_is_free_disc_shortcut_gives_the_exact_answer(seed):
    """The disc_clearance shortcut answers what the exact square-disc test answers."""
    rng = np.random.default_rng(seed)
    occ = rng.random((80, 110)) < 0.01
    occ[:1, :] = occ[-1:, :] = occ[:, :1] = occ[:, -1:] = True
    occ[30:33, 20:70] = True
    fast = World(occ, 0.05, (0.4, -1.3))
    exact = World(occ, 0.05, (0.4, -1.3))
    exact._disc_clearance = np.zeros(occ.shape)     # never takes the shortcut
    xs = rng.uniform(0.4, 0.4 + 110 * 0.05, 3000)
    ys = rng.uniform(-1.3, -1.3 + 80 * 0.05, 3000)
    radii = rng.choice([0.05, 0.12, 0.25, 0.3], 3000)
    answers = [(fast.is_free_disc(x, y, r), exact.is_free_disc(x, y, r))
               for x, y, r in zip(xs, ys, radii)]
    assert all(a == b for a, b in answers)
    assert 100 < sum(a for a, _ in answers) < 2900      # both answers occur
    assert (fast.disc_clearance()[occ] == 0).all()

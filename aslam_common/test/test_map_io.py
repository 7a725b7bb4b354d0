"""Tests for aslam_common.map_io: nav2 map_server YAML + image read/write."""

import pathlib

from hypothesis import given, settings
from hypothesis import strategies as st
import hypothesis.extra.numpy as hnp
import numpy as np
from PIL import Image
import pytest
import yaml

from aslam_common.map_io import MapFormatError, load_map, save_map

REAL_MAPS = ['turtlebot3_world', 'warehouse', 'three_rooms', 'lse_arena', 'cave', 'maze_small']


def _write_map(tmp_path, pixels, name='m', ext='pgm', **meta):
    """Write a hand-made image plus yaml; pixels given top row first, as in the file."""
    img = Image.fromarray(np.asarray(pixels, dtype=np.uint8))
    img.save(tmp_path / f'{name}.{ext}', format='PPM' if ext == 'pgm' else None)
    doc = {'image': f'{name}.{ext}', 'resolution': 0.1, 'origin': [1.0, -2.0, 0.0],
           'negate': 0, 'occupied_thresh': 0.65, 'free_thresh': 0.196}
    doc.update(meta)
    (tmp_path / f'{name}.yaml').write_text(yaml.safe_dump(doc))
    return tmp_path / f'{name}.yaml'


def test_trinary_thresholds_and_row_flip(tmp_path):
    # top image row: black, white, grey 205; bottom row: 200, 100, 254
    path = _write_map(tmp_path, [[0, 255, 205], [200, 100, 254]])
    m = load_map(path)
    # occ = 1 - p/255: 200 → 0.216 (unknown), 100 → 0.608 (unknown), 254 → 0.004 (free)
    assert m.data.dtype == np.int8
    assert m.data.tolist() == [[-1, -1, 0], [100, 0, -1]]
    assert m.resolution == pytest.approx(0.1)
    assert m.origin_xy == (1.0, -2.0)
    assert (m.width, m.height) == (3, 2)


def test_negate_swaps_black_and_white(tmp_path):
    path = _write_map(tmp_path, [[0, 255]], negate=1)
    assert load_map(path).data.tolist() == [[0, 100]]


def test_thresholds_bracket_unknown(tmp_path):
    # occ = 1 - p/255: 50 → 0.804, 52 → 0.796, 203 → 0.204, 205 → 0.196
    path = _write_map(tmp_path, [[50, 52, 203, 205]], occupied_thresh=0.8, free_thresh=0.2)
    assert load_map(path).data.tolist() == [[100, -1, -1, 0]]


def test_scale_mode_interpolates_between_thresholds(tmp_path):
    path = _write_map(tmp_path, [[0, 255, 127]], ext='png', mode='scale',
                      occupied_thresh=0.9, free_thresh=0.1)
    occ = 1 - 127 / 255
    expected = round((occ - 0.1) / 0.8 * 100)
    assert load_map(path).data.tolist() == [[100, 0, expected]]


def test_raw_mode_keeps_pixel_values(tmp_path):
    path = _write_map(tmp_path, [[0, 37, 100, 101, 255]], ext='png', mode='raw')
    assert load_map(path).data.tolist() == [[0, 37, 100, -1, -1]]


def test_palette_png_is_read_by_colour(tmp_path):
    img = Image.new('P', (2, 1))
    img.putpalette([255, 255, 255, 0, 0, 0] + [0] * 762)
    img.putdata([0, 1])
    img.save(tmp_path / 'p.png')
    (tmp_path / 'p.yaml').write_text('image: p.png\nresolution: 0.05\norigin: [0, 0, 0]\n'
                                     'negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n')
    assert load_map(tmp_path / 'p.yaml').data.tolist() == [[0, 100]]


def test_save_writes_nav2_trinary_pixels(tmp_path):
    data = np.array([[0, 100, -1], [25, 65, 50]], dtype=np.int8)
    yaml_path = save_map(tmp_path / 'out', data, 0.05, (-3.0, 4.5))
    meta = yaml.safe_load(pathlib.Path(yaml_path).read_text())
    assert meta['image'] == 'out.pgm' and meta['mode'] == 'trinary'
    assert meta['origin'] == [-3.0, 4.5, 0.0]
    # map_saver's 0.25 would read grey 205 (occ 0.196) back as free: the yaml says 0.196
    assert meta['occupied_thresh'] == 0.65 and meta['free_thresh'] == 0.196
    assert load_map(yaml_path).data.tolist() == [[0, 100, -1], [0, 100, -1]]
    pixels = np.asarray(Image.open(tmp_path / 'out.pgm'))
    # image top row = last data row
    assert pixels.tolist() == [[254, 0, 205], [254, 0, 205]]
    assert open(tmp_path / 'out.pgm', 'rb').read(2) == b'P5'
    assert not [p for p in tmp_path.iterdir() if p.name.startswith('.')]   # no temp files left


def test_save_rejects_bad_input(tmp_path):
    with pytest.raises(MapFormatError):
        save_map(tmp_path / 'x', np.zeros((0, 3), np.int8), 0.05, (0, 0))
    with pytest.raises(MapFormatError):
        save_map(tmp_path / 'x', np.zeros((2, 3), np.int8), 0.0, (0, 0))


def test_load_reports_bad_files(tmp_path):
    (tmp_path / 'a.yaml').write_text('resolution: 0.05\n')
    with pytest.raises(MapFormatError, match='image'):
        load_map(tmp_path / 'a.yaml')
    (tmp_path / 'b.yaml').write_text('image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n')
    with pytest.raises(MapFormatError, match='missing.pgm'):
        load_map(tmp_path / 'b.yaml')
    with pytest.raises(MapFormatError):
        load_map(tmp_path / 'nonexistent.yaml')


@settings(max_examples=25, deadline=None)
@given(hnp.arrays(np.int8, hnp.array_shapes(min_dims=2, max_dims=2, max_side=12),
                  elements=st.sampled_from([-1, 0, 100])),
       st.sampled_from(['trinary', 'scale', 'raw']))
def test_round_trip_preserves_every_cell(tmp_path_factory, data, mode):
    tmp = tmp_path_factory.mktemp('rt')
    yaml_path = save_map(tmp / 'map', data, 0.05, (0.5, -1.25), mode=mode)
    m = load_map(yaml_path)
    assert m.mode == mode
    np.testing.assert_array_equal(m.data, data)
    assert m.origin_xy == (0.5, -1.25)


@pytest.mark.parametrize('name', REAL_MAPS)
def test_real_maps_load_and_round_trip(shared_dir, tmp_path, name):
    m = load_map(shared_dir / 'data' / 'maps' / f'{name}.yaml')
    assert m.data.ndim == 2 and m.data.size > 0
    assert set(np.unique(m.data)) <= {-1, 0, 100}
    assert (m.data == 0).sum() > 0 and (m.data == 100).sum() > 0
    yaml_path = save_map(tmp_path / name, m.data, m.resolution, m.origin_xy,
                         m.occupied_thresh, m.free_thresh)
    np.testing.assert_array_equal(load_map(yaml_path).data, m.data)


def test_turtlebot3_world_facts(shared_dir):
    m = load_map(shared_dir / 'data' / 'maps' / 'turtlebot3_world.yaml')
    assert (m.width, m.height) == (384, 384)
    assert m.origin_xy == (-10.0, -10.0)
    # the map's outside is unknown (pixel 205); a pillar stands at the arena centre (0, 0) and
    # world (-0.5, 0) is free floor: with the rows flipped, data[iy, ix] has iy counted from y_min
    assert m.data[0, 0] == -1
    iy0 = int((0.0 - m.origin_xy[1]) / m.resolution)
    assert (m.data[iy0 - 3:iy0 + 3, 197:203] == 100).any()
    assert m.data[iy0, int((-0.5 - m.origin_xy[0]) / m.resolution)] == 0


def test_three_rooms_row_flip_matches_image(shared_dir):
    path = shared_dir / 'data' / 'maps' / 'three_rooms.yaml'
    m = load_map(path)
    pixels = np.asarray(Image.open(shared_dir / 'data' / 'maps' / 'three_rooms.png'))
    expected = np.where(pixels[::-1] > 127, 0, 100)
    np.testing.assert_array_equal(m.data, expected)

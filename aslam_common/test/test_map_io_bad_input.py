"""Bad map files: every one a MapFormatError naming the file (and key), never another error."""

import io
import time

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import numpy as np
from PIL import Image
import pytest
import yaml

from aslam_common.map_io import MAX_MAP_PIXELS, MapFormatError, MapImage, load_map

GOOD_YAML = {'image': 'm.pgm', 'resolution': 0.05, 'origin': [1.0, -2.0, 0.0], 'negate': 0,
             'occupied_thresh': 0.65, 'free_thresh': 0.196}


def _image_bytes(fmt='PPM', size=(9, 7)):
    rng = np.random.default_rng(0)
    pixels = rng.choice(np.array([0, 205, 254], np.uint8), size=size[::-1])
    buf = io.BytesIO()
    Image.fromarray(pixels, mode='L').save(buf, format=fmt)
    return buf.getvalue()


def _write(tmp_path, image=None, name='m.pgm', **meta):
    doc = dict(GOOD_YAML, image=name, **meta)
    (tmp_path / name).write_bytes(_image_bytes() if image is None else image)
    path = tmp_path / 'm.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


def test_a_pgm_header_of_99999_squared_is_refused_before_decoding(tmp_path):
    path = _write(tmp_path, b'P5\n99999 99999\n255\n' + bytes(100))
    t0 = time.monotonic()
    with pytest.raises(MapFormatError, match=r'm\.pgm: too large'):
        load_map(path)
    assert time.monotonic() - t0 < 1.0
    side = int(MAX_MAP_PIXELS ** 0.5) + 1       # over our bound, under PIL's bomb limit
    _write(tmp_path, f'P5\n{side} {side}\n255\n'.encode() + bytes(100))
    with pytest.raises(MapFormatError, match=rf'{side} x {side} pixels, the limit is'):
        load_map(path)


def test_a_cut_pgm_names_the_sizes(tmp_path):
    path = _write(tmp_path, b'P5\n100 100\n255\n' + bytes(100))
    with pytest.raises(MapFormatError, match='m.pgm: truncated: its header says 100 x 100, '
                                             'which needs 10,015 bytes; the file has 115'):
        load_map(path)
    png = _image_bytes('PNG', (200, 200))
    _write(tmp_path, png[:len(png) // 2], name='m.png')
    with pytest.raises(MapFormatError, match='m.png'):
        load_map(tmp_path / 'm.yaml')


@pytest.mark.parametrize('key, value, says', [
    ('origin', ['a', 'b', 'c'], "key 'origin' must be [x, y, yaw] finite numbers, got ['a',"),
    ('origin', [0.0], "key 'origin'"),
    ('origin', {'x': 1}, "key 'origin'"),
    ('origin', [0, 0, '.nan'], "key 'origin'"),
    ('resolution', 'fine', "key 'resolution' is not a number"),
    ('resolution', -0.05, 'resolution must be > 0'),
    ('negate', 'maybe', "key 'negate' must be 0 or 1"),
    ('mode', 'colour', "key 'mode' must be one of"),
    ('free_thresh', 0.9, 'need 0 <= free_thresh <= occupied_thresh <= 1'),
    ('occupied_thresh', [1], "key 'occupied_thresh' is not a number"),
    ('image', ['x.pgm'], "key 'image' must be a file name"),
])
def test_bad_yaml_values_name_the_key_and_the_file(tmp_path, key, value, says):
    path = _write(tmp_path)
    doc = dict(GOOD_YAML, **{key: value})
    path.write_text(yaml.safe_dump(doc).replace("'.nan'", '.nan'))
    with pytest.raises(MapFormatError) as info:
        load_map(path)
    assert str(path) in str(info.value) and says in str(info.value), info.value


def test_not_yaml_and_not_an_image_name_the_file(tmp_path):
    path = tmp_path / 'm.yaml'
    path.write_text('image: [unclosed\n')
    with pytest.raises(MapFormatError, match='m.yaml'):
        load_map(path)
    path = _write(tmp_path, b'this is no image')
    with pytest.raises(MapFormatError, match='m.pgm'):
        load_map(path)


def _mutate(data, cut, flips):
    data = bytearray(data[:max(0, int(len(data) * cut))] if cut < 1.0 else data)
    for pos, value in flips:
        if data:
            data[pos % len(data)] = value
    return bytes(data)


FLIPS = st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=6)
VALUES = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                   st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                   st.lists(st.one_of(st.floats(), st.text(max_size=3), st.integers()),
                            max_size=4))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(fmt=st.sampled_from(['PPM', 'PNG']), cut=st.floats(0.0, 1.0), image_flips=FLIPS,
       yaml_cut=st.floats(0.5, 1.0), yaml_flips=FLIPS,
       overrides=st.dictionaries(st.sampled_from(sorted(GOOD_YAML) + ['mode']), VALUES,
                                 max_size=2))
def test_fuzz_map_loader_parses_or_raises_map_format_error(tmp_path, fmt, cut, image_flips,
                                                           yaml_cut, yaml_flips, overrides):
    """Cut and flipped images, cut and flipped YAML, random values: a map or MapFormatError."""
    name = 'f.pgm' if fmt == 'PPM' else 'f.png'
    (tmp_path / name).write_bytes(_mutate(_image_bytes(fmt), cut, image_flips))
    doc = dict(GOOD_YAML, image=name)
    doc.update({k: v for k, v in overrides.items() if k != 'image'})
    text = yaml.safe_dump(doc).encode()
    (tmp_path / 'f.yaml').write_bytes(_mutate(text, yaml_cut, yaml_flips))
    t0 = time.monotonic()
    try:
        result = load_map(tmp_path / 'f.yaml')
    except MapFormatError as exc:
        assert 'f.yaml' in str(exc), exc     # names the yaml (and the image, if that is bad)
    else:
        assert isinstance(result, MapImage) and result.data.dtype == np.int8
    assert time.monotonic() - t0 < 2.0

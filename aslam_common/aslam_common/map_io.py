"""Read and write occupancy maps in the nav2 map_server format (YAML + PGM/PNG image).

Semantics follow nav2_map_server's map_io (see reference/peer_systems.md §2.5):

- loading: ``shade`` = mean of the colour channels in [0, 1] (in trinary mode the inverted
  alpha is averaged in as well); ``occ = shade`` if ``negate`` else ``1 - shade``;
  trinary: ``occ > occupied_thresh`` → 100, ``occ < free_thresh`` → 0, else −1;
  scale: like trinary, but between the thresholds a linear 0..100 value and a transparent
  pixel is −1; raw: the pixel value itself (0..100, else −1).
- saving (trinary): −1 or > 100 → 205, ≤ round(free·100) → 254, ≥ round(occ·100) → 0,
  anything else → 205.
- the image's top row is the map's last row: ``data[0]`` is the bottom row (lowest y), as in
  nav_msgs/OccupancyGrid, and ``origin`` is the pose of the lower-left pixel.
"""

from dataclasses import dataclass, field
import math
import os
import pathlib
import tempfile
import warnings

import numpy as np
from PIL import Image
import yaml

MODES = ('trinary', 'scale', 'raw')
UNKNOWN = -1
FREE = 0
OCCUPIED = 100
TRINARY_FREE_THRESH_MAX = 0.196
MAX_MAP_PIXELS = 64_000_000     # 400 x 400 m at 0.05 m; decoding needs ~40 bytes per pixel
MAX_MAP_SIDE_HINT = '400 x 400 m map at 0.05 m/cell'
MAX_YAML_BYTES = 1_000_000


@dataclass
class MapImage:
    """An occupancy map as nav_msgs/OccupancyGrid holds it, plus its YAML metadata."""

    data: np.ndarray            # int8 (H, W), row 0 = bottom (lowest y); 0..100 or -1
    resolution: float           # m/cell
    origin_xy: tuple            # world position of the lower-left corner of cell (0, 0)
    origin_yaw: float = 0.0
    occupied_thresh: float = 0.65
    free_thresh: float = 0.25
    negate: bool = False
    mode: str = 'trinary'
    image_path: str = ''
    extra: dict = field(default_factory=dict)   # YAML keys nav2 does not know

    @property
    def width(self):
        return int(self.data.shape[1])

    @property
    def height(self):
        return int(self.data.shape[0])


class MapFormatError(ValueError):
    """A map YAML or image that cannot be read as a nav2 map."""


def _image_channels(img):
    """Return (mean colour shade in [0, 1] (H, W), alpha in [0, 1] (H, W) or None)."""
    if img.mode == 'P':
        img = img.convert('RGBA' if 'transparency' in img.info else 'RGB')
    if img.mode in ('I', 'I;16', 'I;16B', 'I;16L', 'F'):
        arr = np.asarray(img, dtype=np.float64)
        peak = 65535.0 if img.mode.startswith('I') and arr.max() > 255 else 255.0
        return np.clip(arr / peak, 0.0, 1.0), None
    if img.mode == '1':
        img = img.convert('L')
    if img.mode not in ('L', 'LA', 'RGB', 'RGBA'):
        img = img.convert('RGBA')
    arr = np.asarray(img, dtype=np.float64) / 255.0
    if img.mode == 'L':
        return arr, None
    if img.mode == 'LA':
        return arr[..., 0], arr[..., 1]
    if img.mode == 'RGB':
        return arr.mean(axis=2), None
    return arr[..., :3].mean(axis=2), arr[..., 3]


def image_to_grid(img, mode='trinary', negate=False, occupied_thresh=0.65, free_thresh=0.25):
    """Convert a PIL image to int8 occupancy data (row 0 = image bottom) as map_server does."""
    if mode not in MODES:
        raise MapFormatError(f'mode must be one of {MODES}, got {mode!r}')
    shade, alpha = _image_channels(img)
    if mode == 'raw':
        value = np.round(shade * 255.0)
        grid = np.where((value >= FREE) & (value <= OCCUPIED), value, UNKNOWN)
    else:
        if mode == 'trinary' and alpha is not None:
            # map_server averages the inverted alpha into the colour channels in trinary mode
            # (grey images count as three equal channels, as in ImageMagick)
            shade = (shade * 3.0 + (1.0 - alpha)) / 4.0
        occ = shade if negate else 1.0 - shade
        grid = np.full(shade.shape, UNKNOWN, dtype=np.float64)
        if mode == 'scale':
            span = max(occupied_thresh - free_thresh, 1e-9)
            grid = np.rint((occ - free_thresh) / span * 100.0)
        grid = np.where(occ > occupied_thresh, OCCUPIED, grid)
        grid = np.where(occ < free_thresh, FREE, grid)
        if mode == 'scale' and alpha is not None:
            grid = np.where(alpha < 1.0, UNKNOWN, grid)
    return np.ascontiguousarray(np.flipud(grid).astype(np.int8))


def grid_to_image(data, mode='trinary', occupied_thresh=0.65, free_thresh=0.25):
    """Convert int8 occupancy data (row 0 = bottom) to the PIL image map_saver writes."""
    if mode not in MODES:
        raise MapFormatError(f'mode must be one of {MODES}, got {mode!r}')
    cells = np.flipud(np.asarray(data).astype(np.int16))
    unknown = (cells < 0) | (cells > 100)
    if mode == 'trinary':
        pixels = np.full(cells.shape, 205, dtype=np.uint8)
        pixels[cells <= round(free_thresh * 100)] = 254
        pixels[cells >= round(occupied_thresh * 100)] = 0
        pixels[unknown] = 205
        return Image.fromarray(pixels, mode='L')
    if mode == 'raw':
        pixels = np.where(unknown, 255, cells).astype(np.uint8)
        return Image.fromarray(pixels, mode='L')
    grey = np.round((100 - np.clip(cells, 0, 100)) / 100.0 * 255.0).astype(np.uint8)
    alpha = np.where(unknown, 0, 255).astype(np.uint8)
    return Image.fromarray(np.stack([grey, alpha], axis=2), mode='LA')


def _atomic_write(path, write):
    """Call write(tmp_path) then rename the finished file onto path."""
    path = pathlib.Path(path)
    fd, tmp = tempfile.mkstemp(prefix='.' + path.name + '.', dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_map(prefix, data_int8, resolution, origin_xy, occupied_thresh=0.65, free_thresh=0.25,
             mode='trinary', image_format='pgm', origin_yaw=0.0, extra=None):
    """Write ``<prefix>.yaml`` and ``<prefix>.<image_format>`` atomically; return the yaml path.

    ``data_int8`` is (H, W) with row 0 = bottom; the thresholds (0..1) decide which cell values
    become free / occupied pixels. ``extra`` adds YAML keys (nav2 ignores them).
    """
    data = np.asarray(data_int8)
    if data.ndim != 2 or data.size == 0:
        raise MapFormatError(f'map data must be a non-empty 2-D array, got shape {data.shape}')
    if not resolution > 0:
        raise MapFormatError(f'resolution must be > 0, got {resolution}')
    if not 0.0 <= free_thresh < occupied_thresh <= 1.0:
        raise MapFormatError('need 0 <= free_thresh < occupied_thresh <= 1, got '
                             f'{free_thresh}, {occupied_thresh}')
    if mode == 'scale' and image_format == 'pgm':
        image_format = 'png'   # scale mode needs alpha for unknown cells
    prefix = pathlib.Path(prefix)
    prefix.parent.mkdir(parents=True, exist_ok=True)
    image_path = prefix.with_name(prefix.name + '.' + image_format)
    yaml_path = prefix.with_name(prefix.name + '.yaml')
    img = grid_to_image(data, mode, occupied_thresh, free_thresh)
    pil_format = 'PPM' if image_format == 'pgm' else image_format.upper()
    _atomic_write(image_path, lambda tmp: img.save(tmp, format=pil_format))
    if mode == 'trinary':
        # The trinary pixels are fixed (0 / 205 / 254); the yaml thresholds only have to read
        # them back. 205 means occ = 0.196, so a free_thresh above that (map_saver's default
        # 0.25) would load unknown cells as free: write at most 0.196, as nav2's own maps do.
        free_thresh = min(free_thresh, TRINARY_FREE_THRESH_MAX)
        occupied_thresh = min(occupied_thresh, 0.99)
    meta = {
        'image': image_path.name,
        'mode': mode,
        'resolution': float(resolution),
        'origin': [float(origin_xy[0]), float(origin_xy[1]), float(origin_yaw)],
        'negate': 0,
        'occupied_thresh': float(occupied_thresh),
        'free_thresh': float(free_thresh),
    }
    meta.update(extra or {})
    text = yaml.safe_dump(meta, default_flow_style=None, sort_keys=False)
    _atomic_write(yaml_path, lambda tmp: pathlib.Path(tmp).write_text(text))
    return str(yaml_path)


def _number(meta, key, default=None, where=''):
    value = meta.get(key, default)
    if value is None:
        raise MapFormatError(f'{where}map yaml lacks {key!r}')
    try:
        value = float(value)
    except (TypeError, ValueError, OverflowError):
        raise MapFormatError(f'{where}map yaml key {key!r} is not a number: {value!r}') from None
    if not math.isfinite(value):
        raise MapFormatError(f'{where}map yaml key {key!r} is not finite: {value!r}')
    return value


def _origin(meta, where):
    origin = meta.get('origin', [0.0, 0.0, 0.0])
    try:
        if not isinstance(origin, (list, tuple)) or not 2 <= len(origin) <= 3:
            raise ValueError
        values = [float(v) for v in origin]
        if not all(math.isfinite(v) for v in values):
            raise ValueError
    except (TypeError, ValueError, OverflowError):
        raise MapFormatError(f"{where}map yaml key 'origin' must be [x, y, yaw] finite "
                             f'numbers, got {origin!r}') from None
    return values + [0.0] * (3 - len(values))


def _check_image_size(img, image_path, where=''):
    """Refuse an image too large to hold, or a raw PGM/PPM shorter than its header says."""
    width, height = img.size
    if width < 1 or height < 1 or width * height > MAX_MAP_PIXELS:
        raise MapFormatError(f'{where}map image {image_path}: {width} x {height} pixels, the '
                             f'limit is {MAX_MAP_PIXELS:,} (a {MAX_MAP_SIDE_HINT})')
    if img.format == 'PPM' and getattr(img, 'tile', None):
        # raw P5/P6: the pixel bytes follow the header; a short file is a cut one
        offset = img.tile[0][2]
        sample_bytes = 2 if img.mode.startswith('I') else 1
        channels = len(img.getbands())
        need = offset + width * height * channels * sample_bytes
        have = image_path.stat().st_size
        if img.tile[0][0] == 'raw' and have < need:
            raise MapFormatError(f'{where}map image {image_path}: truncated: its header says '
                                 f'{width} x {height}, which needs {need:,} bytes; the file '
                                 f'has {have:,}')


def load_map(yaml_path):
    """Read a nav2 map YAML and its image; return a MapImage (data row 0 = bottom).

    Every error is a MapFormatError naming the file (and the YAML key, if one is wrong);
    images over MAX_MAP_PIXELS are refused from their header, before any decoding.
    """
    yaml_path = pathlib.Path(yaml_path)
    where = f'{yaml_path}: '
    try:
        if yaml_path.stat().st_size > MAX_YAML_BYTES:
            raise MapFormatError(f'{where}larger than {MAX_YAML_BYTES} bytes: not a map yaml')
        meta = yaml.safe_load(yaml_path.read_text(errors='replace'))
    except (OSError, yaml.YAMLError, RecursionError, ValueError) as exc:
        if isinstance(exc, MapFormatError):
            raise
        raise MapFormatError(f'cannot read map yaml {yaml_path}: {_one_line(exc)}') from None
    if not isinstance(meta, dict) or 'image' not in meta:
        raise MapFormatError(f'{where}not a map yaml (no "image" key)')
    resolution = _number(meta, 'resolution', where=where)
    if resolution <= 0:
        raise MapFormatError(f'{where}resolution must be > 0')
    origin = _origin(meta, where)
    occupied_thresh = _number(meta, 'occupied_thresh', 0.65, where)
    free_thresh = _number(meta, 'free_thresh', 0.25, where)
    if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
        raise MapFormatError(f'{where}need 0 <= free_thresh <= occupied_thresh <= 1, got '
                             f'{free_thresh}, {occupied_thresh}')
    negate = meta.get('negate', 0)
    if negate not in (0, 1, True, False):
        raise MapFormatError(f"{where}map yaml key 'negate' must be 0 or 1, got {negate!r}")
    negate = bool(negate)
    mode = str(meta.get('mode', 'trinary')).lower()
    if mode not in MODES:
        raise MapFormatError(f"{where}map yaml key 'mode' must be one of {MODES}, got "
                             f'{meta.get("mode")!r}')
    if not isinstance(meta['image'], str) or not meta['image']:
        raise MapFormatError(f"{where}map yaml key 'image' must be a file name, got "
                             f'{meta["image"]!r}')
    image_path = pathlib.Path(meta['image'])
    if not image_path.is_absolute():
        image_path = yaml_path.parent / image_path
    try:
        with Image.open(image_path) as img:
            _check_image_size(img, image_path, where)
            with warnings.catch_warnings():
                warnings.simplefilter('error', Image.DecompressionBombWarning)
                img.load()
            data = image_to_grid(img, mode, negate, occupied_thresh, free_thresh)
    except MapFormatError:
        raise
    except Image.DecompressionBombError as exc:     # from the header, at open
        raise MapFormatError(f'{where}map image {image_path}: too large: {_one_line(exc)} (this '
                             f'loader takes at most {MAX_MAP_PIXELS:,})') from None
    except OSError as exc:
        raise MapFormatError(f'{where}cannot read map image {image_path}: '
                             f'{exc.strerror or _one_line(exc)}') from None
    except Exception as exc:  # noqa: BLE001 - any decoder failure on a bad file is bad input
        raise MapFormatError(f'{where}cannot decode map image {image_path}: '
                             f'{type(exc).__name__}: {_one_line(exc)}') from None
    known = {'image', 'mode', 'resolution', 'origin', 'negate', 'occupied_thresh', 'free_thresh'}
    return MapImage(data=data, resolution=resolution, origin_xy=(origin[0], origin[1]),
                    origin_yaw=origin[2], occupied_thresh=occupied_thresh,
                    free_thresh=free_thresh, negate=negate, mode=mode,
                    image_path=str(image_path),
                    extra={k: v for k, v in meta.items() if k not in known})


def _one_line(exc):
    return ' '.join(str(exc).split())[:300]

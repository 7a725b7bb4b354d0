"""Scan profiles (GET_PROFILE replies): parser and builder for any PROFILEFORMAT mask.

Layout after the service word (83 01): W format, W sector count, then the profile-scope
words PROFILESENT, PROFILECOUNT, LAYERNUM (if their bits are set), then per sector
SECTORNUM, DIRSTEP, POINTNUM, TSTART, STARTDIR, the interleaved per-point words
(DISTANCE, DIRECTION, ECHO), TEND, ENDDIR, and finally the 4-byte SENSTAT block. Points are
read with one numpy view per sector, so a 2881-point profile costs microseconds.
"""

import dataclasses
import enum
import struct

import numpy as np

from .codec import UspError
from .limits import MAX_SECTORS
from .services import REPLY_BIT, Service, parse_mode_byte

PROFILE_REPLY = REPLY_BIT | Service.GET_PROFILE


class Field(enum.IntFlag):
    PROFILESENT = 0x0001
    PROFILECOUNT = 0x0002
    LAYERNUM = 0x0004
    SECTORNUM = 0x0008
    DIRSTEP = 0x0010
    POINTNUM = 0x0020
    TSTART = 0x0040
    STARTDIR = 0x0080
    DISTANCE = 0x0100
    DIRECTION = 0x0200
    ECHO = 0x0400
    TEND = 0x0800
    ENDDIR = 0x1000
    SENSTAT = 0x2000


KNOWN_BITS = 0x3FFF
RANGE_FORMAT = 0x39FF
RANGE_ECHO_FORMAT = 0x3DFF
# Plain ints in the hot paths: IntFlag arithmetic costs microseconds per operation.
_HEAD_FIELDS = tuple(int(f) for f in (Field.PROFILESENT, Field.PROFILECOUNT, Field.LAYERNUM))
_SECTOR_HEAD = tuple(int(f) for f in (Field.SECTORNUM, Field.DIRSTEP, Field.POINTNUM,
                                      Field.TSTART, Field.STARTDIR))
_POINT_FIELDS = tuple(int(f) for f in (Field.DISTANCE, Field.DIRECTION, Field.ECHO))
_SECTOR_TAIL = tuple(int(f) for f in (Field.TEND, Field.ENDDIR))
_POINTNUM = int(Field.POINTNUM)
_SENSTAT = int(Field.SENSTAT)
_SECTOR_NAMES = ('sector_num', 'step_ticks', 'n_points', 't_start_ms', 'start_dir_ticks')
_POINT_NAMES = ('distance_raw', 'direction_raw', 'echo_raw')
_TAIL_NAMES = ('t_end_ms', 'end_dir_ticks')


class ProfileError(UspError):
    """A GET_PROFILE payload that does not match its own PROFILEFORMAT."""


@dataclasses.dataclass
class Sector:
    """One sector of a profile; fields absent from the format are None."""

    sector_num: int | None = None
    step_ticks: int | None = None
    n_points: int = 0
    t_start_ms: int | None = None
    start_dir_ticks: int | None = None
    distance_raw: np.ndarray | None = None
    direction_raw: np.ndarray | None = None
    echo_raw: np.ndarray | None = None
    t_end_ms: int | None = None
    end_dir_ticks: int | None = None


@dataclasses.dataclass
class Profile:
    """A decoded scan profile; raw device units (1/256 m, 1/16 deg, ms)."""

    profile_format: int
    sectors: list
    profile_sent: int | None = None
    profile_count: int | None = None
    layer: int | None = None
    status: bytes | None = None

    @property
    def sensor_mode(self):
        return None if self.status is None else parse_mode_byte(self.status[3])[0]

    @property
    def motor_mode(self):
        return None if self.status is None else parse_mode_byte(self.status[3])[1]


def point_words(profile_format):
    """Return how many words each point carries under this format."""
    return sum(1 for f in _POINT_FIELDS if profile_format & f)


def _check_format(profile_format):
    if profile_format & ~KNOWN_BITS:
        raise ProfileError(f'PROFILEFORMAT 0x{profile_format:04X} has unknown bits 14-15')


def parse_profile(payload, points_hint=None):
    """Decode a GET_PROFILE payload (starting 83 01) into a Profile.

    Without POINTNUM in the format the point count comes from the payload length (one
    sector) or from `points_hint` (a list of counts per sector). Raises ProfileError for
    anything inconsistent, including trailing bytes.
    """
    size = len(payload)
    if size < 6:
        raise ProfileError(f'profile of {size} bytes is shorter than its header')
    service, fmt, n_sectors = struct.unpack_from('>3H', payload, 0)
    if service != PROFILE_REPLY:
        raise ProfileError(f'service 0x{service:04X} is not a GET_PROFILE reply')
    _check_format(fmt)
    if n_sectors > MAX_SECTORS:
        raise ProfileError(f'{n_sectors} sectors (the device has at most {MAX_SECTORS})')
    pos = 6
    head = []
    for field in _HEAD_FIELDS:
        if fmt & field:
            head.append(_word(payload, pos))
            pos += 2
        else:
            head.append(None)
    per_point = point_words(fmt)
    tail_words = sum(1 for f in _SECTOR_TAIL if fmt & f)
    status_len = 4 if fmt & _SENSTAT else 0
    sectors = []
    for index in range(n_sectors):
        sector = Sector()
        for field, name in zip(_SECTOR_HEAD, _SECTOR_NAMES):
            if fmt & field:
                setattr(sector, name, _word(payload, pos))
                pos += 2
        if not fmt & _POINTNUM:
            sector.n_points = _points_without_pointnum(
                index, n_sectors, points_hint, size - pos - 2 * tail_words - status_len,
                per_point)
        n = sector.n_points
        if per_point and n:
            end = pos + 2 * per_point * n
            if end > size:
                raise ProfileError(f'sector {index}: {n} points overrun the payload')
            block = np.frombuffer(payload, dtype='>u2', count=per_point * n, offset=pos)
            block = block.reshape(n, per_point)
            column = 0
            for field, name in zip(_POINT_FIELDS, _POINT_NAMES):
                if fmt & field:
                    setattr(sector, name, block[:, column])
                    column += 1
            pos = end
        for field, name in zip(_SECTOR_TAIL, _TAIL_NAMES):
            if fmt & field:
                setattr(sector, name, _word(payload, pos))
                pos += 2
        sectors.append(sector)
    status = None
    if status_len:
        if pos + 4 > size:
            raise ProfileError('profile ends inside SENSTAT')
        status = bytes(payload[pos:pos + 4])
        pos += 4
    if pos != size:
        raise ProfileError(f'{size - pos} trailing bytes after the profile')
    return Profile(fmt, sectors, head[0], head[1], head[2], status)


def _word(payload, pos):
    if pos + 2 > len(payload):
        raise ProfileError(f'profile ends at byte {len(payload)}, needed a word at {pos}')
    return payload[pos] << 8 | payload[pos + 1]


def _points_without_pointnum(index, n_sectors, points_hint, remaining, per_point):
    if points_hint is not None:
        if index >= len(points_hint):
            raise ProfileError(f'no point count for sector {index} (format lacks POINTNUM)')
        return int(points_hint[index])
    if n_sectors != 1:
        raise ProfileError('several sectors without POINTNUM and no point-count hint')
    if per_point == 0:
        return 0
    if remaining < 0 or remaining % (2 * per_point):
        raise ProfileError('profile length does not fit whole points')
    return remaining // (2 * per_point)


def expected_length(payload):
    """Return the payload length a profile's own header implies, or None if it cannot tell.

    Cheap structural check used by the stream decoder's validator: it reads only the sector
    headers, never the points.
    """
    if len(payload) < 6:
        return None
    fmt, n_sectors = struct.unpack_from('>2H', payload, 2)
    if fmt & ~KNOWN_BITS or n_sectors > MAX_SECTORS:
        return -1
    if not fmt & _POINTNUM:
        return None
    pos = 6 + 2 * sum(1 for f in _HEAD_FIELDS if fmt & f)
    before = sum(1 for f in _SECTOR_HEAD if fmt & f)
    pointnum_at = 2 * sum(1 for f in _SECTOR_HEAD[:2] if fmt & f)
    per_point = point_words(fmt)
    tail = 2 * sum(1 for f in _SECTOR_TAIL if fmt & f)
    for _ in range(n_sectors):
        if pos + pointnum_at + 2 > len(payload):
            return -1
        n = _word(payload, pos + pointnum_at)
        pos += 2 * before + 2 * per_point * n + tail
    return pos + (4 if fmt & _SENSTAT else 0)


def build_profile(profile):
    """Encode a Profile as a GET_PROFILE payload (the device side; also used in tests)."""
    fmt = profile.profile_format
    _check_format(fmt)
    if len(profile.sectors) > MAX_SECTORS:
        raise ProfileError(f'{len(profile.sectors)} sectors (at most {MAX_SECTORS})')
    parts = [struct.pack('>3H', PROFILE_REPLY, fmt, len(profile.sectors))]
    for field, value in zip(_HEAD_FIELDS, (profile.profile_sent, profile.profile_count,
                                           profile.layer)):
        if fmt & field:
            parts.append(struct.pack('>H', (value or 0) & 0xFFFF))
    for sector in profile.sectors:
        n = int(sector.n_points)
        for field, value in zip(_SECTOR_HEAD, (sector.sector_num, sector.step_ticks, n,
                                               sector.t_start_ms, sector.start_dir_ticks)):
            if fmt & field:
                parts.append(struct.pack('>H', (value or 0) & 0xFFFF))
        columns = []
        for field, values in zip(_POINT_FIELDS, (sector.distance_raw, sector.direction_raw,
                                                 sector.echo_raw)):
            if fmt & field:
                column = np.zeros(n, np.uint16) if values is None else np.asarray(values)
                if column.shape != (n,):
                    raise ProfileError(f'{Field(field).name}: {column.shape} values for {n} '
                                       'points')
                columns.append(column.astype('>u2'))
        if columns and n:
            parts.append(np.stack(columns, axis=1).astype('>u2').tobytes())
        for field, value in zip(_SECTOR_TAIL, (sector.t_end_ms, sector.end_dir_ticks)):
            if fmt & field:
                parts.append(struct.pack('>H', (value or 0) & 0xFFFF))
    if fmt & _SENSTAT:
        status = profile.status or bytes(4)
        if len(status) != 4:
            raise ProfileError('SENSTAT must be 4 bytes')
        parts.append(bytes(status))
    return b''.join(parts)

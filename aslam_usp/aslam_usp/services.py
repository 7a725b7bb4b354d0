"""USP service codes of the LD-OEM 1000, request builders and reply parsers.

A service is written as one word: code << 8 | subcode. A reply carries code | 0x80 and the
same subcode. Parameters are big-endian 16-bit words; byte-sized values sit in the low byte.
Both the driver (requests, reply parsing) and the emulator (request parsing, replies) use
these helpers, so the wire layout is written down once.
"""

import enum
import struct

from .codec import UspError

REPLY_BIT = 0x8000


class Service(enum.IntEnum):
    GET_IDENTIFICATION = 0x0101
    GET_STATUS = 0x0102
    GET_SIGNAL = 0x0104
    SET_SIGNAL = 0x0105
    SET_CONFIG = 0x0201
    GET_CONFIG = 0x0202
    SET_TIME_ABS = 0x0203
    SET_TIME_REL = 0x0204
    GET_SYNC_CLOCK = 0x0205
    SET_FILTER = 0x0209
    SET_FUNCTION = 0x020A
    GET_FUNCTION = 0x020B
    GET_PROFILE = 0x0301
    CANCEL_PROFILE = 0x0302
    DO_RESET = 0x0401
    TRANS_IDLE = 0x0402
    TRANS_ROTATE = 0x0403
    TRANS_MEASURE = 0x0404


class SensorMode(enum.IntEnum):
    IDLE = 1
    ROTATE = 2
    MEASURE = 3
    ERROR = 4


class MotorMode(enum.IntEnum):
    OK = 0x0
    SPIN_TOO_LOW = 0x4
    SPIN_TOO_HIGH = 0x9
    FAULT = 0xB


class SectorFunction(enum.IntEnum):
    NOT_INITIALIZED = 0
    NO_MEASUREMENT = 1
    RESERVED = 2
    NORMAL_MEASUREMENT = 3
    REFERENCE_MEASUREMENT = 4


CONFIG_KEY_ETHERNET = 0x0005
CONFIG_KEY_GLOBAL = 0x0010

IDENTIFICATION_ITEMS = {
    0x0000: 'sensor_part_number', 0x0001: 'sensor_name', 0x0002: 'sensor_version',
    0x0003: 'sensor_serial_number', 0x0004: 'edm_serial_number',
    0x0010: 'firmware_part_number', 0x0011: 'firmware_name', 0x0012: 'firmware_version',
    0x0020: 'application_part_number', 0x0021: 'application_name',
    0x0022: 'application_version',
}

TRANS_MEASURE_RESULTS = {
    0: 'measuring',
    1: 'max pulse frequency too high',
    2: 'mean pulse frequency too high',
    3: 'sector borders not configured correctly',
    4: 'sector borders not a multiple of the angle step',
}

RESET_HALT_TO_IDLE = 2


def pack(service, *words):
    """Build a payload from a service word and 16-bit parameter words."""
    try:
        return struct.pack(f'>{1 + len(words)}H', service, *words)
    except struct.error as exc:
        raise UspError(f'cannot pack words {words!r}: {exc}') from None


def service_of(payload):
    """Return the service word (code << 8 | subcode) of a payload."""
    if len(payload) < 2:
        raise UspError('payload shorter than its service code')
    return payload[0] << 8 | payload[1]


def words(payload, start=2, count=None):
    """Return big-endian 16-bit words of a payload from byte `start`."""
    available = (len(payload) - start) // 2
    if count is None:
        count = available
    if count > available or start < 0:
        raise UspError(f'payload of {len(payload)} bytes lacks {count} words at {start}')
    return struct.unpack_from(f'>{count}H', payload, start)


def reply_service(service):
    """Return the service word a reply to `service` carries."""
    return service | REPLY_BIT


def service_name(service):
    """Return a readable name of a service or reply word."""
    try:
        name = Service(service & ~REPLY_BIT).name
    except ValueError:
        return f'0x{service:04X}'
    return name + ('_REPLY' if service & REPLY_BIT else '')


# Requests (host -> device).

def get_identification(item):
    return pack(Service.GET_IDENTIFICATION, item)


def get_status():
    return pack(Service.GET_STATUS)


def get_config(key=CONFIG_KEY_GLOBAL):
    return pack(Service.GET_CONFIG, key)


def set_config_global(sensor_id, motor_hz, step_ticks):
    return pack(Service.SET_CONFIG, CONFIG_KEY_GLOBAL, sensor_id, motor_hz, step_ticks)


def get_function(sector):
    return pack(Service.GET_FUNCTION, sector)


def set_function(sector, function, stop_ticks, flash=False):
    return pack(Service.SET_FUNCTION, sector, function, stop_ticks, 1 if flash else 0)


def trans_idle():
    return pack(Service.TRANS_IDLE)


def trans_rotate(motor_hz=0):
    return pack(Service.TRANS_ROTATE, motor_hz)


def trans_measure():
    return pack(Service.TRANS_MEASURE)


def get_profile(count, profile_format):
    return pack(Service.GET_PROFILE, count, profile_format)


def cancel_profile():
    return pack(Service.CANCEL_PROFILE)


def set_time_abs(clock_ms):
    return pack(Service.SET_TIME_ABS, clock_ms & 0xFFFF)


def get_sync_clock():
    return pack(Service.GET_SYNC_CLOCK)


def do_reset(level=RESET_HALT_TO_IDLE):
    return pack(Service.DO_RESET, level)


def set_signal(portval=0):
    return pack(Service.SET_SIGNAL, portval)


# Replies (device -> host).

def status_block(sensor_mode, motor_mode=MotorMode.OK):
    """Return the 4-byte status block; byte 3 holds motor (high) and sensor (low) nibbles."""
    return bytes((0, 0, 0, (int(motor_mode) & 0xF) << 4 | (int(sensor_mode) & 0xF)))


def parse_mode_byte(byte):
    """Split a mode byte into (sensor_mode, motor_mode) integers."""
    return byte & 0x0F, byte >> 4


def parse_status(payload):
    """Return (sensor_mode, motor_mode) from a reply carrying a status block at [2..5]."""
    if len(payload) < 6:
        raise UspError(f'{service_name(service_of(payload))}: {len(payload)} bytes, no status')
    return parse_mode_byte(payload[5])


def parse_trans_measure(payload):
    """Return (sensor_mode, motor_mode, result_code) of a TRANS_MEASURE reply."""
    mode, motor = parse_status(payload)
    result = words(payload, 6, 1)[0] if len(payload) >= 8 else 0
    return mode, motor, result


def parse_identification(payload):
    """Return the ASCII identification string of a GET_IDENTIFICATION reply."""
    text = bytes(payload[2:]).split(b'\x00', 1)[0]
    return text.decode('ascii', errors='replace').strip()


def parse_global_config(payload):
    """Return (sensor_id, motor_hz, step_ticks) of a GET_CONFIG(global) reply."""
    key, sensor_id, motor_hz, step_ticks = words(payload, 2, 4)
    if key != CONFIG_KEY_GLOBAL:
        raise UspError(f'GET_CONFIG reply for key 0x{key:04X}, expected global (0x0010)')
    return sensor_id, motor_hz, step_ticks


def parse_function(payload):
    """Return (sector, function, stop_ticks) of a GET_FUNCTION reply."""
    return words(payload, 2, 3)


def parse_clock(payload):
    """Return the 16-bit device clock (ms) of a GET_SYNC_CLOCK or SET_TIME_* reply."""
    return words(payload, 2, 1)[0]


def first_word(payload):
    """Return the result/echo word at [2..3] of a reply, or None if it has none."""
    return words(payload, 2, 1)[0] if len(payload) >= 4 else None

"""Golden vectors: the byte-exact examples of the LD-OEM 1000 protocol notes, both directions.

Every telegram below is copied from reference/ld_oem_1000_protocol.md (the SICK telegram
listing as rebuilt from the public drivers), not produced by this code; the section of the
document stands next to each one. Each is checked against the encoder (request builders,
reply and profile builders, framing) and against the decoder (stream decoder and parsers), so
the driver and the emulator, which both use this package, cannot agree on a misreading.
"""

import numpy as np
import pytest

from aslam_usp import services as svc
from aslam_usp.angles import TICKS_PER_REV, device_to_laser_ticks, laser_to_device_ticks
from aslam_usp.codec import HEADER, HEADER_LEN, StreamDecoder, UspError, encode_telegram
from aslam_usp.profile import (
    RANGE_ECHO_FORMAT,
    RANGE_FORMAT,
    Field,
    Profile,
    ProfileError,
    Sector,
    build_profile,
    expected_length,
    parse_profile,
)
from aslam_usp.replies import plausible_reply
from aslam_usp.services import MotorMode, SectorFunction, SensorMode, Service


def frame_of(text):
    return bytes.fromhex(text)


def decode_one(frame):
    """Return the single payload the stream decoder finds in frame (whole and byte by byte)."""
    (payload,) = StreamDecoder().feed(frame)
    decoder = StreamDecoder()
    split = [p for i in range(len(frame)) for p in decoder.feed(frame[i:i + 1])]
    assert split == [payload]
    return payload


# §2.5 "Worked request examples": (request builder output, service, parameter words, frame).
REQUESTS = [
    pytest.param(svc.get_status(), Service.GET_STATUS, (),
                 '02 55 53 50 00 00 00 02 01 02 03', id='§2.5 GET_STATUS'),
    pytest.param(svc.get_identification(0x0001), Service.GET_IDENTIFICATION, (0x0001,),
                 '02 55 53 50 00 00 00 04 01 01 00 01 01',
                 id='§2.5 GET_IDENTIFICATION sensor name'),
    pytest.param(svc.get_config(svc.CONFIG_KEY_GLOBAL), Service.GET_CONFIG, (0x0010,),
                 '02 55 53 50 00 00 00 04 02 02 00 10 10', id='§2.5 GET_CONFIG global'),
    pytest.param(svc.get_config(svc.CONFIG_KEY_ETHERNET), Service.GET_CONFIG, (0x0005,),
                 '02 55 53 50 00 00 00 04 02 02 00 05 05', id='§2.5 GET_CONFIG Ethernet'),
    pytest.param(svc.set_config_global(1, 10, 8), Service.SET_CONFIG, (0x0010, 1, 10, 8),
                 '02 55 53 50 00 00 00 0A 02 01 00 10 00 01 00 0A 00 08 10',
                 id='§2.5 SET_CONFIG global ID 1, 10 Hz, 0.5 deg'),
    pytest.param(svc.get_function(0), Service.GET_FUNCTION, (0,),
                 '02 55 53 50 00 00 00 04 02 0B 00 00 09', id='§2.5 GET_FUNCTION sector 0'),
    pytest.param(svc.set_function(0, SectorFunction.NORMAL_MEASUREMENT, 0x10E0, flash=False),
                 Service.SET_FUNCTION, (0, 3, 0x10E0, 0),
                 '02 55 53 50 00 00 00 0A 02 0A 00 00 00 03 10 E0 00 00 FB',
                 id='§2.5 SET_FUNCTION sector 0 normal, stop 270 deg, temporary'),
    pytest.param(svc.trans_idle(), Service.TRANS_IDLE, (),
                 '02 55 53 50 00 00 00 02 04 02 06', id='§2.5 TRANS_IDLE'),
    pytest.param(svc.trans_rotate(0), Service.TRANS_ROTATE, (0,),
                 '02 55 53 50 00 00 00 04 04 03 00 00 07', id='§2.5 TRANS_ROTATE flash speed'),
    pytest.param(svc.trans_measure(), Service.TRANS_MEASURE, (),
                 '02 55 53 50 00 00 00 02 04 04 00', id='§2.5 TRANS_MEASURE'),
    pytest.param(svc.get_profile(0, RANGE_FORMAT), Service.GET_PROFILE, (0, 0x39FF),
                 '02 55 53 50 00 00 00 06 03 01 00 00 39 FF C4',
                 id='§2.5 GET_PROFILE continuous 0x39FF'),
    pytest.param(svc.get_profile(1, RANGE_ECHO_FORMAT), Service.GET_PROFILE, (1, 0x3DFF),
                 '02 55 53 50 00 00 00 06 03 01 00 01 3D FF C1',
                 id='§2.5 GET_PROFILE one profile 0x3DFF'),
    pytest.param(svc.cancel_profile(), Service.CANCEL_PROFILE, (),
                 '02 55 53 50 00 00 00 02 03 02 01', id='§2.5 CANCEL_PROFILE'),
    pytest.param(svc.set_signal(0), Service.SET_SIGNAL, (0,),
                 '02 55 53 50 00 00 00 04 01 05 00 00 04', id='§2.5 SET_SIGNAL all off'),
    pytest.param(svc.get_sync_clock(), Service.GET_SYNC_CLOCK, (),
                 '02 55 53 50 00 00 00 02 02 05 07', id='§2.5 GET_SYNC_CLOCK'),
    pytest.param(svc.do_reset(svc.RESET_HALT_TO_IDLE), Service.DO_RESET, (2,),
                 '02 55 53 50 00 00 00 04 04 01 00 02 07', id='§2.5 DO_RESET level 2'),
]


@pytest.mark.parametrize('payload, service, params, frame_hex', REQUESTS)
def test_request_encodes_to_the_documented_frame(payload, service, params, frame_hex):
    assert encode_telegram(payload) == frame_of(frame_hex)


@pytest.mark.parametrize('payload, service, params, frame_hex', REQUESTS)
def test_documented_request_frame_decodes_to_its_service_and_words(payload, service, params,
                                                                   frame_hex):
    """The emulator's side: the frame yields the service and parameter words listed."""
    frame = frame_of(frame_hex)
    decoded = decode_one(frame)
    assert decoded == payload
    assert svc.service_of(decoded) == service
    assert svc.words(decoded) == params
    length = int.from_bytes(frame[4:HEADER_LEN], 'big')  # §2.1: payload bytes only
    assert frame[:4] == HEADER and length == len(decoded) == len(frame) - HEADER_LEN - 1


# §4.4 "Worked profile reply": format 0x39FF, 1 sector, 3 points, 90.0 -> 91.0 deg, ranges
# 2.0, 2.5, 3.0 m, sensor MEASURE, motor OK; checksum F6 over the 36 payload bytes.
PROFILE_FRAME = frame_of(
    '02 55 53 50 00 00 00 24'
    '83 01 39 FF 00 01'
    '00 05 01 2C 00 00'
    '00 00 00 08 00 03 1F 40 05 A0'
    '02 00 02 80 03 00'
    '1F 40 05 B0'
    '00 00 00 03'
    'F6')


def documented_profile():
    """Return the §4.4 profile as the document lists it field by field (raw units)."""
    sector = Sector(sector_num=0, step_ticks=8, n_points=3, t_start_ms=8000,
                    start_dir_ticks=1440, distance_raw=np.array([512, 640, 768], np.uint16),
                    t_end_ms=8000, end_dir_ticks=1456)
    return Profile(RANGE_FORMAT, [sector], profile_sent=5, profile_count=300, layer=0,
                   status=svc.status_block(SensorMode.MEASURE, MotorMode.OK))


def test_documented_profile_reply_encodes_byte_exact():
    """The emulator's side: build the §4.4 profile from its listed fields."""
    assert svc.status_block(SensorMode.MEASURE, MotorMode.OK) == bytes.fromhex('00 00 00 03')
    payload = build_profile(documented_profile())
    assert encode_telegram(payload) == PROFILE_FRAME


def test_documented_profile_reply_decodes_to_its_fields():
    """The driver's side: §4.4 read back field by field."""
    payload = decode_one(PROFILE_FRAME)
    assert len(payload) == 36 and plausible_reply(payload)
    assert expected_length(payload) == len(payload)
    profile = parse_profile(payload)
    assert profile.profile_format == 0x39FF
    assert (profile.profile_sent, profile.profile_count, profile.layer) == (5, 300, 0)
    (sector,) = profile.sectors
    assert (sector.sector_num, sector.step_ticks, sector.n_points) == (0, 8, 3)
    assert (sector.t_start_ms, sector.t_end_ms) == (8000, 8000)
    assert (sector.start_dir_ticks / 16, sector.end_dir_ticks / 16) == (90.0, 91.0)
    assert list(sector.distance_raw / 256.0) == [2.0, 2.5, 3.0]
    assert sector.echo_raw is None and sector.direction_raw is None
    assert profile.status == bytes.fromhex('00 00 00 03')
    assert profile.sensor_mode == SensorMode.MEASURE and profile.motor_mode == MotorMode.OK


@pytest.mark.parametrize('mutate', [
    lambda p: p[:-1],                      # truncated
    lambda p: p + b'\x00',                 # trailing byte
    lambda p: p[:2] + b'\xC0\x00' + p[4:],  # unknown format bits 14-15 (§4.1)
    lambda p: p[:4] + b'\x00\x09' + p[6:],  # 9 sectors (§4.3: at most 8)
    lambda p: b'\x83\x02' + p[2:],         # not a GET_PROFILE reply
    lambda p: p[:5],                       # shorter than the header
])
def test_documented_profile_mutated_is_refused(mutate):
    payload = decode_one(PROFILE_FRAME)
    with pytest.raises(ProfileError):
        parse_profile(mutate(payload))
    assert issubclass(ProfileError, UspError)


# §4.4, second example: GET_CONFIG (global) reply, key 0x10, ID 1, 10 Hz, step 8/16 deg.
CONFIG_REPLY_FRAME = frame_of('02 55 53 50 00 00 00 0A 82 02 00 10 00 01 00 0A 00 08 93')


def test_documented_global_config_reply_encodes_byte_exact():
    payload = svc.pack(svc.reply_service(Service.GET_CONFIG), svc.CONFIG_KEY_GLOBAL, 1, 10, 8)
    assert encode_telegram(payload) == CONFIG_REPLY_FRAME


def test_documented_global_config_reply_decodes():
    payload = decode_one(CONFIG_REPLY_FRAME)
    assert plausible_reply(payload)
    assert svc.service_of(payload) == svc.reply_service(Service.GET_CONFIG) == 0x8202
    assert svc.parse_global_config(payload) == (1, 10, 8)


# §3.2 "Full subcode list": code and subcode of every service the package names.
SERVICE_CODES = {
    'GET_IDENTIFICATION': (0x01, 0x01), 'GET_STATUS': (0x01, 0x02),
    'GET_SIGNAL': (0x01, 0x04), 'SET_SIGNAL': (0x01, 0x05),
    'SET_CONFIG': (0x02, 0x01), 'GET_CONFIG': (0x02, 0x02), 'SET_TIME_ABS': (0x02, 0x03),
    'SET_TIME_REL': (0x02, 0x04), 'GET_SYNC_CLOCK': (0x02, 0x05), 'SET_FILTER': (0x02, 0x09),
    'SET_FUNCTION': (0x02, 0x0A), 'GET_FUNCTION': (0x02, 0x0B),
    'GET_PROFILE': (0x03, 0x01), 'CANCEL_PROFILE': (0x03, 0x02),
    'DO_RESET': (0x04, 0x01), 'TRANS_IDLE': (0x04, 0x02), 'TRANS_ROTATE': (0x04, 0x03),
    'TRANS_MEASURE': (0x04, 0x04),
}


def test_service_codes_match_the_subcode_list():
    assert {s.name: (s >> 8, s & 0xFF) for s in Service} == SERVICE_CODES


def test_reply_codes_are_request_or_0x80():
    """§2.3: [MIRO]'s independent reply constants."""
    documented = {Service.GET_IDENTIFICATION: 0x8101, Service.GET_STATUS: 0x8102,
                  Service.DO_RESET: 0x8401, Service.TRANS_IDLE: 0x8402,
                  Service.TRANS_ROTATE: 0x8403, Service.TRANS_MEASURE: 0x8404}
    assert {s: svc.reply_service(s) for s in documented} == documented
    assert svc.service_of(decode_one(PROFILE_FRAME)) == svc.reply_service(Service.GET_PROFILE)


def test_identification_items_match_the_table():
    """§3.3: the 11 identification items."""
    assert sorted(svc.IDENTIFICATION_ITEMS) == [0x0000, 0x0001, 0x0002, 0x0003, 0x0004,
                                                0x0010, 0x0011, 0x0012, 0x0020, 0x0021,
                                                0x0022]
    assert svc.IDENTIFICATION_ITEMS[0x0001] == 'sensor_name'
    assert svc.IDENTIFICATION_ITEMS[0x0012] == 'firmware_version'


def test_sector_functions_status_nibbles_and_result_codes():
    """§3.4 sector functions, §6.1 mode byte (low nibble sensor, high motor), §6.2 codes."""
    assert [int(f) for f in SectorFunction] == [0, 1, 2, 3, 4]
    assert SectorFunction.NORMAL_MEASUREMENT == 3 and SectorFunction.NO_MEASUREMENT == 1
    assert [(m.name, int(m)) for m in SensorMode] == [('IDLE', 1), ('ROTATE', 2),
                                                      ('MEASURE', 3), ('ERROR', 4)]
    assert [int(m) for m in MotorMode] == [0x0, 0x4, 0x9, 0xB]
    assert svc.parse_mode_byte(0xB3) == (SensorMode.MEASURE, MotorMode.FAULT)
    assert svc.status_block(SensorMode.ROTATE, MotorMode.SPIN_TOO_HIGH) == b'\x00\x00\x00\x92'
    reply = svc.pack(svc.reply_service(Service.TRANS_MEASURE)) + bytes((0, 0, 0, 0x02, 0, 1))
    assert svc.parse_trans_measure(reply) == (SensorMode.ROTATE, MotorMode.OK, 1)
    assert sorted(svc.TRANS_MEASURE_RESULTS) == [0, 1, 2, 3, 4]


def test_profile_format_bits_match_the_bitmask_table():
    """§4.1: bit per field; 0x39FF is everything but DIRECTION and ECHO, 0x3DFF adds ECHO."""
    assert [(f.name, int(f)) for f in Field] == [
        ('PROFILESENT', 0x0001), ('PROFILECOUNT', 0x0002), ('LAYERNUM', 0x0004),
        ('SECTORNUM', 0x0008), ('DIRSTEP', 0x0010), ('POINTNUM', 0x0020), ('TSTART', 0x0040),
        ('STARTDIR', 0x0080), ('DISTANCE', 0x0100), ('DIRECTION', 0x0200), ('ECHO', 0x0400),
        ('TEND', 0x0800), ('ENDDIR', 0x1000), ('SENSTAT', 0x2000)]
    assert RANGE_FORMAT == 0x3FFF & ~(Field.DIRECTION | Field.ECHO) == 0x39FF
    assert RANGE_ECHO_FORMAT == RANGE_FORMAT | Field.ECHO == 0x3DFF


def test_angle_convention_of_the_telegram_listing():
    """§4.3 / §5: 5760 ticks a turn, clockwise, 0 deg toward the base, 90 deg to the left.

    The laser frame (REP 103) has +x away from the housing (device 180 deg) and +y to the
    left (device 90 deg); the right (device 270 deg) is laser -90 deg.
    """
    assert TICKS_PER_REV == 5760
    device_deg = np.array([180.0, 90.0, 270.0, 0.0])
    laser_ticks = device_to_laser_ticks((device_deg * 16).astype(int))
    assert (laser_ticks / 16).tolist() == [0.0, 90.0, -90.0, -180.0]
    assert (laser_to_device_ticks(laser_ticks) / 16).tolist() == device_deg.tolist()
    # upside down the sweep runs the other way: left and right swap
    assert (device_to_laser_ticks(np.array([90, 270]) * 16, inverted=True) / 16).tolist() == [
        -90.0, 90.0]

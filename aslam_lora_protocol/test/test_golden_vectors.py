"""Golden vectors: the worked examples of docs/lora_protocol.md, checked both ways.

Each vector is written out here as in the document (the section is cited next to it). The
encoder must produce it byte for byte from the message fields, the decoder on the other side
must accept it and give back those fields, and the document must still show it. A misreading
of the document by both the host and the base firmware would pass a round trip; it does not
pass these.
"""

import pathlib
import re

import pytest

from aslam_lora_protocol import messages as m
from aslam_lora_protocol import path_chunks as pc
from aslam_lora_protocol.airtime import RadioConfig, time_on_air
from aslam_lora_protocol.duty_cycle import DutyCycleBudget, sub_band
from aslam_lora_protocol.frames import OVERHEAD, SESSION_LABEL, MacKey, RawFrame
from aslam_lora_protocol.host_link import HostLink
from aslam_lora_protocol.link_state import LinkConfig
from aslam_lora_protocol.session import SecureEndpoint

DOC = pathlib.Path(__file__).resolve().parent.parent / 'docs' / 'lora_protocol.md'

# §9: long-term key, host nonce and base nonce of every worked example.
K = bytes(range(16))
HOST_NONCE = bytes.fromhex('0102030405060708')
BASE_NONCE = bytes.fromhex('a1a2a3a4a5a6a7a8')

# §9 "Session key Ks = HMAC-SHA256(K, "aslam-lora-v1 session" || host_nonce || base_nonce)".
SESSION_KEY = '75673836fd8ecce0d53c8e06ecb3ded6623c300d52e955da7ee89724c7ef442c'

# (name, section, hex as printed in the document, the message it carries). Host frames under
# Ks have counters 1..5 in this order, base frames 1..4 (§9); HELLO and HELLO_ACK use K and
# counter 0 (§2).
HELLO = ('HELLO', '§9 HELLO, MAC under K',
         'a5 1d 01 00 00 01 01 02 03 04 05 06 07 08 03 e8 03 e8 01 90 03 e8 00 32 00'
         ' e8 e4 df 07 fc ea',
         m.Hello(HOST_NONCE, telemetry_period_ms=1000, command_timeout_ms=1000,
                 max_speed_mm_s=400, max_wz_mrad_s=1000, goal_tolerance_mm=50, wheel_every=0))
HELLO_ACK = ('HELLO_ACK', '§9 HELLO_ACK, MAC under K',
             'a5 25 81 00 00 01 01 02 03 04 05 06 07 08 a1 a2 a3 a4 a5 a6 a7 a8 04 4c 03 e8'
             ' 01 90 03 e8 07 d0 01 5f 1c 75 99 1d 91',
             m.HelloAck(HOST_NONCE, BASE_NONCE, telemetry_period_ms=1100,
                        command_timeout_ms=1000, max_speed_mm_s=400, max_wz_mrad_s=1000,
                        max_waypoints=2000, firmware_version=1))
HOST_FRAMES = [
    ('KEEPALIVE', '§9 host frames under Ks, counter 1',
     'a5 09 06 00 01 19 1d 06 db 3e 7a', m.Keepalive()),
    ('PATH', '§9 host frames under Ks, counter 2',
     'a5 1d 02 00 02 01 02 00 03 00 01 1e 01 00 32 00 00 00 64 00 19 00 96 00 32'
     ' a5 cf 96 03 ab f4',
     m.PathChunk(0x0102, 3, 0, 1, 30, m.PATH_FLAG_ACK_REQUEST, ((50, 0), (100, 25), (150, 50)))),
    ('STOP', '§9 host frames under Ks, counter 3',
     'a5 0b 04 00 03 00 07 ce 06 ba 11 ca 19', m.Stop(7)),
    ('VELOCITY', '§9 host frames under Ks, counter 4',
     'a5 11 05 00 04 00 c8 ff 9c 00 00 05 dc df b6 3b e4 7a 73', m.Velocity(200, -100, 0, 1500)),
    ('CANCEL', '§9 host frames under Ks, counter 5',
     'a5 0d 03 00 05 00 08 01 02 9d de 9b e7 2f 56', m.Cancel(8, 0x0102)),
]
BASE_FRAMES = [
    ('PATH_ACK', '§9 base frames under Ks, counter 1',
     'a5 0e 82 00 01 01 02 01 01 01 c5 77 1e 69 16 0c',
     m.PathAck(0x0102, 1, frozenset({0}), m.PathAck.COMPLETE)),
    ('ODOM', '§9 base frames under Ks, counter 2',
     'a5 22 84 00 02 00 00 30 39 00 01 f4 00 00 0a 03 e8 01 2c 00 00 00 00 01 02 01 02 00 01'
     ' 7d 25 db 7e 48 79 7e',
     m.Odom(t_ms=12345, x_mm=500, y_mm=10, yaw_e4=1000, vx_mm_s=300, vy_mm_s=0, wz_mrad_s=0,
            status=m.STATUS_MOVING, path_state=m.PATH_FOLLOWING, path_id=0x0102,
            waypoint_index=1, battery_dv=125)),
    ('PROGRESS', '§9 base frames under Ks, counter 3',
     'a5 11 85 00 03 01 02 03 00 02 00 03 00 b7 a4 9a 5a 2b 69',
     m.Progress(0x0102, m.PATH_DONE, 2, 3, m.REASON_NONE)),
    ('ACK', '§9 base frames under Ks, counter 4',
     'a5 0d 83 00 04 04 00 07 07 11 98 1f 00 d8 0e', m.Ack(m.STOP, 7, m.REASON_STOPPED)),
]
VECTORS = [HELLO, HELLO_ACK] + HOST_FRAMES + BASE_FRAMES


def vector_bytes(text):
    return bytes.fromhex(text.replace(' ', ''))


def doc_hex():
    """Return the document's text with every run of spaced hex byte pairs joined."""
    return re.sub(r'(?<=[0-9a-f]{2}) (?=[0-9a-f]{2}\b)', '', DOC.read_text(encoding='utf-8'))


def endpoints():
    """Return host and base endpoints with the §9 nonces, after the §9 HELLO exchange."""
    host = SecureEndpoint('host', K, nonce_source=lambda n: HOST_NONCE)
    base = SecureEndpoint('base', K, nonce_source=lambda n: BASE_NONCE)
    hello = host.new_hello(**{k: getattr(HELLO[3], k) for k in (
        'telemetry_period_ms', 'command_timeout_ms', 'max_speed_mm_s', 'max_wz_mrad_s',
        'goal_tolerance_mm', 'wheel_every')})
    (rx,) = base.feed(host.seal(hello))
    ack = HELLO_ACK[3]
    base.accept_hello(rx.msg, telemetry_period_ms=ack.telemetry_period_ms,
                      command_timeout_ms=ack.command_timeout_ms,
                      max_speed_mm_s=ack.max_speed_mm_s, max_wz_mrad_s=ack.max_wz_mrad_s,
                      max_waypoints=ack.max_waypoints)
    assert host.feed(base.seal(ack))
    return host, base


@pytest.mark.parametrize('name, section, text, msg', VECTORS, ids=[v[0] for v in VECTORS])
def test_vector_is_in_the_document(name, section, text, msg):
    assert text.replace(' ', '') in doc_hex(), f'{name} ({section}) no longer in {DOC.name}'


def test_session_key():
    """§9 session key, derived as §4 says (label, host nonce, base nonce, under K)."""
    assert MacKey(K).derive(SESSION_LABEL, HOST_NONCE, BASE_NONCE).hex() == SESSION_KEY
    assert SESSION_KEY in doc_hex()


def test_encoder_writes_every_vector():
    """Host and base endpoints seal the §9 messages, in the §9 order, into the §9 bytes."""
    host = SecureEndpoint('host', K, nonce_source=lambda n: HOST_NONCE)
    base = SecureEndpoint('base', K, nonce_source=lambda n: BASE_NONCE)
    hello = host.new_hello(**{k: getattr(HELLO[3], k) for k in (
        'telemetry_period_ms', 'command_timeout_ms', 'max_speed_mm_s', 'max_wz_mrad_s',
        'goal_tolerance_mm', 'wheel_every')})
    assert hello == HELLO[3]
    assert host.seal(hello) == vector_bytes(HELLO[2]), HELLO[1]
    (rx,) = base.feed(vector_bytes(HELLO[2]))
    ack = base.accept_hello(rx.msg, telemetry_period_ms=1100, command_timeout_ms=1000,
                            max_speed_mm_s=400, max_wz_mrad_s=1000, max_waypoints=2000)
    assert ack == HELLO_ACK[3]
    assert base.seal(ack) == vector_bytes(HELLO_ACK[2]), HELLO_ACK[1]
    assert host.feed(vector_bytes(HELLO_ACK[2])) and host.has_session
    for name, section, text, msg in HOST_FRAMES:
        assert host.seal(msg).hex() == vector_bytes(text).hex(), f'{name} ({section})'
        base.feed(vector_bytes(text))     # §4: the first one confirms the base's offer
    assert base.has_session
    for name, section, text, msg in BASE_FRAMES:
        assert base.seal(msg).hex() == vector_bytes(text).hex(), f'{name} ({section})'


def test_decoder_reads_every_vector():
    """Each side accepts the other's §9 frames, fed as one stream, and decodes the fields."""
    host, base = endpoints()
    got = base.feed(b''.join(vector_bytes(t) for _, _, t, _ in HOST_FRAMES))
    assert [r.msg for r in got] == [v[3] for v in HOST_FRAMES]
    assert [r.counter for r in got] == [1, 2, 3, 4, 5]
    got = host.feed(b''.join(vector_bytes(t) for _, _, t, _ in BASE_FRAMES))
    assert [r.msg for r in got] == [v[3] for v in BASE_FRAMES]
    assert [r.counter for r in got] == [1, 2, 3, 4]
    assert base.stats.rejected_total == 0 and host.stats.rejected_total == 0


def test_hello_vectors_decode_with_the_long_term_key():
    """§2: HELLO and HELLO_ACK carry counter 0 and a MAC under K; §9 gives their fields."""
    base = SecureEndpoint('base', K, nonce_source=lambda n: BASE_NONCE)
    (rx,) = base.feed(vector_bytes(HELLO[2]))
    assert rx.msg == HELLO[3] and rx.counter == 0
    host = SecureEndpoint('host', K, nonce_source=lambda n: HOST_NONCE)
    host.new_hello()                                  # the HELLO_ACK must echo its nonce
    (rx,) = host.feed(vector_bytes(HELLO_ACK[2]))
    assert rx.msg == HELLO_ACK[3]
    assert RawFrame.parse(vector_bytes(HELLO_ACK[2])).counter16 == 0


def test_path_vector_from_metres():
    """§9 PATH: the path (0.5, 0) (1.0, 0.25) (1.5, 0.5) m at 0.3 m/s is chunked as shown."""
    (chunk,) = pc.path_chunks(0x0102, [(0.5, 0.0), (1.0, 0.25), (1.5, 0.5)], 0.3, 58)
    assert chunk == HOST_FRAMES[1][3].without_flags()


def test_odom_vector_from_si_values():
    """§9 ODOM: t 12345 ms, x 500 mm, y 10 mm, yaw 0.1 rad, vx 300 mm/s, 12.5 V."""
    odom = m.Odom.from_state(12.345, (0.5, 0.01, 0.1), (0.3, 0.0, 0.0), m.STATUS_MOVING,
                             m.PATH_FOLLOWING, 0x0102, 1, battery_v=12.5)
    assert odom == BASE_FRAMES[1][3]
    assert odom.pose == pytest.approx((0.5, 0.01, 0.1)) and odom.battery_v == 12.5


def test_stop_mac_input():
    """§9 STOP: "MAC input: 04 | 00 00 00 03 | 00 07" (TYPE || CTR32 || PAYLOAD, §2)."""
    import hashlib
    import hmac
    ks = bytes.fromhex(SESSION_KEY)
    mac_input = bytes.fromhex('04' '00000003' '0007')
    assert '04 | 00 00 00 03 | 00 07' in DOC.read_text(encoding='utf-8')
    tag = hmac.new(ks, mac_input, hashlib.sha256).digest()[:6]
    assert tag == vector_bytes(HOST_FRAMES[2][2])[-6:]
    assert MacKey(ks).tag(m.STOP, 3, m.Stop(7).encode()) == tag


def test_sync_byte_inside_the_path_mac():
    """§9 note: the a5 opening the PATH MAC must not lose the frame, however it arrives."""
    frame = vector_bytes(HOST_FRAMES[1][2])
    assert frame[-6] == 0xA5
    for split in (1, 3):            # byte by byte, and in uneven pieces, after junk bytes
        _, base = endpoints()
        base.feed(vector_bytes(HOST_FRAMES[0][2]))
        stream = b'\x00\xa5\x01' + frame
        got = []
        for i in range(0, len(stream), split):
            got += base.feed(stream[i:i + split])
        assert [r.msg for r in got] == [HOST_FRAMES[1][3]]


# §1: "Time on air (Semtech AN1200.13) of the frames below at SF7/125 kHz".
TIME_ON_AIR_MS = [(11, 41.2), (13, 46.3), (15, 46.3), (16, 51.5), (19, 51.5), (31, 71.9),
                  (36, 77.1), (39, 82.2), (58, 112.9), (240, 379.1)]


@pytest.mark.parametrize('frame_bytes, toa_ms', TIME_ON_AIR_MS)
def test_time_on_air_table(frame_bytes, toa_ms):
    """§1 time-on-air figures (SF7, 125 kHz, CR 4/5, 8-symbol preamble, explicit header, CRC)."""
    assert time_on_air(frame_bytes, RadioConfig()) * 1000 == pytest.approx(toa_ms, abs=0.05)
    assert f'{toa_ms} ms' in DOC.read_text(encoding='utf-8')


def test_frame_sizes_of_section_3():
    """§2/§3: overhead 11 bytes; KEEPALIVE 11, ODOM 36, HELLO 31, HELLO_ACK 39 bytes on air."""
    assert OVERHEAD == 11
    sizes = {name: len(vector_bytes(text)) for name, _, text, _ in VECTORS}
    assert sizes['KEEPALIVE'] == 11 and sizes['ODOM'] == OVERHEAD + 25
    assert sizes['HELLO'] == OVERHEAD + 20 and sizes['HELLO_ACK'] == OVERHEAD + 28
    assert sizes['PATH'] == OVERHEAD + 8 + 4 * 3 and sizes['PATH_ACK'] == OVERHEAD + 4 + 1


def test_duty_cycle_figures_of_the_introduction():
    """Intro: a 12-byte frame at SF7/125 kHz: 0.24 Hz at 1 %, 2.4 Hz at 10 %."""
    toa = time_on_air(12, RadioConfig())
    assert DutyCycleBudget(sub_band('EU868', 'g1')).sustained_rate_hz(toa) == pytest.approx(
        0.24, abs=0.005)
    assert DutyCycleBudget(sub_band('EU868', 'g3')).sustained_rate_hz(toa) == pytest.approx(
        2.4, abs=0.05)


def test_granted_telemetry_period_of_section_4():
    """§4 telemetry grant max(requested, 0.2 s, ToA(ODOM) / (0.7 x duty)) at g3 = §9's 1100 ms."""
    toa_odom = time_on_air(OVERHEAD + 25, RadioConfig())
    granted = max(1.0, 0.2, toa_odom / (0.7 * sub_band('EU868', 'g3').duty_limit))
    assert granted == pytest.approx(HELLO_ACK[3].telemetry_period_ms / 1000, abs=0.005)


def _host(band):
    return HostLink(K, RadioConfig(), DutyCycleBudget(sub_band('EU868', band)), LinkConfig())


def test_ack_timeout_and_velocity_pacing_of_section_5():
    """§5: ack timeout ~0.29 s at SF7/125; VELOCITY every ~1 s at g3, ~10 s at g1 (share 0.5)."""
    assert _host('g3')._ack_timeout_s == pytest.approx(0.29, abs=0.01)
    assert _host('g3').velocity_interval_s == pytest.approx(1.0, rel=0.1)
    assert _host('g1').velocity_interval_s == pytest.approx(10.0, rel=0.1)


def test_boot_counter_nonces_of_section_4_2():
    """§9 boot-counter nonces: HMAC(K, label || boot || n)[:8] for boot 1, n = 1, 2."""
    from aslam_lora_protocol.nonces import NONCE_LABEL, BootCounterNonce, MemoryCounterStore
    assert NONCE_LABEL.decode() in DOC.read_text(encoding='utf-8')
    store = MemoryCounterStore()
    source = BootCounterNonce(K, store)
    assert store.value == 1
    text = doc_hex()
    for n in (1, 2):
        nonce = source(8)
        assert f'BOOT NONCE {n}  {nonce.hex()}' in text
        mac = MacKey(K).derive(NONCE_LABEL, (1).to_bytes(4, 'big'), n.to_bytes(4, 'big'))
        assert nonce == mac[:8]
    assert BootCounterNonce(K, store)(8) != BootCounterNonce(K, MemoryCounterStore())(8)

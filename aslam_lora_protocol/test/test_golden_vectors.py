"""The worked hex examples in docs/lora_protocol.md are what the code sends, byte for byte."""

import pathlib
import re

from aslam_lora_protocol import messages as m
from aslam_lora_protocol import path_chunks as pc
from aslam_lora_protocol.frames import SESSION_LABEL, MacKey
from aslam_lora_protocol.session import SecureEndpoint

DOC = pathlib.Path(__file__).resolve().parent.parent / 'docs' / 'lora_protocol.md'
K = bytes(range(16))
HOST_NONCE = bytes.fromhex('0102030405060708')
BASE_NONCE = bytes.fromhex('a1a2a3a4a5a6a7a8')


def doc_hex():
    """Return the doc's text with every run of hex byte pairs joined (spaces removed)."""
    text = DOC.read_text()
    return re.sub(r'(?<=[0-9a-f]{2}) (?=[0-9a-f]{2}\b)', '', text)


def frames():
    host = SecureEndpoint('host', K, nonce_source=lambda n: HOST_NONCE)
    base = SecureEndpoint('base', K, nonce_source=lambda n: BASE_NONCE)
    out = {}
    out['hello'] = host.seal(host.new_hello(telemetry_period_ms=1000, command_timeout_ms=1000,
                                            max_speed_mm_s=400, max_wz_mrad_s=1000,
                                            goal_tolerance_mm=50, wheel_every=0))
    (rx,) = base.feed(out['hello'])
    ack = base.accept_hello(rx.msg, telemetry_period_ms=1100, command_timeout_ms=1000,
                            max_speed_mm_s=400, max_wz_mrad_s=1000, max_waypoints=2000)
    out['hello_ack'] = base.seal(ack)
    assert host.feed(out['hello_ack'])
    out['keepalive'] = host.seal(m.Keepalive())
    (chunk,) = pc.path_chunks(0x0102, [(0.5, 0.0), (1.0, 0.25), (1.5, 0.5)], 0.3, 58)
    chunk = m.PathChunk(chunk.path_id, chunk.total_waypoints, 0, 1, chunk.speed_cm_s,
                        m.PATH_FLAG_ACK_REQUEST, chunk.waypoints_cm)
    out['path'] = host.seal(chunk)
    out['path_ack'] = base.seal(m.PathAck(0x0102, 1, frozenset({0}), m.PathAck.COMPLETE))
    out['odom'] = base.seal(m.Odom.from_state(12.345, (0.5, 0.01, 0.1), (0.3, 0.0, 0.0),
                                              m.STATUS_MOVING, m.PATH_FOLLOWING, 0x0102, 1,
                                              battery_v=12.5))
    out['progress'] = base.seal(m.Progress(0x0102, m.PATH_DONE, 2, 3, 0))
    out['stop'] = host.seal(m.Stop(7))
    out['ack'] = base.seal(m.Ack(m.STOP, 7, m.REASON_STOPPED))
    out['velocity'] = host.seal(m.Velocity(200, -100, 0, 1500))
    out['cancel'] = host.seal(m.Cancel(8, 0x0102))
    return out


def test_every_worked_example_is_in_the_doc():
    text = doc_hex()
    for name, frame in frames().items():
        assert frame.hex() in text, name
    key = MacKey(K).derive(SESSION_LABEL, HOST_NONCE, BASE_NONCE)
    assert key.hex() in text


def test_examples_decode_on_the_other_side():
    """A base endpoint fed the doc's host frames accepts them all, in order."""
    f = frames()
    base = SecureEndpoint('base', K, nonce_source=lambda n: BASE_NONCE)
    (rx,) = base.feed(f['hello'])
    base.accept_hello(rx.msg, telemetry_period_ms=1100, command_timeout_ms=1000,
                      max_speed_mm_s=400, max_wz_mrad_s=1000, max_waypoints=2000)
    got = base.feed(f['keepalive'] + f['path'] + f['stop'] + f['velocity'] + f['cancel'])
    assert [type(r.msg) for r in got] == [m.Keepalive, m.PathChunk, m.Stop, m.Velocity,
                                          m.Cancel]
    assert got[1].msg.waypoints_cm == ((50, 0), (100, 25), (150, 50))

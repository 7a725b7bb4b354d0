"""Message payload codecs (hypothesis round trips), PATH chunking and reassembly."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from aslam_lora_protocol import messages as m
from aslam_lora_protocol import path_chunks as pc
from aslam_lora_protocol.frames import OVERHEAD

u16 = st.integers(0, 0xFFFF)
i16 = st.integers(-32768, 32767)
u8 = st.integers(0, 255)
nonce = st.binary(min_size=8, max_size=8)

MESSAGES = st.one_of(
    st.builds(m.Hello, nonce, u16, u16, u16, u16, u16, u8, u8),
    st.builds(m.HelloAck, nonce, nonce, u16, u16, u16, u16, u16, u8, u8),
    st.builds(m.Cancel, u16, u16), st.builds(m.Stop, u16),
    st.builds(m.Velocity, i16, i16, i16, u16), st.builds(m.Keepalive),
    st.builds(m.Ack, u8, u16, u8), st.builds(m.Progress, u16, u8, u16, u16, u8),
    st.builds(m.Odom, st.integers(0, 0xFFFFFFFF), st.integers(-0x800000, 0x7FFFFF),
              st.integers(-0x800000, 0x7FFFFF), i16, i16, i16, i16,
              st.integers(0, 255).map(lambda s: s & ~m.STATUS_WHEELS), st.integers(0, 15),
              u16, u16, u8,
              st.none() | st.tuples(i16, i16, i16, i16), st.integers(0, 15)),
    st.builds(lambda c, r: m.PathAck(1, c, frozenset(i for i in r if i < c), 0),
              st.integers(1, 255), st.sets(st.integers(0, 254))),
    st.builds(lambda n, idx: m.PathChunk(7, 100, idx % 3, 3, 40, 1,
                                         tuple((i, -i) for i in range(n))),
              st.integers(1, 50), u8),
)


@settings(max_examples=300, deadline=None)
@given(MESSAGES)
def test_round_trip(msg):
    payload = msg.encode()
    back = m.decode_message(msg.TYPE, payload)
    if isinstance(msg, m.Odom) and msg.wheel_crads is not None:
        assert back.status & m.STATUS_WHEELS
        back = m.Odom(*[getattr(back, f) for f in ('t_ms', 'x_mm', 'y_mm', 'yaw_e4', 'vx_mm_s',
                                                  'vy_mm_s', 'wz_mrad_s')],
                      back.status & ~m.STATUS_WHEELS, back.path_state, back.path_id,
                      back.waypoint_index, back.battery_dv, back.wheel_crads, back.path_reason)
    assert back == msg


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 0x85), st.binary(max_size=60))
def test_garbage_payloads_raise_value_error_only(msg_type, payload):
    try:
        m.decode_message(msg_type, payload)
    except ValueError:
        pass


def test_odom_fits_small_frame_and_quantises():
    o = m.Odom.from_state(12.3456, (1.2345, -2.5, 3.2), (0.25, -0.1, 0.5), m.STATUS_MOVING,
                          m.PATH_FOLLOWING, 9, 3, battery_v=12.34)
    assert OVERHEAD + len(o.encode()) == 36
    back = m.Odom.decode(o.encode())
    assert back.pose[0] == pytest.approx(1.2345, abs=5e-4)
    assert back.pose[2] == pytest.approx(3.2 - 2 * math.pi, abs=1e-4)      # wrapped
    assert back.twist == pytest.approx((0.25, -0.1, 0.5), abs=1e-3)
    assert back.battery_v == pytest.approx(12.3) and back.t_ms == 12346


@pytest.mark.parametrize('max_packet, per', [(58, 9), (240, 55)])
def test_chunking_fits_packets(max_packet, per):
    pts = [(0.05 * i, math.sin(i)) for i in range(123)]
    chunks = pc.path_chunks(5, pts, 0.3, max_packet)
    assert pc.waypoints_per_chunk(max_packet) == per
    assert len(chunks) == math.ceil(123 / per)
    assert all(OVERHEAD + len(c.encode()) <= max_packet for c in chunks)
    asm = pc.PathAssembler()
    statuses = [asm.add(c) for c in reversed(chunks)] + [asm.add(chunks[0])]   # any order, dup
    assert statuses[-2] == m.PathAck.COMPLETE and statuses[-1] == m.PathAck.COMPLETE
    back = asm.waypoints_m()
    assert len(back) == 123
    assert all(math.dist(a, b) <= 0.0071 for a, b in zip(back, pts))
    ack = m.PathAck.decode(asm.ack(m.PathAck.COMPLETE).encode())
    assert ack.received == frozenset(range(len(chunks)))


def test_assembler_resets_on_new_path_and_rejects_inconsistent_chunks():
    a = pc.path_chunks(1, [(i, i) for i in range(12)], 0.3, 40)     # 5 waypoints per chunk
    b = pc.path_chunks(2, [(i, 0) for i in range(8)], 0.3, 40)
    asm = pc.PathAssembler(max_waypoints=20)
    assert asm.add(a[0]) == m.PathAck.RECEIVING
    assert asm.add(b[0]) == m.PathAck.RECEIVING and asm.path_id == 2
    bad = m.PathChunk(2, 8, 1, 5, 30, 0, ((1, 1),))
    assert asm.add(bad) == m.PathAck.REJECTED
    assert pc.PathAssembler(max_waypoints=10).add(a[0]) == m.PathAck.REJECTED


def test_out_of_range_or_empty_path_refused():
    with pytest.raises(ValueError):
        pc.path_chunks(1, [(400.0, 0.0)], 0.3, 58)
    with pytest.raises(ValueError):
        pc.path_chunks(1, [], 0.3, 58)

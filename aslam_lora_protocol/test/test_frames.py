"""Frame codec and MAC: round trips, and forged/replayed/truncated/bit-flipped frames rejected."""

import random

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from aslam_lora_protocol import messages as m
from aslam_lora_protocol.frames import (
    MAC_LEN,
    OVERHEAD,
    SYNC,
    FrameReader,
    MacKey,
    RawFrame,
    ReplayWindow,
    encode_frame,
    expand_counter,
)
from aslam_lora_protocol.session import SecureEndpoint

KEY = bytes(range(32))


def linked_pair(key=KEY):
    """Return a host and a base endpoint with an established session."""
    host, base = SecureEndpoint('host', key), SecureEndpoint('base', key)
    (rx,) = base.feed(host.seal(host.new_hello()))
    ack = base.accept_hello(rx.msg, telemetry_period_ms=1000, command_timeout_ms=1000,
                            max_speed_mm_s=500, max_wz_mrad_s=1000, max_waypoints=100)
    (rx,) = host.feed(base.seal(ack))
    assert len(base.feed(host.seal(m.Keepalive()))) == 1   # confirms the base offer
    assert host.has_session and base.has_session
    return host, base


def test_layout_and_worked_example():
    """The byte layout of docs/lora_protocol.md section 2 (STOP, counter 1).

    The bytes themselves are pinned by test_golden_vectors.py.
    """
    mk = MacKey(bytes(16))
    frame = encode_frame(mk, m.STOP, 1, m.Stop(0x1234).encode())
    assert frame[:5] == bytes([SYNC, 3 + 2 + MAC_LEN, m.STOP, 0x00, 0x01])
    assert frame[5:7] == b'\x12\x34' and len(frame) == OVERHEAD + 2
    raw = RawFrame.parse(frame)
    assert (raw.msg_type, raw.counter16, raw.payload) == (m.STOP, 1, b'\x124')


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 0xFF), st.integers(1, 0xFFFFFFFF), st.binary(max_size=240))
def test_encode_parse_round_trip(msg_type, counter, payload):
    mk = MacKey(KEY)
    frame = encode_frame(mk, msg_type, counter, payload)
    raw = RawFrame.parse(frame)
    assert raw.payload == payload and raw.msg_type == msg_type
    assert raw.counter16 == counter & 0xFFFF
    assert raw.mac == mk.tag(msg_type, counter, payload)


def test_payload_too_long_refused():
    with pytest.raises(ValueError):
        encode_frame(MacKey(KEY), m.PATH, 1, bytes(250))


def test_short_key_refused():
    with pytest.raises(ValueError):
        MacKey(b'0123456789')


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 0xFFFFFFF0), st.integers(-0x7000, 0x7000))
def test_counter_expansion(highest, delta):
    real = highest + delta
    if real < 1:
        return
    assert expand_counter(real & 0xFFFF, highest) == real


def test_replay_window():
    w = ReplayWindow(size=8)
    for c in (1, 2, 5, 3):
        assert w.is_new(c)
        w.accept(c)
    assert not w.is_new(5) and not w.is_new(3) and not w.is_new(0)
    assert w.is_new(4)                      # late but inside the window: accepted once
    w.accept(4)
    assert not w.is_new(4)
    w.accept(20)
    assert not w.is_new(12)                 # too old for the window: treated as replay
    assert w.lost == 14                     # 6..19 never arrived
    assert w.recent_loss() == pytest.approx(7 / 8)


def test_ten_thousand_forged_frames_all_rejected():
    """Random bytes, random MACs, a wrong key: 0 of 1e4 accepted, every one counted."""
    host, base = linked_pair()
    rng = random.Random(1)
    forger = MacKey(rng.randbytes(32))     # seeded: the resync path is the same every run
    forged = []
    for i in range(10_000):
        kind = i % 3
        payload = rng.randbytes(rng.randrange(0, 40))
        counter = rng.randrange(1, 1 << 16)
        if kind == 0:       # right layout, random MAC
            frame = encode_frame(forger, m.STOP, counter, payload)
            frame = frame[:-MAC_LEN] + rng.randbytes(MAC_LEN)
        elif kind == 1:     # right layout, MAC under another key
            frame = encode_frame(forger, m.PATH, counter, payload)
        else:               # HELLO (long-term key) forged
            frame = encode_frame(forger, m.HELLO, 0, m.Hello(rng.randbytes(8)).encode())
        forged.append(frame)
    accepted = []
    for frame in forged:
        accepted += base.feed(frame)
    assert accepted == []
    assert base.stats.rejected_total == 10_000
    assert base.stats.rejected['mac'] == 10_000
    # the link still works afterwards
    assert len(base.feed(host.seal(m.Keepalive()))) == 1


def test_ten_thousand_replayed_frames_all_rejected():
    host, base = linked_pair()
    frames = [host.seal(m.Velocity(100, 0, 0, 500)) for _ in range(100)]
    for f in frames:
        assert len(base.feed(f)) == 1
    rng = random.Random(2)
    accepted = []
    for _ in range(10_000):
        accepted += base.feed(rng.choice(frames))
    assert accepted == []
    # Every frame the reader takes whole is rejected as a replay, and for nothing else. A few
    # (at most 13 of 10,000 in 400 runs: session keys are random) start a false candidate at
    # a SYNC byte inside their MAC whose LEN reaches into the next frames; with no frame left
    # that authenticates, those bytes are dropped as garbage, not counted.
    counts = base.stats.rejected
    assert counts['replay'] >= 9_950 and sum(counts.values()) == counts['replay'], counts
    assert len(base.feed(host.seal(m.Keepalive()))) == 1      # a fresh frame still gets in


def test_reflected_frame_rejected():
    """A host frame played back to the host (same key) fails the direction check."""
    host, base = linked_pair()
    frame = host.seal(m.Keepalive())
    assert host.feed(frame) == []
    assert host.stats.rejected['direction'] == 1


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_bit_flipped_frames_rejected(data):
    host, base = linked_pair()
    frame = bytearray(host.seal(m.Velocity(120, -40, 300, 800)))
    bit = data.draw(st.integers(0, len(frame) * 8 - 1))
    frame[bit // 8] ^= 1 << (bit % 8)
    out = base.feed(bytes(frame))
    assert out == [] and base.stats.received == 2       # only the HELLO and KEEPALIVE
    # a flipped SYNC or LEN may leave bytes waiting for more data: the next good frame
    # still gets through and the bad one is counted once
    good = host.seal(m.Keepalive())
    got = base.feed(good)
    assert [type(r.msg) for r in got] == [m.Keepalive]
    assert base.stats.rejected_total + base.stats.garbage_bytes > 0


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 18))
def test_truncated_frames_rejected(cut):
    host, base = linked_pair()
    frame = host.seal(m.Velocity(120, -40, 300, 800))
    assert base.feed(frame[:-cut]) == []
    got = base.feed(host.seal(m.Stop(7)))
    assert [type(r.msg) for r in got] == [m.Stop]
    assert base.stats.rejected_total == 1


def test_reader_resyncs_through_garbage_and_splits():
    host, base = linked_pair()
    frames = [host.seal(m.Stop(i)) for i in range(20)]
    rng = random.Random(3)
    stream = b''
    for f in frames:
        stream += rng.randbytes(rng.randrange(0, 12)) + f
    got = []
    i = 0
    while i < len(stream):          # arbitrary UART chunking
        n = rng.randrange(1, 30)
        got += base.feed(stream[i:i + n])
        i += n
    assert [r.msg.command_id for r in got] == list(range(20))


def test_false_sync_with_long_length_does_not_stall():
    seen = []
    reader = FrameReader(lambda c: seen.append(c) or c if c[2] == 0x42 else None)
    good = bytes([SYNC, 3 + MAC_LEN, 0x42, 0, 1]) + bytes(MAC_LEN)
    out = reader.feed(bytes([SYNC, 200]) + good)
    assert out == [good]

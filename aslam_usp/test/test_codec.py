"""USP framing and the stream decoder: identity, corruption, resync, bounds.

The documented example frames are in test_golden_vectors.py.
"""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_usp import services as svc
from aslam_usp.codec import (
    HEADER,
    MAX_PAYLOAD,
    StreamDecoder,
    UspError,
    encode_telegram,
    xor_checksum,
)
from aslam_usp.profile import Profile, Sector, build_profile, parse_profile
from aslam_usp.replies import plausible_reply


def test_checksum_is_xor_not_sum():
    assert xor_checksum(b'\x01\x01') == 0
    assert xor_checksum(bytes(range(256))) == 0
    long = bytes(np.random.default_rng(1).integers(0, 256, 5000, dtype=np.uint8))
    value = 0
    for byte in long:
        value ^= byte
    assert xor_checksum(long) == value


def test_encode_rejects_payload_without_service():
    with pytest.raises(UspError):
        encode_telegram(b'\x01')


payloads = st.binary(min_size=2, max_size=300)


@settings(max_examples=150, deadline=None)
@given(st.lists(payloads, min_size=1, max_size=6), st.data())
def test_encode_decode_identity_for_any_split(items, data):
    stream = b''.join(encode_telegram(p) for p in items)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=8)))
    decoder = StreamDecoder()
    out = []
    for a, b in zip([0] + cuts, cuts + [len(stream)]):
        out += decoder.feed(stream[a:b])
    assert out == items
    assert decoder.buffered == 0
    assert decoder.dropped_telegrams == 0 and decoder.dropped_bytes == 0


def _profile_payload(seed, n_points):
    rng = np.random.default_rng(seed)
    sector = Sector(sector_num=0, step_ticks=8, n_points=n_points,
                    t_start_ms=int(rng.integers(0, 65536)), start_dir_ticks=0,
                    distance_raw=rng.integers(0, 65536, n_points).astype(np.uint16),
                    echo_raw=rng.integers(0, 65536, n_points).astype(np.uint16),
                    t_end_ms=7, end_dir_ticks=8 * (n_points - 1))
    return build_profile(Profile(0x3DFF, [sector], seed, seed, 0, bytes(4)))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2 ** 16), st.integers(1, 40), st.integers(0, 10 ** 6), st.integers(1, 255))
def test_single_byte_corruption_is_detected_or_resynced(seed, n_points, where, flip):
    """One corrupted byte loses at most the frame it hit; nothing wrong is ever delivered."""
    frames = [_profile_payload(seed + i, n_points + i) for i in range(3)]
    stream = bytearray(b''.join(encode_telegram(p) for p in frames))
    where %= len(stream)
    stream[where] ^= flip
    decoder = StreamDecoder(validator=plausible_reply)
    out = decoder.feed(bytes(stream))
    # a length field corrupted upwards waits for more bytes: later traffic completes it
    out += decoder.feed(encode_telegram(frames[0]) * 2 + bytes(MAX_PAYLOAD + 9))
    delivered = out[:-2] if out[-2:] == [frames[0]] * 2 else out
    assert all(p in frames for p in delivered)
    for p in delivered:
        parse_profile(p)
    hit = next(i for i, end in enumerate(_frame_ends(frames)) if where < end)
    assert delivered == [p for i, p in enumerate(frames) if i != hit]
    assert decoder.dropped_telegrams >= 1 or decoder.dropped_bytes >= 1


def _frame_ends(payloads):
    end = 0
    for p in payloads:
        end += len(encode_telegram(p))
        yield end


def test_absurd_length_is_rejected_without_buffering():
    decoder = StreamDecoder(max_payload=1000)
    good = encode_telegram(svc.get_status())
    bogus = HEADER + (10 ** 9).to_bytes(4, 'big') + bytes(50)
    assert decoder.feed(bogus + good) == [svc.get_status()]
    assert decoder.bad_lengths == 1
    assert decoder.buffered == 0


def test_garbage_between_frames_is_skipped_and_counted():
    decoder = StreamDecoder()
    good = encode_telegram(svc.get_status())
    out = decoder.feed(b'\x02US\x00garbage\x02' + good + b'\x02USPxx' + good)
    assert out == [svc.get_status()] * 2
    assert decoder.dropped_bytes > 0


def test_header_split_across_reads_survives():
    decoder = StreamDecoder()
    frame = encode_telegram(svc.trans_measure())
    for k in range(1, 4):
        assert decoder.feed(b'xyz' + frame[:k]) == []
        assert decoder.feed(frame[k:]) == [svc.trans_measure()]


def test_swallowed_frames_are_recovered_after_a_bad_length():
    """A length corrupted upwards hides the next frames; they are rescanned, not lost."""
    decoder = StreamDecoder(max_payload=100)
    a, b = encode_telegram(b'\x81\x02abcd'), encode_telegram(b'\x81\x02efgh')
    broken = bytearray(a)
    broken[7] = 60  # payload length 6 -> 60: the frame now reaches into b and beyond
    out = decoder.feed(bytes(broken) + b)
    out += decoder.feed(bytes(70))
    assert out == [b'\x81\x02efgh']
    assert decoder.bad_checksums + decoder.rejected == 1

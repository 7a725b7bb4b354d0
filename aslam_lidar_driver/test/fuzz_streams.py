"""Fuzz cases for the USP decoder and parsers (shared by the tests and bench/bench_lidar.py).

A case is a random byte stream, or a valid stream of replies and profiles mutated by flips,
insertions, deletions, duplicated slices, fake headers and absurd lengths. `run_case` feeds it
in random chunks through everything the driver applies to received bytes and returns the
exceptions other than the codec's own UspError.
"""

import random

import numpy as np

from aslam_lidar_driver.core import services as svc
from aslam_lidar_driver.core.profile import KNOWN_BITS, PROFILE_REPLY, parse_profile
from aslam_lidar_driver.core.scan import profile_to_scan
from aslam_lidar_driver.core.session import plausible_reply
from aslam_lidar_driver.core.usp_codec import (
    HEADER,
    HEADER_LEN,
    MAX_PAYLOAD,
    StreamDecoder,
    UspError,
    encode_telegram,
)
from aslam_sim.ld_oem.device import LdOemDevice

BUFFER_BOUND = HEADER_LEN + MAX_PAYLOAD + 1


def _valid_stream(rng):
    """Return a burst of real device output: replies and profiles of random formats/sectors."""
    device = LdOemDevice()
    now = 0.0
    out = []
    if rng.random() < 0.8:  # mostly narrow sectors: short telegrams, many cases per second
        stop = rng.randrange(0, 5760, 8)
        width = rng.randrange(8, 640, 8)
        device.handle(svc.set_function(0, 3, stop), now)
        device.handle(svc.set_function(1, 1, (stop + width) % 5760), now)
        device.handle(svc.set_function(2, 0, 0), now)
        device.sectors.sort(key=lambda s: (s[0] == 0, s[1]))
    for request in (svc.get_status(), svc.get_identification(1), svc.get_config(),
                    svc.get_function(0), svc.trans_rotate(10), svc.trans_measure(),
                    svc.get_sync_clock()):
        out.append(device.handle(request, now))
    fmt = rng.choice([0x39FF, 0x3DFF, 0x3FFF, 0x0700, rng.randrange(KNOWN_BITS + 1)])
    device.handle(svc.get_profile(0, fmt), now)
    for k in range(rng.randint(1, 3)):
        out.append(device.build_profile(0.1 * k, lambda a: 1.0 + np.abs(np.sin(a)) * 20.0))
    return b''.join(encode_telegram(p) for p in out if p is not None)


_POOLS = {}


def _pool(seed, size=64):
    """Return `size` valid streams, built once per seed (device simulation is the slow part)."""
    if seed not in _POOLS:
        rng = random.Random(seed)
        _POOLS[seed] = [_valid_stream(rng) for _ in range(size)]
    return _POOLS[seed]


def make_case(rng, pool=None):
    """Return one fuzz stream (bytes): random bytes, or a mutated valid stream."""
    if rng.random() < 0.15:
        return rng.randbytes(rng.randint(0, 2000))
    data = bytearray(rng.choice(pool) if pool else _valid_stream(rng))
    for _ in range(rng.randint(1, 8)):
        op = rng.random()
        pos = rng.randrange(len(data) + 1)
        if op < 0.35 and data:
            data[min(pos, len(data) - 1)] ^= rng.randrange(1, 256)
        elif op < 0.5:
            data[pos:pos] = rng.randbytes(rng.randint(1, 40))
        elif op < 0.6:
            del data[pos:pos + rng.randint(1, 200)]
        elif op < 0.7 and data:
            a = rng.randrange(len(data))
            data[pos:pos] = data[a:a + rng.randint(1, 300)]
        elif op < 0.85:
            length = rng.choice([0, 1, 2, 3, 0xFFFFFFFF, MAX_PAYLOAD, MAX_PAYLOAD + 1,
                                 rng.randrange(1 << 32)])
            data[pos:pos] = HEADER + length.to_bytes(4, 'big')
        else:
            code = rng.choice([0x81, 0x82, 0x83, 0x84, rng.randrange(256)])
            payload = bytes([code, rng.randrange(256)]) + rng.randbytes(rng.randint(0, 60))
            data[pos:pos] = encode_telegram(payload)
    return bytes(data)


def consume(payload):
    """Apply every parser the driver would use to one decoded payload."""
    service = svc.service_of(payload)
    if service == PROFILE_REPLY and len(payload) > 4:
        profile = parse_profile(payload, points_hint=[720])
        profile_to_scan(profile, 8, 10, 250.0, echo=True)
    elif service in (svc.reply_service(svc.Service.GET_STATUS),
                     svc.reply_service(svc.Service.TRANS_ROTATE)):
        svc.parse_status(payload)
    elif service == svc.reply_service(svc.Service.TRANS_MEASURE):
        svc.parse_trans_measure(payload)
    elif service == svc.reply_service(svc.Service.GET_IDENTIFICATION):
        svc.parse_identification(payload)
    elif service == svc.reply_service(svc.Service.GET_CONFIG):
        svc.parse_global_config(payload)
    elif service == svc.reply_service(svc.Service.GET_FUNCTION):
        svc.parse_function(payload)
    elif service == svc.reply_service(svc.Service.GET_SYNC_CLOCK):
        svc.parse_clock(payload)


def run_case(data, rng):
    """Decode and parse one stream; return (unexpected exceptions, largest buffer seen)."""
    decoder = StreamDecoder(validator=plausible_reply)
    unexpected = []
    largest = 0
    pos = 0
    while pos < len(data):
        size = rng.randint(1, 2048)
        for payload in decoder.feed(data[pos:pos + size]):
            try:
                consume(payload)
            except UspError:
                pass
            except Exception as exc:  # noqa: BLE001 - that is what the fuzzer looks for
                unexpected.append((exc, payload))
        largest = max(largest, decoder.buffered)
        pos += size
    return unexpected, largest


def fuzz(n_cases, seed=0):
    """Run n_cases; return (unexpected exceptions, largest decoder buffer in bytes)."""
    rng = random.Random(seed)
    pool = _pool(seed)
    unexpected, largest = [], 0
    for _ in range(n_cases):
        errors, buffered = run_case(make_case(rng, pool), rng)
        unexpected += errors
        largest = max(largest, buffered)
    return unexpected, largest

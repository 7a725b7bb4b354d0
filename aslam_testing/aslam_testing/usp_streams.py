"""Fuzz cases for the USP decoder and parsers (shared by the driver's tests and bench_lidar).

A case is a random byte stream, or a valid stream of replies and profiles mutated by flips,
insertions, deletions, duplicated slices, fake headers and absurd lengths. `run_case` feeds it
in random chunks through a decoder and a consumer (by default every aslam_usp parser; the
driver adds its scan conversion) and returns the exceptions other than the codec's UspError.

Valid streams come from a device model passed in as ``device_factory`` (the emulator's
``LdOemDevice``: ``handle(request, now_s)``, ``build_profile(rev_start_s, ranges_fn)`` and a
``sectors`` list), so this module depends on the protocol package only.
"""

import random

import numpy as np

from aslam_usp import services as svc
from aslam_usp.codec import (
    HEADER,
    HEADER_LEN,
    MAX_PAYLOAD,
    StreamDecoder,
    UspError,
    encode_telegram,
)
from aslam_usp.profile import KNOWN_BITS, PROFILE_REPLY, parse_profile
from aslam_usp.replies import plausible_reply

BUFFER_BOUND = HEADER_LEN + MAX_PAYLOAD + 1


def parse_reply(payload):
    """Apply every aslam_usp parser a host would use to one decoded payload."""
    service = svc.service_of(payload)
    if service == PROFILE_REPLY and len(payload) > 4:
        return parse_profile(payload, points_hint=[720])
    if service in (svc.reply_service(svc.Service.GET_STATUS),
                   svc.reply_service(svc.Service.TRANS_ROTATE)):
        return svc.parse_status(payload)
    if service == svc.reply_service(svc.Service.TRANS_MEASURE):
        return svc.parse_trans_measure(payload)
    if service == svc.reply_service(svc.Service.GET_IDENTIFICATION):
        return svc.parse_identification(payload)
    if service == svc.reply_service(svc.Service.GET_CONFIG):
        return svc.parse_global_config(payload)
    if service == svc.reply_service(svc.Service.GET_FUNCTION):
        return svc.parse_function(payload)
    if service == svc.reply_service(svc.Service.GET_SYNC_CLOCK):
        return svc.parse_clock(payload)
    return None


class StreamFuzzer:
    """Make fuzz streams from a device model and run them through decoder and consumer."""

    def __init__(self, device_factory, consume=parse_reply):
        self.device_factory = device_factory
        self.consume = consume
        self._pools = {}

    def valid_stream(self, rng):
        """Return a burst of device output: replies and profiles of random formats/sectors."""
        device = self.device_factory()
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

    def pool(self, seed, size=64):
        """Return `size` valid streams, built once per seed (the device model is the slow part)."""
        if seed not in self._pools:
            rng = random.Random(seed)
            self._pools[seed] = [self.valid_stream(rng) for _ in range(size)]
        return self._pools[seed]

    def make_case(self, rng, pool=None):
        """Return one fuzz stream (bytes): random bytes, or a mutated valid stream."""
        if rng.random() < 0.15:
            return rng.randbytes(rng.randint(0, 2000))
        data = bytearray(rng.choice(pool) if pool else self.valid_stream(rng))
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

    def run_case(self, data, rng):
        """Decode and consume one stream; return (unexpected exceptions, largest buffer)."""
        decoder = StreamDecoder(validator=plausible_reply)
        unexpected = []
        largest = 0
        pos = 0
        while pos < len(data):
            size = rng.randint(1, 2048)
            for payload in decoder.feed(data[pos:pos + size]):
                try:
                    self.consume(payload)
                except UspError:
                    pass
                except Exception as exc:  # noqa: BLE001 - that is what the fuzzer looks for
                    unexpected.append((exc, payload))
            largest = max(largest, decoder.buffered)
            pos += size
        return unexpected, largest

    def fuzz(self, n_cases, seed=0):
        """Run n_cases; return (unexpected exceptions, largest decoder buffer in bytes)."""
        rng = random.Random(seed)
        pool = self.pool(seed)
        unexpected, largest = [], 0
        for _ in range(n_cases):
            errors, buffered = self.run_case(self.make_case(rng, pool), rng)
            unexpected += errors
            largest = max(largest, buffered)
        return unexpected, largest

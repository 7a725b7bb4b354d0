"""USP telegram framing of the LD-OEM 1000 over TCP, and a resynchronising stream decoder.

Frame: STX 'USP' (02 55 53 50), payload length (uint32 big-endian, payload bytes only),
payload (service code, subcode, big-endian words), XOR of the payload bytes. There is no
trailer, so the decoder finds frames by their header and trusts nothing until the checksum
(and an optional payload validator) agrees; on any doubt it restarts the search one byte
after the suspect header, so frames swallowed by a corrupted length field are recovered.
"""

import struct

import numpy as np

HEADER = b'\x02USP'
HEADER_LEN = 8
TRAILER_LEN = 1
# The largest sane payload: 2881 points x (range, direction, echo) + 8 sectors of overhead.
# [ST] allows 5816 bytes, [HD] 14400; range+echo at 0.125 deg needs 11554.
MAX_PAYLOAD = 20000
_LENGTH = struct.Struct('>I')


class UspError(Exception):
    """Malformed telegram or payload: the only error type the codec layer raises."""


def xor_checksum(payload):
    """Return the 8-bit XOR of all payload bytes (64 bits at a time, then folded)."""
    size = len(payload)
    whole = size - size % 8
    value = 0
    if whole >= 64:
        value = int(np.bitwise_xor.reduce(np.frombuffer(payload, np.uint64, whole // 8)))
        value ^= value >> 32
        value ^= value >> 16
        value ^= value >> 8
        value &= 0xFF
    else:
        whole = 0
    for byte in payload[whole:]:
        value ^= byte
    return value


def encode_telegram(payload):
    """Frame a payload (service code, subcode, data) as one USP telegram."""
    payload = bytes(payload)
    if len(payload) < 2:
        raise UspError(f'payload of {len(payload)} bytes: needs service code and subcode')
    if len(payload) > 0xFFFFFFFF:
        raise UspError('payload longer than the 32-bit length field')
    return (HEADER + len(payload).to_bytes(4, 'big') + payload
            + bytes((xor_checksum(payload),)))


class StreamDecoder:
    """Split a TCP byte stream into USP payloads, resyncing after garbage or bad frames.

    `feed(data)` returns the complete, checksum-valid payloads found so far. The buffer never
    holds more than one maximal frame after `feed` returns: a length field above
    `max_payload` is rejected at once instead of being waited for. `validator(payload)`, if
    given, can veto a frame whose checksum passed by chance (1 in 256 for a corrupted length
    field); a vetoed frame is treated like a bad checksum.
    """

    def __init__(self, max_payload=MAX_PAYLOAD, validator=None):
        if max_payload < 2:
            raise UspError('max_payload must be at least 2')
        self.max_payload = int(max_payload)
        self.validator = validator
        self._buf = bytearray()
        self.telegrams = 0
        self.bad_checksums = 0
        self.bad_lengths = 0
        self.rejected = 0
        self.dropped_bytes = 0

    @property
    def dropped_telegrams(self):
        """Return how many candidate frames were discarded (checksum, length or validator)."""
        return self.bad_checksums + self.bad_lengths + self.rejected

    @property
    def buffered(self):
        """Return the number of bytes waiting for the rest of their frame."""
        return len(self._buf)

    def reset(self):
        """Forget buffered bytes (after a reconnect); counters are kept."""
        self._buf.clear()

    def feed(self, data):
        """Append received bytes and return the list of complete valid payloads."""
        buf = self._buf
        buf += data
        out = []
        pos = 0
        used = 0
        size = len(buf)
        while True:
            start = buf.find(HEADER, pos)
            if start < 0:
                pos = self._keep_header_prefix(buf, pos)
                break
            pos = start
            if size - pos < HEADER_LEN:
                break
            (length,) = _LENGTH.unpack_from(buf, pos + 4)
            if length < 2 or length > self.max_payload:
                self.bad_lengths += 1
                pos += 1
                continue
            end = pos + HEADER_LEN + length + TRAILER_LEN
            if size < end:
                break
            with memoryview(buf) as view:
                payload = bytes(view[pos + HEADER_LEN:end - 1])
            if xor_checksum(payload) != buf[end - 1]:
                self.bad_checksums += 1
                pos += 1
                continue
            if self.validator is not None and not self._valid(payload):
                self.rejected += 1
                pos += 1
                continue
            out.append(payload)
            self.telegrams += 1
            used += end - pos
            pos = end
        self.dropped_bytes += pos - used
        del buf[:pos]
        return out

    def _valid(self, payload):
        try:
            return bool(self.validator(payload))
        except UspError:
            return False

    @staticmethod
    def _keep_header_prefix(buf, pos):
        """Return where to cut so that a header split across reads survives."""
        for keep in (3, 2, 1):
            if len(buf) - pos >= keep and buf.endswith(HEADER[:keep]):
                return len(buf) - keep
        return len(buf)

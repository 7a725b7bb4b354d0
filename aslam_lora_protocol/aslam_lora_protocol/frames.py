"""Frame codec: sync + length framing, truncated HMAC-SHA256 over a 32-bit counter, replay window.

On air and on the UART a frame is (docs/lora_protocol.md, section 2)::

    A5 | LEN | TYPE | CTR16 (big endian) | PAYLOAD ... | MAC (6 bytes)

LEN counts the bytes after itself. The MAC is the first 6 bytes of
HMAC-SHA256(key, TYPE || CTR32 || PAYLOAD) with the full 32-bit counter (the receiver
rebuilds its upper half, as LoRaWAN does with FCnt), so a frame is only valid once.
"""

from dataclasses import dataclass
import hashlib
import hmac

SYNC = 0xA5
HEADER_LEN = 5                      # sync, len, type, counter low 16 bits
MAC_LEN = 6
OVERHEAD = HEADER_LEN + MAC_LEN     # bytes added to every payload
MIN_LEN_FIELD = 3 + MAC_LEN         # LEN of a frame with an empty payload
MAX_FRAME = 2 + 255
DIR_BASE_TO_HOST = 0x80             # TYPE bit 7: set on frames sent by the base
SESSION_LABEL = b'aslam-lora-v1 session'
REPLAY_WINDOW = 64


class MacKey:
    """HMAC-SHA256 with the key's inner and outer pads hashed once, copied per frame."""

    def __init__(self, key):
        key = bytes(key)
        if len(key) < 16:
            raise ValueError('the link key must be at least 16 bytes')
        self._ctx = hmac.new(key, digestmod=hashlib.sha256)

    def tag(self, msg_type, counter, payload):
        """Return the 6-byte MAC of one frame."""
        ctx = self._ctx.copy()
        ctx.update(bytes((msg_type,)) + (counter & 0xFFFFFFFF).to_bytes(4, 'big') + payload)
        return ctx.digest()[:MAC_LEN]

    def derive(self, label, *parts):
        """Return HMAC(key, label || parts...) (32 bytes), used for the session key."""
        ctx = self._ctx.copy()
        ctx.update(label + b''.join(parts))
        return ctx.digest()


def session_key(master, host_nonce, base_nonce):
    """Session key = HMAC-SHA256(K, label || host_nonce || base_nonce) as a MacKey."""
    return MacKey(master.derive(SESSION_LABEL, host_nonce, base_nonce))


def encode_frame(mac_key, msg_type, counter, payload):
    """Return the bytes of one authenticated frame."""
    payload = bytes(payload)
    length = 3 + len(payload) + MAC_LEN
    if length > 255:
        raise ValueError(f'payload of {len(payload)} bytes does not fit one frame')
    head = bytes((SYNC, length, msg_type)) + (counter & 0xFFFF).to_bytes(2, 'big')
    return head + payload + mac_key.tag(msg_type, counter, payload)


@dataclass(frozen=True)
class RawFrame:
    """A length-consistent candidate frame, not yet authenticated."""

    msg_type: int
    counter16: int
    payload: bytes
    mac: bytes

    @classmethod
    def parse(cls, data):
        data = bytes(data)
        if len(data) < 2 + MIN_LEN_FIELD or data[0] != SYNC or data[1] + 2 != len(data):
            raise ValueError('not a frame')
        return cls(data[2], int.from_bytes(data[3:5], 'big'), data[5:-MAC_LEN], data[-MAC_LEN:])


def expand_counter(counter16, highest):
    """Rebuild the 32-bit counter nearest above highest - 2^15 from its low 16 bits."""
    base = highest & ~0xFFFF
    candidate = base | counter16
    if candidate < highest - 0x8000:
        candidate += 0x10000
    elif candidate > highest + 0x8000 and candidate >= 0x10000:
        candidate -= 0x10000
    return candidate


class ReplayWindow:
    """Sliding anti-replay window (RFC 4303 style) over 32-bit counters.

    A counter is new if it is above the highest accepted one, or inside the last ``size``
    counters and not yet seen. ``gap`` counts counters skipped over (lost frames).
    """

    def __init__(self, size=REPLAY_WINDOW):
        self.size = size
        self.highest = 0
        self._seen = 0          # bit i set: counter highest - i was accepted
        self.lost = 0

    def reset(self):
        self.highest, self._seen, self.lost = 0, 0, 0

    def is_new(self, counter):
        if counter <= 0:
            return False
        if counter > self.highest:
            return True
        offset = self.highest - counter
        return offset < self.size and not (self._seen >> offset) & 1

    def recent_loss(self):
        """Fraction of the last ``size`` counters (up to the highest) never received."""
        n = min(self.size, self.highest)
        if n <= 0:
            return 0.0
        return 1.0 - bin(self._seen & ((1 << n) - 1)).count('1') / n

    def accept(self, counter):
        """Mark counter as used (call only after the MAC verified)."""
        if counter > self.highest:
            shift = counter - self.highest
            if self.highest:
                self.lost += shift - 1
            self._seen = ((self._seen << shift) | 1) & ((1 << self.size) - 1)
            self.highest = counter
        else:
            self._seen |= 1 << (self.highest - counter)
            self.lost = max(0, self.lost - 1)   # a late frame was not lost after all


class FrameReader:
    """Split a UART byte stream into candidate frames and resynchronise after bad data.

    The UART gives no frame boundaries (the module splits and merges packets), so the reader
    hunts for SYNC, reads LEN and asks ``check(raw_bytes)`` whether the candidate
    authenticates. A rejected candidate costs one byte of resync; candidates starting inside
    it (a SYNC byte in its payload or MAC) are tried again but not counted twice. An
    incomplete candidate is given up as soon as a later complete one authenticates (a false
    SYNC with a large LEN must not stall the link).
    """

    def __init__(self, check, max_buffer=4 * MAX_FRAME, on_reject=None):
        self._check = check
        self._on_reject = on_reject
        self._buf = bytearray()
        self._max_buffer = max_buffer
        self._consumed = 0          # bytes dropped from the front so far (absolute offset)
        self._shadow = 0            # bytes still inside the last counted rejected candidate
        self._pending = None        # (absolute offset, result, length) of a frame found ahead
        self.rejected = 0           # rejected candidates (counted once per bad span)
        self.garbage_bytes = 0      # bytes dropped while hunting for SYNC

    def _drop(self, n):
        self._shadow = max(0, self._shadow - n)
        self._consumed += n
        del self._buf[:n]

    def feed(self, data):
        """Add received bytes; return the list of results check() accepted, in order."""
        self._buf += data
        if len(self._buf) > self._max_buffer:
            excess = len(self._buf) - self._max_buffer
            self.garbage_bytes += excess
            self._drop(excess)
            self._pending = None
        out = []
        while self._buf:
            if self._pending is not None and self._pending[0] <= self._consumed:
                offset, result, n = self._pending
                self._pending = None
                if offset == self._consumed:
                    self._drop(n)
                    out.append(result)
                continue
            i = self._buf.find(SYNC)
            if i < 0:
                self._hunt(len(self._buf))
                break
            if i:
                self._hunt(i)
                continue
            if len(self._buf) < 2:
                break
            length = self._buf[1]
            if length < MIN_LEN_FIELD:
                self._hunt(1)
                continue
            if len(self._buf) < 2 + length and not self._give_up_incomplete():
                break
            if len(self._buf) < 2 + length:
                continue
            candidate = bytes(self._buf[:2 + length])
            result = self._check(candidate)
            if result is not None:
                self._drop(len(candidate))
                out.append(result)
                continue
            if self._shadow == 0:       # candidates inside a rejected one are not counted
                self._count_reject()
                self._shadow = len(candidate)
            self._drop(1)
        return out

    def _hunt(self, n):
        if self._shadow == 0:
            self.garbage_bytes += n
        self._drop(n)

    def _give_up_incomplete(self):
        """Drop the incomplete candidate at the front if a complete valid frame follows it."""
        if self._pending is None:
            later = self._later_valid()
            if later is None:
                return False
            offset, result, n = later
            self._pending = (self._consumed + offset, result, n)
        if self._shadow == 0:
            self._count_reject('malformed')         # truncated: its tail never arrived
            self._shadow = self._pending[0] - self._consumed
        self._drop(1)
        return True

    def _count_reject(self, reason=None):
        self.rejected += 1
        if self._on_reject is not None:
            self._on_reject(reason)

    def _later_valid(self):
        """Find a later complete candidate that authenticates: (offset, result, len) or None."""
        j = self._buf.find(SYNC, 1)
        while j >= 0:
            if j + 2 <= len(self._buf):
                length = self._buf[j + 1]
                end = j + 2 + length
                if length >= MIN_LEN_FIELD and end <= len(self._buf):
                    result = self._check(bytes(self._buf[j:end]))
                    if result is not None:
                        return j, result, 2 + length
            j = self._buf.find(SYNC, j + 1)
        return None

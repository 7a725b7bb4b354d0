"""One end of the authenticated link: session handshake, sealing, verification, replay checks.

HELLO / HELLO_ACK are authenticated with the long-term key and carry fresh nonces; every
other frame uses the session key HMAC(K, label || host_nonce || base_nonce) and a counter that
restarts at 1 per session and direction. The base keeps its current session until a frame
authenticates under the new one, so a replayed HELLO cannot take the link down.
"""

from dataclasses import dataclass
import hmac
import os

from .frames import (
    DIR_BASE_TO_HOST,
    FrameReader,
    MacKey,
    RawFrame,
    ReplayWindow,
    encode_frame,
    expand_counter,
    session_key,
)
from .messages import HELLO_ACK, SESSIONLESS, Hello, HelloAck, decode_message

REJECT_REASONS = ('mac', 'replay', 'direction', 'malformed', 'no_session', 'stale_hello')


@dataclass(frozen=True)
class Received:
    """An authenticated, decoded message with its frame counter and on-air length [bytes]."""

    msg: object
    counter: int
    frame_len: int


class LinkStats:
    """Counters shared by the host driver and the base firmware."""

    def __init__(self):
        self.sent = 0
        self.received = 0
        self.rejected = dict.fromkeys(REJECT_REASONS, 0)
        self.garbage_bytes = 0

    @property
    def rejected_total(self):
        return sum(self.rejected.values())


class SecureEndpoint:
    """Seal outgoing messages and authenticate incoming bytes for role 'host' or 'base'."""

    def __init__(self, role, key, nonce_source=os.urandom):
        if role not in ('host', 'base'):
            raise ValueError("role must be 'host' or 'base'")
        self.role = role
        self._master = MacKey(key)
        self._nonce = nonce_source
        self._session = None
        self._pending = None            # base: session offered in HELLO_ACK, not yet used
        self._host_nonce = None         # host: nonce of the HELLO in flight
        self.tx_counter = 0
        self.session_epoch = 0          # incremented whenever a new session starts
        self.rx = ReplayWindow()
        self._lost_in_past_sessions = 0
        self.stats = LinkStats()
        self._last_reason = 'mac'
        self._reader = FrameReader(self._check, on_reject=self._count_reject)
        self._tx_dir = DIR_BASE_TO_HOST if role == 'base' else 0

    @property
    def has_session(self):
        return self._session is not None

    @property
    def lost(self):
        """Frames missing from the peer's counter sequences, over every session so far.

        Like the other LinkStats counters this never goes down when a new session starts
        (a link drop and re-HELLO must not hide the losses that caused it).
        """
        return self._lost_in_past_sessions + self.rx.lost

    # -- handshake -----------------------------------------------------------------------------
    def new_hello(self, **limits):
        """Return a HELLO with a fresh nonce (host side; the previous one no longer completes)."""
        self._host_nonce = self._nonce(8)
        return Hello(self._host_nonce, **limits)

    def accept_hello(self, hello, **limits):
        """Offer a session for a verified HELLO (base side); return the HELLO_ACK to send."""
        base_nonce = self._nonce(8)
        offer = session_key(self._master, hello.host_nonce, base_nonce)
        if self._session is None:
            self._adopt(offer)
        else:
            self._pending = offer
        return HelloAck(hello.host_nonce, base_nonce, **limits)

    def _adopt(self, key):
        self._session, self._pending = key, None
        self.session_epoch += 1
        self.tx_counter = 0
        self._lost_in_past_sessions += self.rx.lost
        self.rx.reset()

    # -- sending -------------------------------------------------------------------------------
    def seal(self, msg):
        """Return the frame bytes for msg; raise RuntimeError without a session."""
        msg_type = msg.TYPE
        if (msg_type & DIR_BASE_TO_HOST) != self._tx_dir:
            raise ValueError(f'{self.role} cannot send type 0x{msg_type:02x}')
        if msg_type in SESSIONLESS:
            frame = encode_frame(self._master, msg_type, 0, msg.encode())
        else:
            if self._session is None:
                raise RuntimeError('no session: complete HELLO first')
            self.tx_counter += 1
            frame = encode_frame(self._session, msg_type, self.tx_counter, msg.encode())
        self.stats.sent += 1
        return frame

    # -- receiving -----------------------------------------------------------------------------
    def feed(self, data):
        """Authenticate received bytes; return a list of Received in arrival order."""
        out = self._reader.feed(data)
        self.stats.garbage_bytes = self._reader.garbage_bytes
        return out

    def _count_reject(self, reason=None):
        self.stats.rejected[reason or self._last_reason] += 1

    def _reject(self, reason):
        self._last_reason = reason
        return None

    def _check(self, data):
        raw = RawFrame.parse(data)
        if (raw.msg_type & DIR_BASE_TO_HOST) == self._tx_dir:
            return self._reject('direction')
        if raw.msg_type in SESSIONLESS:
            return self._check_sessionless(raw, len(data))
        keys = [k for k in (self._session, self._pending) if k is not None]
        if not keys:
            return self._reject('no_session')
        for key in keys:
            counter = expand_counter(raw.counter16, self.rx.highest if key is self._session
                                     else 0)
            if hmac.compare_digest(key.tag(raw.msg_type, counter, raw.payload), raw.mac):
                break
        else:
            return self._reject('mac')
        if key is self._pending:
            self._adopt(key)
        if not self.rx.is_new(counter):
            return self._reject('replay')
        self.rx.accept(counter)
        try:
            msg = decode_message(raw.msg_type, raw.payload)
        except ValueError:
            return self._reject('malformed')
        self.stats.received += 1
        return Received(msg, counter, len(data))

    def _check_sessionless(self, raw, frame_len):
        if raw.counter16 != 0 or not hmac.compare_digest(
                self._master.tag(raw.msg_type, 0, raw.payload), raw.mac):
            return self._reject('mac')
        try:
            msg = decode_message(raw.msg_type, raw.payload)
        except ValueError:
            return self._reject('malformed')
        if raw.msg_type == HELLO_ACK:
            if self._host_nonce is None or msg.host_nonce != self._host_nonce:
                return self._reject('stale_hello')     # an old HELLO_ACK played back
            self._adopt(session_key(self._master, msg.host_nonce, msg.base_nonce))
            self._host_nonce = None
        self.stats.received += 1
        return Received(msg, 0, frame_len)

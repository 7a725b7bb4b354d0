"""One end of the authenticated link: session handshake, sealing, verification, replay checks.

HELLO / HELLO_ACK are authenticated with the long-term key and carry fresh nonces; every
other frame uses the session key HMAC(K, label || host_nonce || base_nonce) and a counter that
restarts at 1 per session and direction.

A HELLO carries no proof of freshness (anyone can replay one), so the base commits to nothing
when it answers: the offer stays *pending* (one of ``PENDING_SLOTS``) until a frame verifies
under its key, which only a holder of K who saw the base's fresh nonce can make. Only then
does the session, with the parameters granted in its HELLO_ACK, replace the running one.
A HELLO whose nonce the base has answered before is dropped silently, and the base answers
HELLOs at a bounded rate (``HelloLimiter``), so replays cost bounded air time and cannot push
the host's genuine pending offer out (docs/lora_protocol.md section 4).
"""

from collections import deque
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

REJECT_REASONS = ('mac', 'replay', 'direction', 'malformed', 'no_session', 'stale_hello',
                  'hello_replay', 'hello_limited')
PENDING_SLOTS = 4       # base: offers awaiting their first frame (oldest goes first)
SEEN_HELLOS = 32        # base: host nonces already answered (a repeat is a replay)
HOST_HELLOS = 4         # host: recent HELLO nonces whose HELLO_ACK is still welcome
NONCE_HISTORY = 64      # base: own nonces kept to catch a nonce source that repeats


class NonceReuseError(RuntimeError):
    """The nonce source returned a value it returned before: it is not a random source."""


class HelloLimiter:
    """Token bucket for HELLO_ACKs: at most ``burst`` at once, then one per ``interval_s``.

    Replays of distinct recorded HELLOs are answered at this rate at most. With
    ``burst < PENDING_SLOTS`` a pending offer survives at least
    ``(PENDING_SLOTS - burst + 1) * interval_s`` of replays (section 4).
    """

    def __init__(self, interval_s, burst=2):
        if interval_s <= 0 or not 1 <= burst < PENDING_SLOTS:
            raise ValueError(f'need interval_s > 0 and 1 <= burst < {PENDING_SLOTS}')
        self.interval_s = float(interval_s)
        self.burst = int(burst)
        self._tokens = float(burst)
        self._t_s = None

    def take(self, now_s):
        """Spend one token if there is one; return whether a HELLO_ACK may be sent."""
        if self._t_s is not None:
            elapsed = max(0.0, now_s - self._t_s)
            self._tokens = min(self.burst, self._tokens + elapsed / self.interval_s)
        self._t_s = now_s
        if self._tokens < 1.0:
            return False
        self._tokens -= 1.0
        return True


@dataclass(frozen=True)
class Offer:
    """A session the base offered in a HELLO_ACK: its key and what the two sides agreed."""

    key: object
    hello: object
    ack: object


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
        self.session_offer = None       # base: the Offer of the running session
        self._pending = deque(maxlen=PENDING_SLOTS)     # base: Offers not yet confirmed
        self._seen_hellos = deque(maxlen=SEEN_HELLOS)   # base: host nonces answered
        self._own_nonces = deque(maxlen=NONCE_HISTORY)  # base: nonces drawn this boot
        self._host_nonces = deque(maxlen=HOST_HELLOS)   # host: nonces of recent HELLOs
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
        """Return a HELLO with a fresh nonce (host side).

        A HELLO_ACK for any of the last ``HOST_HELLOS`` HELLOs still completes (the base may
        answer a retried HELLO late); one that completes retires its nonce and older ones.
        """
        nonce = self._nonce(8)
        self._host_nonces.append(nonce)
        return Hello(nonce, **limits)

    def accept_hello(self, hello, now_s=0.0, limiter=None, **limits):
        """Answer a verified HELLO (base side): return the HELLO_ACK to send, or None.

        None (and a ``hello_replay`` / ``hello_limited`` count) when the HELLO's nonce was
        answered before or ``limiter`` has no token. The offer stays pending; the running
        session, if any, is untouched until a frame verifies under the offered key.
        """
        if hello.host_nonce in self._seen_hellos:
            self.stats.rejected['hello_replay'] += 1
            return None
        if limiter is not None and not limiter.take(now_s):
            self.stats.rejected['hello_limited'] += 1
            return None
        self._seen_hellos.append(hello.host_nonce)
        base_nonce = self._fresh_nonce()
        ack = HelloAck(hello.host_nonce, base_nonce, **limits)
        self._pending.append(Offer(session_key(self._master, hello.host_nonce, base_nonce),
                                   hello, ack))
        return ack

    @property
    def pending_count(self):
        return len(self._pending)

    def _fresh_nonce(self):
        nonce = bytes(self._nonce(8))
        if len(nonce) != 8 or nonce in self._own_nonces:
            raise NonceReuseError('the base nonce source repeated a value: it must be a '
                                  'CSPRNG or TRNG (docs/lora_protocol.md section 4)')
        self._own_nonces.append(nonce)
        return nonce

    def _confirm(self, offer):
        """Make a pending offer the session; offers older than it are dropped."""
        while self._pending:
            if self._pending.popleft() is offer:
                break
        self.session_offer = offer
        self._adopt(offer.key)

    def _adopt(self, key):
        self._session = key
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
        if self._session is None and not self._pending:
            return self._reject('no_session')
        offer, counter = self._verify(raw)
        if counter is None:
            return self._reject('mac')
        if offer is not None:
            self._confirm(offer)
        if not self.rx.is_new(counter):
            return self._reject('replay')
        self.rx.accept(counter)
        try:
            msg = decode_message(raw.msg_type, raw.payload)
        except ValueError:
            return self._reject('malformed')
        self.stats.received += 1
        return Received(msg, counter, len(data))

    def _verify(self, raw):
        """Return (offer or None for the running session, counter); counter None: no key fits.

        The running session is tried first, then the pending offers, newest first.
        """
        if self._session is not None:
            counter = expand_counter(raw.counter16, self.rx.highest)
            if hmac.compare_digest(self._session.tag(raw.msg_type, counter, raw.payload),
                                   raw.mac):
                return None, counter
        counter = expand_counter(raw.counter16, 0)
        for offer in reversed(self._pending):
            if hmac.compare_digest(offer.key.tag(raw.msg_type, counter, raw.payload), raw.mac):
                return offer, counter
        return None, None

    def _check_sessionless(self, raw, frame_len):
        if raw.counter16 != 0 or not hmac.compare_digest(
                self._master.tag(raw.msg_type, 0, raw.payload), raw.mac):
            return self._reject('mac')
        try:
            msg = decode_message(raw.msg_type, raw.payload)
        except ValueError:
            return self._reject('malformed')
        if raw.msg_type == HELLO_ACK:
            if msg.host_nonce not in self._host_nonces:
                return self._reject('stale_hello')     # an old HELLO_ACK played back
            while self._host_nonces.popleft() != msg.host_nonce:
                pass                                    # it and older HELLOs are answered
            self._adopt(session_key(self._master, msg.host_nonce, msg.base_nonce))
        self.stats.received += 1
        return Received(msg, 0, frame_len)

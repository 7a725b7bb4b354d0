"""Session handshake: fresh nonces, pending session on the base, replayed HELLO harmless."""

import pytest

from aslam_lora_protocol import messages as m
from aslam_lora_protocol.session import (
    PENDING_SLOTS,
    SEEN_HELLOS,
    HelloLimiter,
    NonceReuseError,
    SecureEndpoint,
)

KEY = b'k' * 16
LIMITS = {'telemetry_period_ms': 1000, 'command_timeout_ms': 1000, 'max_speed_mm_s': 500,
          'max_wz_mrad_s': 1000, 'max_waypoints': 100}


def handshake(host, base):
    (rx,) = base.feed(host.seal(host.new_hello()))
    ack = base.accept_hello(rx.msg, **LIMITS)
    return host.feed(base.seal(ack)), rx.msg


def test_handshake_and_traffic():
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    got, _ = handshake(host, base)
    assert isinstance(got[0].msg, m.HelloAck)
    assert [type(r.msg) for r in base.feed(host.seal(m.Stop(1)))] == [m.Stop]
    assert [type(r.msg) for r in host.feed(base.seal(m.Ack(m.STOP, 1)))] == [m.Ack]


def test_wrong_key_never_gets_a_session():
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', b'x' * 16)
    assert base.feed(host.seal(host.new_hello())) == []
    assert base.stats.rejected['mac'] == 1 and not base.has_session


def test_stale_hello_ack_rejected():
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    (rx,) = base.feed(host.seal(host.new_hello()))
    old_ack = base.seal(base.accept_hello(rx.msg, **LIMITS))
    for _ in range(4):
        host.new_hello()                  # four retries later the first nonce is dead
    assert host.feed(old_ack) == []
    assert host.stats.rejected['stale_hello'] == 1 and not host.has_session


def test_late_hello_ack_of_a_retried_hello_completes_once():
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    (rx,) = base.feed(host.seal(host.new_hello()))
    late_ack = base.seal(base.accept_hello(rx.msg, **LIMITS))
    host.new_hello()                      # the host retried before the answer came
    assert len(host.feed(late_ack)) == 1 and host.has_session
    assert host.feed(late_ack) == []      # played back: its nonce is used up
    assert host.stats.rejected['stale_hello'] == 1
    assert len(base.feed(host.seal(m.Keepalive()))) == 1 and base.has_session


def test_replayed_hello_does_not_break_the_running_session():
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    hello_frame = host.seal(host.new_hello())
    (rx,) = base.feed(hello_frame)
    host.feed(base.seal(base.accept_hello(rx.msg, **LIMITS)))
    assert len(base.feed(host.seal(m.Keepalive()))) == 1
    epoch, offer = base.session_epoch, base.session_offer
    # an attacker replays the old HELLO: the base does not answer and keeps its session
    for _ in range(100):
        (rx,) = base.feed(hello_frame)
        assert base.accept_hello(rx.msg, **LIMITS) is None
    assert base.stats.rejected['hello_replay'] == 100 and base.pending_count == 0
    assert base.session_epoch == epoch and base.session_offer is offer
    assert len(base.feed(host.seal(m.Stop(3)))) == 1
    assert len(host.feed(base.seal(m.Ack(m.STOP, 3)))) == 1


def test_no_session_until_the_host_proves_it_has_the_key():
    """A HELLO (maybe replayed) only makes an offer; the first frame under it confirms it."""
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    (rx,) = base.feed(host.seal(host.new_hello()))
    ack = base.accept_hello(rx.msg, **LIMITS)
    assert not base.has_session and base.pending_count == 1 and base.session_offer is None
    with pytest.raises(RuntimeError):
        base.seal(m.Ack(m.STOP, 1))       # nothing to send under: no telemetry either
    host.feed(base.seal(ack))
    assert len(base.feed(host.seal(m.Keepalive()))) == 1
    assert base.has_session and base.session_offer.ack == ack and base.pending_count == 0


def test_replays_cannot_push_out_the_genuine_pending_offer():
    """Up to PENDING_SLOTS - 1 offers made after the host's still leave it confirmable."""
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    recorded = []
    for _ in range(PENDING_SLOTS):
        old = SecureEndpoint('host', KEY)
        recorded.append(base.feed(old.seal(old.new_hello()))[0].msg)
    (rx,) = base.feed(host.seal(host.new_hello()))
    host.feed(base.seal(base.accept_hello(rx.msg, **LIMITS)))
    for hello in recorded[:PENDING_SLOTS - 1]:
        assert base.accept_hello(hello, **LIMITS) is not None
    assert len(base.feed(host.seal(m.Keepalive()))) == 1 and base.has_session
    # one more than the slots would evict it: HelloLimiter keeps replays below that rate
    host2 = SecureEndpoint('host', KEY)
    (rx,) = base.feed(host2.seal(host2.new_hello()))
    host2.feed(base.seal(base.accept_hello(rx.msg, **LIMITS)))
    for _ in range(PENDING_SLOTS):
        old = SecureEndpoint('host', KEY)
        assert base.accept_hello(base.feed(old.seal(old.new_hello()))[0].msg, **LIMITS)
    assert base.feed(host2.seal(m.Keepalive())) == []


def test_seen_hello_ring_and_limiter_bound_the_answers():
    base = SecureEndpoint('base', KEY)
    hellos = []
    for _ in range(SEEN_HELLOS):
        h = SecureEndpoint('host', KEY)
        hellos.append(base.feed(h.seal(h.new_hello()))[0].msg)
    limiter = HelloLimiter(interval_s=4.0, burst=2)
    answered = [t for t in range(0, 60) if base.accept_hello(
        hellos[t % len(hellos)], float(t), limiter, **LIMITS) is not None]
    # one per 4 s after a burst of 2; from t = 32 the ring comes round: an answered nonce
    # (0, 1, 4, 8 ...) is never answered again, a refused one (2, 5, 9 ...) may be
    assert answered == [0, 1, 4, 8, 12, 16, 20, 24, 28, 34, 37, 41, 45, 49, 53, 57]
    assert len({t % SEEN_HELLOS for t in answered}) == len(answered)
    assert base.stats.rejected['hello_replay'] == 8
    assert base.stats.rejected['hello_limited'] == 60 - 16 - 8


def test_limiter_guarantees_the_pending_lifetime():
    """With burst B < PENDING_SLOTS, PENDING_SLOTS more offers take (P - B + 1) intervals."""
    limiter = HelloLimiter(interval_s=2.0, burst=2)
    assert limiter.take(0.0)                                   # the host's genuine offer
    t, taken = 0.0, 0
    while taken < PENDING_SLOTS:
        t += 0.01
        taken += limiter.take(t)
    assert t >= (PENDING_SLOTS - 2 + 1) * 2.0 - 0.01 - 1e-9
    with pytest.raises(ValueError):
        HelloLimiter(1.0, burst=PENDING_SLOTS)


def test_a_repeating_nonce_source_is_refused():
    base = SecureEndpoint('base', KEY, nonce_source=lambda n: b'\x00' * n)
    for i in range(2):
        h = SecureEndpoint('host', KEY)
        (rx,) = base.feed(h.seal(h.new_hello()))
        if i == 0:
            base.accept_hello(rx.msg, **LIMITS)
    with pytest.raises(NonceReuseError):
        base.accept_hello(rx.msg, **LIMITS)


def test_host_restart_switches_the_base_on_first_new_frame():
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    handshake(host, base)
    base.feed(host.seal(m.Keepalive()))
    old_epoch = base.session_epoch
    new_host = SecureEndpoint('host', KEY)
    got, _ = handshake(new_host, base)
    assert new_host.has_session and base.session_epoch == old_epoch     # only pending yet
    assert len(base.feed(new_host.seal(m.Keepalive()))) == 1
    assert base.session_epoch == old_epoch + 1
    assert base.feed(host.seal(m.Stop(1))) == []                        # the old host is out
    assert len(new_host.feed(base.seal(m.Progress(1, 2, 0, 5)))) == 1


def test_frames_before_a_session_are_rejected():
    base = SecureEndpoint('base', KEY)
    other_host, other_base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    handshake(other_host, other_base)
    assert base.feed(other_host.seal(m.Keepalive())) == []
    assert base.stats.rejected['no_session'] == 1


def test_lost_frames_are_counted_across_sessions():
    """A link drop ends in a new HELLO; the losses before it must stay in the count."""
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    handshake(host, base)
    base.feed(host.seal(m.Keepalive()))
    frames = [base.seal(m.Progress(1, i, 0, 5)) for i in range(4)]
    host.feed(frames[0])
    host.feed(frames[3])                  # frames 1 and 2 never arrive
    assert host.lost == 2
    epoch = host.session_epoch
    handshake(host, base)                 # the link went down and came back
    base.feed(host.seal(m.Keepalive()))   # the base switches on the host's first new frame
    assert host.session_epoch == epoch + 1 and host.lost == 2
    frames = [base.seal(m.Progress(1, i, 0, 5)) for i in range(3)]
    host.feed(frames[0])
    host.feed(frames[2])
    assert host.lost == 3

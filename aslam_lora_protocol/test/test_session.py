"""Session handshake: fresh nonces, pending session on the base, replayed HELLO harmless."""

from aslam_lora_protocol import messages as m
from aslam_lora_protocol.session import SecureEndpoint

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
    host.new_hello()                      # the host retried: the old nonce is dead
    assert host.feed(old_ack) == []
    assert host.stats.rejected['stale_hello'] == 1 and not host.has_session


def test_replayed_hello_does_not_break_the_running_session():
    host, base = SecureEndpoint('host', KEY), SecureEndpoint('base', KEY)
    hello_frame = host.seal(host.new_hello())
    (rx,) = base.feed(hello_frame)
    host.feed(base.seal(base.accept_hello(rx.msg, **LIMITS)))
    assert len(base.feed(host.seal(m.Keepalive()))) == 1
    epoch = base.session_epoch
    # an attacker replays the old HELLO: the base answers, but keeps the current session
    (rx,) = base.feed(hello_frame)
    attacker_ack = base.seal(base.accept_hello(rx.msg, **LIMITS))
    assert host.feed(attacker_ack) == []            # stale for the host too
    assert base.session_epoch == epoch
    assert len(base.feed(host.seal(m.Stop(3)))) == 1
    assert len(host.feed(base.seal(m.Ack(m.STOP, 3)))) == 1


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

"""Replayed HELLOs against the base firmware (docs/lora_protocol.md section 4).

An attacker in radio range records frames of earlier sessions (no key needed) and plays them
back. These tests use the project's own pieces: HostLink, the base firmware and the LoRa
channel model, stepped together by LinkLoopback.
"""

import pytest

from aslam_lora_protocol import messages as m
from aslam_lora_protocol.frames import RawFrame
from aslam_lora_protocol.host_link import HostLink
from aslam_lora_protocol.link_state import LinkConfig
from aslam_lora_protocol.nonces import BootCounterNonce, MemoryCounterStore
from aslam_lora_protocol.session import NonceReuseError
from aslam_sim.base_firmware.loopback import LinkLoopback

KEY = b'0123456789abcdef0123456789abcdef'


def frame_type(frame):
    return RawFrame.parse(frame).msg_type


def recorded_hellos(n=1, **link_kwargs):
    """HELLO frames a host sent in an earlier session (10 s deadman, 0.5 m/s), as captured."""
    loop = LinkLoopback(KEY, seed=11, **link_kwargs)
    hellos = []
    while len(hellos) < n:
        hellos += [f for f in loop.host.poll(loop.now) if frame_type(f) == m.HELLO]
        loop.now += 5.0                                 # the base never answered
    return hellos[:n]


def base_transmissions(loop):
    """Wrap the firmware's sealing: return the list of message types it puts on air."""
    sent = []
    seal = loop.firmware.endpoint.seal

    def counting(msg):
        sent.append(msg.TYPE)
        return seal(msg)
    loop.firmware.endpoint.seal = counting
    return sent


def running_session():
    """Return a loopback whose link is up with a 1 s deadman and 0.2 m/s, settled."""
    loop = LinkLoopback(KEY, command_timeout_s=1.0, max_speed_mps=0.2)
    assert loop.run_until(lambda: loop.host.link_up, 30)
    loop.run_until(lambda: False, 3)
    fw = loop.firmware
    assert (fw.command_timeout_s, fw.tcfg.max_speed_mps) == (1.0, 0.2)
    return loop


def replay(loop, frame):
    """Play a frame back on the air towards the base (the attacker's radio)."""
    loop.channel.send('host', frame, loop.now)


def test_replayed_hello_changes_nothing_in_the_running_session():
    (old_hello,) = recorded_hellos(command_timeout_s=10.0, max_speed_mps=0.5)
    loop = running_session()
    fw = loop.firmware
    epoch = fw.endpoint.session_epoch
    replay(loop, old_hello)
    loop.run_until(lambda: False, 3)
    assert (fw.command_timeout_s, fw.tcfg.max_speed_mps) == (1.0, 0.2)
    assert fw.endpoint.session_epoch == epoch and loop.host.link_up
    path = loop.host.send_path([(0.5, 0.0), (1.0, 0.0)], 0.2, loop.now)
    assert loop.run_until(lambda: path.state == m.PATH_FOLLOWING, 10)


def test_replayed_hello_costs_at_most_one_hello_ack():
    (old_hello,) = recorded_hellos(command_timeout_s=10.0, max_speed_mps=0.5)
    loop = running_session()
    sent = base_transmissions(loop)
    for _ in range(50):
        replay(loop, old_hello)
        loop.run_until(lambda: False, 1.0)
    assert sent.count(m.HELLO_ACK) <= 1
    assert loop.firmware.endpoint.stats.rejected['hello_replay'] >= 49


def test_many_recorded_hellos_are_held_to_the_hello_ack_rate():
    """Distinct recorded HELLOs: the token bucket bounds the HELLO_ACKs (and their air time)."""
    hellos = recorded_hellos(40, command_timeout_s=10.0)
    loop = running_session()
    sent = base_transmissions(loop)
    t0 = loop.now
    for frame in hellos:
        replay(loop, frame)
        loop.run_until(lambda: False, 1.0)
    limiter = loop.firmware.hello_limiter
    bound = limiter.burst + (loop.now - t0) / limiter.interval_s
    assert 1 <= sent.count(m.HELLO_ACK) <= bound
    assert loop.firmware.command_timeout_s == 1.0 and loop.host.link_up


def test_replays_do_not_starve_the_hosts_new_handshake():
    """A host restart needs a new session; a replay after each HELLO_ACK must not evict it."""
    hellos = iter(recorded_hellos(20, command_timeout_s=10.0))
    loop = running_session()
    loop.host = HostLink(KEY, loop.radio, loop.host.budget, LinkConfig(max_packet=240), seed=3)
    replayed = 0
    t_end = loop.now + 20.0
    while loop.now < t_end and not loop.host.link_up:
        was = loop.host.state
        loop.step()
        if was != 'confirming' and loop.host.state == 'confirming':
            replay(loop, next(hellos))     # right after the genuine HELLO_ACK, before confirm
            replayed += 1
    assert replayed >= 1 and loop.host.link_up
    assert loop.now - (t_end - 20.0) < 3.0
    assert loop.firmware.command_timeout_s == 1.0     # the new host's own request


def test_a_replay_right_behind_the_genuine_hello_does_not_hide_its_answer():
    """Both HELLO_ACKs go out (one outbox entry each), so the host still completes at once."""
    hellos = iter(recorded_hellos(20, command_timeout_s=10.0))
    loop = running_session()
    loop.run_until(lambda: False, 10)       # the HELLO_ACK bucket refills: both get a token
    loop.host = HostLink(KEY, loop.radio, loop.host.budget, LinkConfig(max_packet=240), seed=6)
    feed = loop.firmware.feed

    def feed_then_replay(data, now):
        feed(data, now)
        if frame_type(data) == m.HELLO:
            feed(next(hellos), now)          # within the base's turnaround: both queued
    loop.firmware.feed = feed_then_replay
    t0 = loop.now
    assert loop.run_until(lambda: loop.host.link_up, 20)
    assert loop.now - t0 < 3.0 and loop.firmware.command_timeout_s == 1.0


def test_parameters_take_effect_only_when_the_session_is_confirmed():
    loop = LinkLoopback(KEY, command_timeout_s=2.0, max_speed_mps=0.3, seed=4)
    fw = loop.firmware
    before = (fw.command_timeout_s, fw.tcfg.max_speed_mps)
    while not loop.host.link_up and loop.now < 30:
        loop.step()
        if (fw.command_timeout_s, fw.tcfg.max_speed_mps) != before:
            assert fw.last_host_rx_s is not None, 'changed before a frame under the new key'
    assert (fw.command_timeout_s, fw.tcfg.max_speed_mps) == (2.0, 0.3)


def test_replayed_hello_after_a_reboot_gets_no_session_and_no_telemetry():
    """A freshly booted base answers one replayed HELLO but holds it pending, sends no ODOM."""
    (old_hello,) = recorded_hellos(command_timeout_s=10.0, max_speed_mps=0.5)
    loop = LinkLoopback(KEY)
    loop.host.poll = lambda now: []                 # the real host is off
    sent = base_transmissions(loop)
    replay(loop, old_hello)
    loop.run_until(lambda: False, 10)
    assert sent == [m.HELLO_ACK]
    assert not loop.firmware.endpoint.has_session
    assert loop.firmware.command_timeout_s == loop.firmware.cfg.command_timeout_s


# -- a whole recorded session replayed against a rebooted base ------------------------------

def counter_nonce():
    """Return a broken nonce source: a counter that restarts at every boot (never do this)."""
    count = iter(range(1, 1 << 32))
    return lambda n: next(count).to_bytes(n, 'big')


def record_session(nonce_factory):
    """Run a session that delivers a path; return the loopback and the host's packets."""
    loop = LinkLoopback(KEY, nonce_source=nonce_factory())
    recorded = []
    send = loop.channel.send

    def tap(side, packet, now):
        if side == 'host':
            recorded.append((now, bytes(packet)))
        return send(side, packet, now)
    loop.channel.send = tap
    assert loop.run_until(lambda: loop.host.link_up, 30)
    path = loop.host.send_path([(1.0, 0.0), (1.5, 0.0)], 0.3, loop.now)
    assert loop.run_until(lambda: path.state == m.PATH_DONE, 30)
    loop.channel.send = send
    return loop, recorded


def replay_against_rebooted_base(nonce_factory):
    """Reboot the base (same nonce source kind), silence the host, replay the recording."""
    loop, recorded = record_session(nonce_factory)
    loop.firmware = loop.new_firmware(nonce_factory())
    loop.host.poll = lambda now: []
    loop.run_until(lambda: False, 1.0)
    x0, y0, _ = loop.body.true_pose
    moved = [0.0]

    def track():
        x, y, _ = loop.body.true_pose
        moved[0] = max(moved[0], ((x - x0) ** 2 + (y - y0) ** 2) ** 0.5)
        return False
    offset = loop.now - recorded[0][0]
    for t, packet in recorded:
        loop.run_until(track, max(0.0, t + offset - loop.now))
        replay(loop, packet)
    loop.run_until(track, 10.0)
    return loop.firmware, moved[0]


def test_recorded_session_is_refused_by_a_rebooted_base_with_a_random_nonce():
    fw, moved = replay_against_rebooted_base(lambda: None)      # the default: os.urandom
    assert fw.path_state == m.PATH_NONE and moved < 0.01
    assert not fw.endpoint.has_session and fw.endpoint.stats.rejected['mac'] > 0


def test_recorded_session_is_refused_with_a_boot_counter_nonce():
    """The fallback for a base without a TRNG: a boot counter in non-volatile storage."""
    store = MemoryCounterStore()
    fw, moved = replay_against_rebooted_base(lambda: BootCounterNonce(KEY, store))
    assert store.value == 2
    assert fw.path_state == m.PATH_NONE and moved < 0.01 and not fw.endpoint.has_session


def test_a_nonce_that_repeats_after_reboot_makes_the_recording_replayable():
    """Why section 4 forbids it: the same session key again, and the old path is driven."""
    fw, moved = replay_against_rebooted_base(counter_nonce)
    assert fw.endpoint.has_session and fw.path_state == m.PATH_DONE and moved > 0.4


def test_a_nonce_source_that_repeats_within_a_boot_is_a_fault():
    loop = LinkLoopback(KEY, nonce_source=lambda n: bytes(n))
    assert loop.run_until(lambda: loop.host.link_up, 30)        # the first nonce is used
    loop.host = HostLink(KEY, loop.radio, loop.host.budget, LinkConfig(max_packet=240), seed=5)
    with pytest.raises(NonceReuseError):
        loop.run_until(lambda: False, 10)

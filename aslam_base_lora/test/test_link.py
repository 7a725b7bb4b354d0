"""HostLink against the real base firmware and robot body through the LoRa channel model.

Deterministic and thread-free: one loop steps the robot (10 ms), the channel, the firmware and
the host link in sim time, so protocol behaviour (retries, deadman, pacing, budget) is tested
exactly, and fast. The same code runs over a real pty in test_base_driver_node.py.
"""

import math

import pytest

from aslam_lora_protocol import messages as m
from aslam_sim.base_firmware.loopback import DT_S as DT
from aslam_sim.base_firmware.loopback import LinkLoopback

KEY = b'0123456789abcdef0123456789abcdef'


def make_loop(**kwargs):
    return LinkLoopback(KEY, **kwargs)


def zigzag(n=40):
    return [(0.2 * (i + 1), 0.75 + 0.2 * math.sin(i * 0.5)) for i in range(n)]


def deliver(bench, n=40, speed=0.4):
    assert bench.run_until(lambda: bench.host.link_up, 30)
    bench.run_until(lambda: False, 5)          # settle: a few telemetry frames, loss estimate
    path = bench.host.send_path(zigzag(n), speed, bench.now)
    assert bench.run_until(lambda: path.state != m.PATH_SENDING, 60)
    return path


@pytest.mark.parametrize('max_packet', [240, 58])
def test_path_followed_to_the_end(max_packet):
    b = make_loop(max_packet=max_packet)
    path = deliver(b)
    assert path.state == m.PATH_FOLLOWING
    assert len(path.chunks) == (1 if max_packet == 240 else 5)
    assert b.run_until(lambda: path.state == m.PATH_DONE, 60)
    x, y, _ = b.body.true_pose
    assert math.hypot(x - zigzag()[-1][0], y - zigzag()[-1][1]) < 0.15
    assert path.waypoint_index == 39


@pytest.mark.parametrize('max_packet', [240, 58])
def test_delivery_under_30_percent_loss_and_bit_errors(max_packet):
    times = {}
    for loss, ber in ((0.0, 0.0), (0.3, 1e-4)):
        samples = []
        for seed in range(40):
            b = make_loop(loss=loss, ber=ber, max_packet=max_packet, seed=seed)
            path = deliver(b)
            assert path.state == m.PATH_FOLLOWING, f'seed {seed}: {path.state}'
            assert set(path.acked) == set(range(len(path.chunks)))
            samples.append(path.delivered_s - path.started_s)
        times[loss] = sum(samples) / len(samples)
    # the target: mean delivery under 30 % loss within 3x the loss-free time (sim time)
    assert times[0.3] <= 3.0 * times[0.0], times


def test_lost_frames_rejected_frames_and_retries_are_counted():
    b = make_loop(loss=0.3, ber=3e-4, seed=4)
    deliver(b)
    b.run_until(lambda: False, 20)
    c = b.host.counters()
    assert c['lost'] > 0 and c['sent'] > 0 and c['received'] > 0
    corrupted = b.channel.stats['base'].corrupted
    assert corrupted > 0 and c['rejected'] >= 1
    assert b.host.loss_estimate > 0.1


def test_deadman_stops_the_robot_when_the_link_is_cut():
    b = make_loop()
    deliver(b)
    assert b.run_until(lambda: b.body.commanded_velocity[0] > 0.2, 10)
    b.channel.cut = True
    t_cut = b.now
    assert b.run_until(lambda: not any(b.body.target_velocity), 3)
    assert b.now - t_cut <= 1.0 + 0.06                 # command_timeout + one control tick
    assert b.firmware.deadman
    b.channel.cut = False                              # the link comes back: it resumes
    assert b.run_until(lambda: b.body.commanded_velocity[0] > 0.1, 5)


def test_long_outage_abandons_the_path():
    b = make_loop()
    path = deliver(b)
    b.firmware.cfg.link_lost_abort_s = 3.0
    b.channel.cut = True
    b.run_until(lambda: False, 5)
    b.channel.cut = False
    assert b.run_until(lambda: path.state == m.PATH_CANCELLED, 15)
    assert path.reason == m.REASON_LINK_LOST
    assert not any(b.body.target_velocity)


def test_cancel_and_stop_are_acknowledged():
    b = make_loop(loss=0.2, seed=2)
    path = deliver(b)
    b.run_until(lambda: False, 2)
    b.host.cancel_path(b.now)
    assert b.run_until(lambda: path.state == m.PATH_CANCELLED, 20)
    assert path.reason == m.REASON_CANCELLED
    assert b.run_until(lambda: not any(b.body.target_velocity), 1)
    assert b.run_until(lambda: not any(b.body.commanded_velocity), 2)     # braked
    b.host.set_velocity(0.2, 0.0, 0.0, b.now)
    assert b.run_until(lambda: b.body.commanded_velocity[0] > 0.1, 10)
    assert b.firmware.velocity is not None
    b.host.set_velocity(0.0, 0.0, 0.0, b.now)          # zero after motion -> acked STOP
    assert b.run_until(lambda: any(e[0] == 'command' and e[1] == m.STOP and e[3]
                                   for _, e in b.events), 20)
    assert not any(b.body.target_velocity)


def test_velocity_is_paced_by_the_budget_share():
    b = make_loop(band=('EU868', 'g1'))                     # 1 %: one VELOCITY every ~10 s
    assert b.run_until(lambda: b.host.link_up, 60)
    interval = b.host.velocity_interval_s
    assert interval == pytest.approx(0.0515 / (0.5 * 0.01), rel=0.01)
    sent = []
    t_end = b.now + 3 * interval
    while b.now < t_end:
        if round(b.now / DT) % 10 == 0:                 # a joystick at 10 Hz
            b.host.set_velocity(0.1, 0.0, 0.0, b.now)
        before = b.host.endpoint.tx_counter
        b.step()
        if b.host.endpoint.tx_counter > before:
            sent.append(b.now)
    assert b.host.velocity_throttled > 100
    velocity_frames = len(sent)
    assert velocity_frames <= 3 + 1 + 3 * interval / b.host.cfg.keepalive_period_s


def test_duty_cycle_never_exceeded_on_air():
    """Both radios, measured on the channel, over every window (window shortened to 20 s)."""
    b = make_loop(loss=0.3, max_packet=58, band=('EU868', 'g1'), window_s=20.0, seed=5)
    assert b.run_until(lambda: b.host.link_up, 60)
    path = b.host.send_path(zigzag(120), 0.4, b.now)
    b.run_until(lambda: path.state not in (m.PATH_SENDING, m.PATH_FOLLOWING), 120)
    for side in ('host', 'base'):
        log = list(b.channel._tx_log[side])
        assert log, side
        worst = max(sum(max(0.0, min(e, end) - max(s, end - 20.0)) for s, e in log)
                    for _, end in log)
        assert worst <= 0.01 * 20.0 + 1e-9, (side, worst)
    assert b.host.frames_deferred > 0                   # the budget did hold frames back


def test_base_reboot_is_recovered_with_a_new_session():
    b = make_loop()
    assert b.run_until(lambda: b.host.link_up, 30)
    b.firmware = b.new_firmware()
    assert b.run_until(lambda: any(e[0] == 'link_lost' for _, e in b.events), 20)
    assert b.run_until(lambda: b.host.link_up, 30)
    path = b.host.send_path(zigzag(5), 0.3, b.now)
    assert b.run_until(lambda: path.state == m.PATH_DONE, 60)


def test_host_clock_jumping_back_does_not_wedge_the_link():
    """A restarted simulation sends ROS time back to 0: the host link re-arms its timers."""
    b = make_loop()
    assert b.run_until(lambda: b.host.link_up, 30)
    b.run_until(lambda: False, 20)
    host_offset = 1000.0                        # the host clock runs ahead of the base...
    real_poll = b.host.poll
    b.host.poll = lambda now: real_poll(now + host_offset)
    b.run_until(lambda: False, 2)
    b.host.poll = real_poll                     # ...then jumps back
    path = b.host.send_path(zigzag(5), 0.3, b.now)
    assert b.run_until(lambda: path.state == m.PATH_DONE, 40)

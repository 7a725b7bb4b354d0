"""LoRa channel model: time-on-air delay, loss, bit errors, half duplex; UART packetizer."""

import pytest

from aslam_lora_protocol.airtime import RadioConfig, time_on_air
from aslam_lora_protocol.channel import LoraChannel, UartPacketizer
from aslam_lora_protocol.frames import SYNC

RADIO = RadioConfig()


def test_delivery_after_time_on_air_and_queueing():
    ch = LoraChannel(RADIO)
    pkt = bytes([SYNC, 9]) + bytes(9)
    end1 = ch.send('host', pkt, 1.0)
    end2 = ch.send('host', pkt, 1.0)                 # queued behind the first
    toa = time_on_air(len(pkt), RADIO)
    assert end1 == pytest.approx(1.0 + toa) and end2 == pytest.approx(1.0 + 2 * toa)
    assert ch.due(1.0 + toa - 1e-6) == []
    assert ch.due(end1) == [('base', pkt)]
    assert ch.on_air('host', end1 + 0.001) and not ch.on_air('host', end2 + 0.001)
    assert ch.due(end2) == [('base', pkt)]


def test_loss_rate_and_bit_errors_are_applied():
    ch = LoraChannel(RADIO, loss_rate=0.3, bit_error_rate=1e-3, seed=0)
    pkt = bytes(range(50))
    t = 0.0
    got = []
    for _ in range(2000):
        t = ch.send('host', pkt, t)
        got += ch.due(t)
    st = ch.stats['host']
    assert st.lost / st.sent == pytest.approx(0.3, abs=0.03)
    corrupted = sum(p != pkt for _, p in got)
    assert corrupted / len(got) == pytest.approx(1 - (1 - 1e-3) ** 400, abs=0.04)
    assert corrupted == st.corrupted


def test_half_duplex_collision():
    ch = LoraChannel(RADIO)
    a = ch.send('host', bytes(30), 0.0)
    ch.send('base', bytes(30), 0.01)                 # base talks while the host's is on air
    assert ch.due(a + 1.0) == []
    assert ch.stats['host'].collided == 1 and ch.stats['base'].collided == 1


def test_link_cut_drops_everything():
    ch = LoraChannel(RADIO)
    ch.cut = True
    ch.send('base', bytes(20), 0.0)
    assert ch.due(10.0) == [] and ch.stats['base'].lost == 1


def test_packetizer_frames_and_splits():
    uart = UartPacketizer(max_packet=20)
    frame = bytes([SYNC, 28]) + bytes(28)             # 30 bytes -> 20 + 10
    out = uart.feed(b'\x01\x02' + frame[:7])
    assert out == [b'\x01\x02']
    out = uart.feed(frame[7:])
    assert out == [frame[:20], frame[20:]]
    uart.feed(b'\x09\x09')
    assert uart.flush() == [b'\x09\x09']


def test_bad_options():
    with pytest.raises(ValueError):
        LoraChannel(RADIO, loss_rate=1.5)

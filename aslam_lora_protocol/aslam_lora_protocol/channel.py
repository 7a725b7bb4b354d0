"""LoRa channel model for simulation: two half-duplex radios, time-on-air, loss and bit errors.

Sans-IO: ``send(side, packet, now)`` puts a packet on air from 'host' or 'base'; ``due(now)``
returns the packets whose reception has completed. Clock is the caller's (sim time).
A packet is lost with probability ``loss_rate``, each bit flips with ``bit_error_rate``, and
with ``half_duplex`` a radio that transmits while a packet is on air towards it misses it.
``UartPacketizer`` splits the byte stream a UART delivers into air packets the way a
transparent module does (one frame per packet, frames longer than the module's packet split).
"""

from collections import deque
from dataclasses import dataclass
import heapq
import itertools

import numpy as np

from .airtime import time_on_air
from .frames import SYNC

SIDES = ('host', 'base')


@dataclass
class ChannelStats:
    sent: int = 0
    delivered: int = 0
    lost: int = 0
    corrupted: int = 0
    collided: int = 0
    airtime_s: float = 0.0


class LoraChannel:
    """Point-to-point LoRa link between a 'host' and a 'base' radio."""

    def __init__(self, radio, loss_rate=0.0, bit_error_rate=0.0, half_duplex=True,
                 latency_s=0.0, seed=None):
        if not 0.0 <= loss_rate <= 1.0:
            raise ValueError(f'loss_rate must be in [0, 1], got {loss_rate}')
        if not 0.0 <= bit_error_rate < 1.0:
            raise ValueError(f'bit_error_rate must be in [0, 1), got {bit_error_rate}')
        self.radio = radio
        self.loss_rate = float(loss_rate)
        self.bit_error_rate = float(bit_error_rate)
        self.half_duplex = bool(half_duplex)
        self.latency_s = float(latency_s)
        self.cut = False                        # True: nothing gets through (link cut)
        self._rng = np.random.default_rng(seed)
        self._busy_until = dict.fromkeys(SIDES, 0.0)
        self._tx_log = {s: deque() for s in SIDES}
        self._queue = []
        self._seq = itertools.count()
        self.stats = {s: ChannelStats() for s in SIDES}

    def busy_until(self, side):
        """Time the side's radio finishes its queued transmissions."""
        return self._busy_until[side]

    def on_air(self, side, now_s):
        """Whether side's radio is transmitting at now_s (what the other side's CAD sees)."""
        for start, end in reversed(self._tx_log[side]):
            if end <= now_s:
                return False
            if start <= now_s:
                return True
        return False

    def send(self, side, packet, now_s):
        """Transmit packet from side at now_s (queued behind its own transmission); return end."""
        start = max(now_s, self._busy_until[side])
        end = start + time_on_air(len(packet), self.radio)
        self._busy_until[side] = end
        self._tx_log[side].append((start, end))
        st = self.stats[side]
        st.sent += 1
        st.airtime_s += end - start
        if self.cut or self._rng.random() < self.loss_rate:
            st.lost += 1
            return end
        data = self._corrupt(bytes(packet), st)
        dest = SIDES[1 - SIDES.index(side)]
        heapq.heappush(self._queue, (end + self.latency_s, next(self._seq), dest, start, end,
                                     data, side))
        return end

    def _corrupt(self, data, st):
        if self.bit_error_rate <= 0.0 or not data:
            return data
        bits = self._rng.random(len(data) * 8) < self.bit_error_rate
        if not bits.any():
            return data
        st.corrupted += 1
        flips = np.packbits(bits)
        return bytes(np.frombuffer(data, dtype=np.uint8) ^ flips)

    def next_delivery_s(self):
        """Sim time of the next reception, or None."""
        return self._queue[0][0] if self._queue else None

    def due(self, now_s):
        """Return [(dest_side, bytes)] for every reception completed by now_s, in order."""
        out = []
        while self._queue and self._queue[0][0] <= now_s:
            _, _, dest, start, end, data, src = heapq.heappop(self._queue)
            if self.half_duplex and self._overlaps(dest, start, end):
                self.stats[src].collided += 1
                continue
            self.stats[src].delivered += 1
            out.append((dest, data))
        self._prune(now_s)
        return out

    def _overlaps(self, side, start, end):
        return any(s < end and e > start for s, e in self._tx_log[side])

    def _prune(self, now_s):
        horizon = now_s - 60.0
        for log in self._tx_log.values():
            while log and log[0][1] < horizon:
                log.popleft()


class UartPacketizer:
    """Turn UART bytes into air packets as a transparent LoRa module does.

    A frame (SYNC, LEN, ...) becomes one packet, split at ``max_packet`` bytes when longer;
    bytes outside frames go out as packets of their own once the next SYNC shows up or the
    caller flushes after an idle gap.
    """

    def __init__(self, max_packet=240):
        self.max_packet = int(max_packet)
        self._buf = bytearray()

    def feed(self, data):
        """Add UART bytes; return the complete packets."""
        self._buf += data
        out = []
        while self._buf:
            if self._buf[0] != SYNC:
                j = self._buf.find(SYNC)
                if j < 0:
                    break
                out += self._split(self._buf[:j])
                del self._buf[:j]
                continue
            if len(self._buf) < 2 or len(self._buf) < 2 + self._buf[1]:
                break
            n = 2 + self._buf[1]
            out += self._split(self._buf[:n])
            del self._buf[:n]
        return out

    def flush(self):
        """Send whatever is buffered (the module's inter-byte timeout expired)."""
        out = self._split(self._buf)
        self._buf = bytearray()
        return out

    def pending(self):
        return len(self._buf)

    def _split(self, data):
        data = bytes(data)
        return [data[i:i + self.max_packet] for i in range(0, len(data), self.max_packet)]

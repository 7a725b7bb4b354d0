"""LD-OEM 1000 emulator: a TCP server speaking USP, streaming profiles in simulated time.

A sim plug-in: `start(sim)` takes `sim.clock` (SimClock) and `sim.scan_from_robot(angles)`
(laser-frame ranges, inf = no return); `stop()` ends it. Standalone, pass `ranges_fn` (and
optionally `clock`; default: wall time) and call `start()`. One client is served at a time;
a new connection replaces the old one (a driver reconnecting after a half-open link must not
wait). Device state (mode, sectors) survives a disconnect, as on the real device.

Fault injection (constructor options, all off by default):
  drop_after_profiles=N   close the connection after every N profiles
  corrupt_prob=p          flip one random byte of an outgoing telegram with probability p
  garbage_prob=p          send 1-64 random bytes before a telegram with probability p
  split_max_bytes=k       write telegrams in random chunks of 1..k bytes (separate segments)
  delay_s=d               wall-clock delay before every outgoing telegram
  spinup_s=s              motor reports SPIN_TOO_LOW for s sim seconds after TRANS_ROTATE
  clock_start_ms=ms       device clock value at sim time 0 (to test the 16-bit wrap)
and at run time: drop_connection(), stall(duration_s), set_online(flag) (power off/on).
"""

import collections
import math
import random
import select
import socket
import threading
import time

from aslam_usp import services as svc
from aslam_usp.codec import StreamDecoder, encode_telegram

from .ld_oem.device import LdOemDevice

ACCEPT_POLL_S = 0.1
IDLE_POLL_S = 0.05
WAIT_SLICE_S = 0.2


class WallClock:
    """Wall time (times speed) with the SimClock interface, for standalone use."""

    def __init__(self, speed=1.0):
        if not speed > 0:
            raise ValueError(f'speed must be > 0, got {speed}')
        self.speed = float(speed)
        self._t0 = time.monotonic()

    def now(self):
        return (time.monotonic() - self._t0) * self.speed

    def wait_until(self, t_s, stop=None, timeout_s=None):
        """Block until now() >= t_s; False if stop was set or timeout_s (wall) passed first."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if stop is not None and stop.is_set():
                return False
            left = (t_s - self.now()) / self.speed
            if left <= 0:
                return True
            if deadline is not None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                left = min(left, remaining)
            if stop is not None:
                stop.wait(min(left, WAIT_SLICE_S))
            else:
                time.sleep(min(left, WAIT_SLICE_S))


class _Client:
    """One accepted connection and its stop flag."""

    def __init__(self, sock, address):
        self.sock = sock
        self.address = address
        self.stop = threading.Event()
        self.send_lock = threading.Lock()
        self.threads = []


class LdOemEmulator:
    """Emulated SICK LD-OEM 1000 on (host, port); port 0 picks a free one (see .port)."""

    def __init__(self, host='127.0.0.1', port=0, ranges_fn=None, clock=None, seed=0,
                 drop_after_profiles=0, corrupt_prob=0.0, garbage_prob=0.0, split_max_bytes=0,
                 delay_s=0.0, spinup_s=0.0, clock_start_ms=0, identity=None):
        for name, p in (('corrupt_prob', corrupt_prob), ('garbage_prob', garbage_prob)):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {p}')
        if delay_s < 0 or spinup_s < 0 or split_max_bytes < 0 or drop_after_profiles < 0:
            raise ValueError('delay_s, spinup_s, split_max_bytes, drop_after_profiles >= 0')
        self.host = host
        self.port = int(port)
        self._ranges_fn = ranges_fn
        self._clock = clock
        self._rng = random.Random(seed)
        self.drop_after_profiles = int(drop_after_profiles)
        self.corrupt_prob = float(corrupt_prob)
        self.garbage_prob = float(garbage_prob)
        self.split_max_bytes = int(split_max_bytes)
        self.delay_s = float(delay_s)
        self.device = LdOemDevice(spinup_s, clock_start_ms, identity)
        self.lock = threading.RLock()  # guards the device model
        self._stop = threading.Event()
        self._online = threading.Event()
        self._listener = None
        self._client = None
        self._accept_thread = None
        self._stall_until = 0.0
        self.connections = 0
        self.profiles_sent = 0
        self.profile_times = collections.deque(maxlen=100000)  # monotonic s after last byte
        self.requests = []  # (connection number, service word) of every decoded request

    # Plug-in interface.

    def start(self, sim=None):
        """Bind, listen and serve in background threads (sim: a Simulation, or None)."""
        if sim is not None:
            self._clock = sim.clock
            self._ranges_fn = sim.scan_from_robot
        if self._ranges_fn is None:
            raise ValueError('LdOemEmulator needs a sim or a ranges_fn')
        if self._clock is None:
            self._clock = WallClock()
        self._bind()
        self._online.set()
        self._accept_thread = threading.Thread(target=self._accept_loop, name='ld_oem_accept',
                                               daemon=True)
        self._accept_thread.start()
        return self

    def stop(self):
        """Close the client and the listener and join the threads."""
        self._stop.set()
        self._online.clear()
        self._drop_client(join=True)
        if self._accept_thread is not None:
            self._accept_thread.join(2.0)
        self._close_listener()

    # Run-time faults.

    def drop_connection(self):
        """Close the current client connection (the device side of a link loss)."""
        self._drop_client(join=False)

    def stall(self, duration_s):
        """Stay connected but send nothing for duration_s of wall time."""
        self._stall_until = time.monotonic() + duration_s

    def set_online(self, online):
        """Power the device off (refuse connections, drop the client) or back on."""
        if online and not self._online.is_set():
            with self.lock:
                self.device.power_cycle(self._clock.now())
            self._bind()
            self._online.set()
        elif not online and self._online.is_set():
            self._online.clear()
            self._drop_client(join=True)
            self._close_listener()

    @property
    def client_connected(self):
        client = self._client
        return client is not None and not client.stop.is_set()

    def services_received(self, connection=None):
        """Return the service words received (on one connection number, or all)."""
        return [s for c, s in list(self.requests) if connection is None or c == connection]

    # Server internals.

    def _bind(self):
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind((self.host, self.port))
        listener.listen(2)
        self.port = listener.getsockname()[1]
        self._listener = listener

    def _close_listener(self):
        listener, self._listener = self._listener, None
        if listener is not None:
            try:  # stop listening now, even while the accept thread still selects on it
                listener.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            listener.close()

    def _accept_loop(self):
        while not self._stop.is_set():
            listener = self._listener
            if listener is None or not self._online.is_set():
                self._stop.wait(ACCEPT_POLL_S)
                continue
            try:
                ready, _, _ = select.select([listener], [], [], ACCEPT_POLL_S)
                if not ready:
                    continue
                sock, address = listener.accept()
            except (OSError, ValueError):
                continue  # listener closed by set_online(False) or stop()
            self._drop_client(join=True)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client = _Client(sock, address)
            self.connections += 1
            number = self.connections
            for target, name in ((self._serve_requests, 'ld_oem_rx'),
                                 (self._stream_profiles, 'ld_oem_tx')):
                thread = threading.Thread(target=target, args=(client, number), name=name,
                                          daemon=True)
                client.threads.append(thread)
            self._client = client
            for thread in client.threads:
                thread.start()

    def _drop_client(self, join):
        client, self._client = self._client, None
        if client is None:
            return
        client.stop.set()
        try:
            client.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        if join:
            for thread in client.threads:
                # the accept loop may publish the client a moment before starting its threads
                if thread is not threading.current_thread() and thread.ident is not None:
                    thread.join(2.0)
        client.sock.close()

    def _serve_requests(self, client, number):
        decoder = StreamDecoder()
        while not client.stop.is_set():
            try:
                ready, _, _ = select.select([client.sock], [], [], IDLE_POLL_S)
                if not ready:
                    continue
                data = client.sock.recv(65536)
            except (OSError, ValueError):
                break
            if not data:
                break
            for payload in decoder.feed(data):
                self.requests.append((number, svc.service_of(payload)))
                with self.lock:
                    reply = self.device.handle(payload, self._clock.now())
                if reply is not None:
                    self._send(client, reply)
        client.stop.set()

    def _stream_profiles(self, client, number):
        device = self.device
        since_drop = 0
        while not client.stop.is_set():
            with self.lock:
                st = device.state
                active = st.streaming and st.mode == svc.SensorMode.MEASURE
                rev_start, period = st.next_rev_s, 1.0 / st.motor_hz
            if not active or not math.isfinite(rev_start):
                client.stop.wait(IDLE_POLL_S)
                continue
            if not self._clock.wait_until(rev_start + period, client.stop, WAIT_SLICE_S):
                continue
            with self.lock:
                st = device.state
                if not (st.streaming and st.mode == svc.SensorMode.MEASURE
                        and st.next_rev_s == rev_start):
                    continue
                complete = math.floor((self._clock.now() - rev_start) / period)
                if complete > 2:  # fell behind (stall, slow host): send only the latest
                    st.profile_count = (st.profile_count + complete - 1) & 0xFFFF
                    rev_start += (complete - 1) * period
                st.next_rev_s = rev_start + period
                payload = device.build_profile(rev_start, self._ranges_fn)
                # sent under the device lock, so no reply (CANCEL_PROFILE) can overtake it
                sent = self._send(client, payload)
            if sent:
                self.profile_times.append(time.monotonic())
                self.profiles_sent += 1
            since_drop += 1
            if self.drop_after_profiles and since_drop >= self.drop_after_profiles:
                self.drop_connection()
                return

    def _send(self, client, payload):
        """Write one telegram with the configured faults; return whether it went out."""
        if time.monotonic() < self._stall_until:
            return False
        frame = bytearray(encode_telegram(payload))
        rng = self._rng
        if self.corrupt_prob and rng.random() < self.corrupt_prob:
            frame[rng.randrange(len(frame))] ^= rng.randrange(1, 256)
        if self.garbage_prob and rng.random() < self.garbage_prob:
            frame[:0] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
        if self.delay_s:
            client.stop.wait(self.delay_s)
        with client.send_lock:
            try:
                if self.split_max_bytes:
                    pos = 0
                    while pos < len(frame):
                        size = rng.randint(1, self.split_max_bytes)
                        client.sock.sendall(frame[pos:pos + size])
                        pos += size
                        time.sleep(0.0005)
                else:
                    client.sock.sendall(frame)
            except OSError:
                client.stop.set()
                return False
        return True

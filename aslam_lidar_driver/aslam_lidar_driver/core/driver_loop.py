"""The driver's life cycle: connect, initialise, stream scans, reconnect with backoff.

Runs one LdOemSession at a time in a worker thread. After a link loss nothing stale is
delivered (the decoder and clock mapping are reset and the device is re-initialised from
scratch); retries wait reconnect_backoff_s, doubling up to reconnect_backoff_max_s, and the
backoff restarts once a session streams again. On stop the session cancels the stream and
parks the device in IDLE.
"""

import collections
import dataclasses
import threading
import time

from aslam_usp.codec import UspError

from .clock_mapping import DeviceClockMapping
from .scan import profile_to_scan
from .session import DeviceError, LdOemSession, LinkError, SessionStoppedError

RATE_WINDOW_S = 2.0
LOG_EVERY_REPEAT = 20  # a device that stays away is reported once, then every 20th retry


@dataclasses.dataclass
class DriverStatus:
    """A snapshot of the driver for diagnostics."""

    state: str = 'starting'
    identity: dict = dataclasses.field(default_factory=dict)
    sensor_mode: int | None = None
    motor_mode: int | None = None
    profile_rate_hz: float = 0.0
    scans: int = 0
    dropped_telegrams: int = 0
    bad_profiles: int = 0
    skipped_telegrams: int = 0
    missed_profiles: int = 0
    sessions: int = 0
    link_losses: int = 0
    reconfigurations: int = 0
    waiting_for_clock: int = 0
    last_error: str = ''
    link_down_s: float = 0.0     # how long no session has streamed (0 while streaming)


class DriverLoop:
    """Keep a profile stream alive and hand every scan to on_scan(fields, stamp_s).

    `now_s()` returns the host (ROS) time in seconds, or None while that clock is not valid
    yet (sim time before the first /clock); scans are then dropped and counted.
    `log(level, text)` receives 'info', 'warn' and 'error' messages.
    """

    def __init__(self, config, on_scan, now_s, log=None):
        self.config = config
        self._on_scan = on_scan
        self._now_s = now_s
        self._log_fn = log
        self._stop = threading.Event()
        self._thread = None
        self._lock = threading.Lock()
        self._status = DriverStatus()
        self._clock = DeviceClockMapping()
        self._receipts = collections.deque()
        self._closed_counts = [0, 0, 0, 0]  # dropped, bad, skipped, missed of past sessions
        self._session = None
        self._repeats = 0
        self._down_since = time.monotonic()

    def start(self):
        """Run the loop in a daemon thread."""
        self._thread = threading.Thread(target=self.run, name='ld_oem_driver', daemon=True)
        self._thread.start()

    def stop(self, timeout_s=5.0):
        """Ask the loop to park the device and finish; wait up to timeout_s."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def status(self):
        """Return a copy of the current DriverStatus."""
        with self._lock:
            status = dataclasses.replace(self._status, identity=dict(self._status.identity))
            session = self._session
        if session is not None:
            status.sensor_mode, status.motor_mode = session.sensor_mode, session.motor_mode
            counts = self._session_counts(session)
        else:
            counts = (0, 0, 0, 0)
        total = [a + b for a, b in zip(self._closed_counts, counts)]
        status.dropped_telegrams = total[0] + total[1]
        status.bad_profiles, status.skipped_telegrams, status.missed_profiles = total[1:]
        status.profile_rate_hz = self._rate()
        down_since = self._down_since
        status.link_down_s = 0.0 if down_since is None else time.monotonic() - down_since
        return status

    def run(self):
        """Blocking loop; returns after stop()."""
        backoff = self.config.reconnect_backoff_s
        while not self._stop.is_set():
            try:
                streamed = self._run_session()
            except Exception as exc:  # noqa: BLE001 - the worker thread must never die
                self._log('error', f'driver loop: {type(exc).__name__}: {exc}')
                streamed = False
            if self._stop.is_set():
                break
            if streamed:
                backoff = self.config.reconnect_backoff_s
            self._set(state='backoff')
            self._stop.wait(backoff)
            backoff = min(2.0 * backoff, self.config.reconnect_backoff_max_s)
        self._set(state='stopped')

    def _run_session(self):
        """Run one connection to its end; return whether it delivered at least one scan."""
        cfg = self.config
        session = LdOemSession(cfg, self._stop)
        streamed = initialized = False
        with self._lock:
            self._session = session
        self._set(state='connecting')
        try:
            session.connect()
            info = session.initialize()
            initialized = True
            self._clock.reset()
            self._receipts.clear()
            with self._lock:
                self._status.identity = info.identity
                self._status.sessions += 1
                self._status.reconfigurations += int(info.reconfigured)
                self._status.state = 'streaming'
                self._status.last_error = ''
                self._down_since = None
            self._log('info', f'streaming from {cfg.host}:{cfg.port} '
                      f'({info.identity.get("sensor_name", "?")}, '
                      f'{"reconfigured" if info.reconfigured else "configuration unchanged"})')
            while not self._stop.is_set():
                profile = session.read_profile()
                streamed |= self._deliver(session, profile)
        except SessionStoppedError:
            pass
        except (LinkError, DeviceError, UspError, OSError) as exc:
            self._lost(f'{type(exc).__name__}: {exc}', initialized)
        except Exception as exc:  # noqa: BLE001 - the worker must survive any bad input
            self._lost(f'unexpected {type(exc).__name__}: {exc}', initialized)
        finally:
            session.close(graceful=self._stop.is_set())
            with self._lock:
                if self._down_since is None:
                    self._down_since = time.monotonic()
                self._session = None
                counts = self._session_counts(session)
                self._closed_counts = [a + b for a, b in zip(self._closed_counts, counts)]
        return streamed

    def _deliver(self, session, profile):
        cfg = self.config
        try:
            fields = profile_to_scan(profile, cfg.step_ticks, cfg.motor_hz, cfg.range_max_m,
                                     cfg.echo, cfg.inverted, cfg.range_min_m)
        except UspError:
            session.bad_profiles += 1
            return False
        now = self._now_s()
        self._note_receipt()
        if now is None:
            with self._lock:
                self._status.waiting_for_clock += 1
            return False
        stamp = self._clock.stamp(fields.ref_clock_ms, fields.first_ray_rel_s,
                                  fields.last_point_rel_s, now)
        self._on_scan(fields, stamp)
        with self._lock:
            self._status.scans += 1
        return True

    def _lost(self, text, initialized):
        """Record why a session ended; a session that had started streaming is a link loss."""
        with self._lock:
            repeated = text == self._status.last_error
            self._status.last_error = text
            if initialized:
                self._status.link_losses += 1
        self._repeats = self._repeats + 1 if repeated else 0
        if self._repeats % LOG_EVERY_REPEAT == 0:
            suffix = f' (x{self._repeats + 1})' if self._repeats else ''
            self._log('warn' if initialized else 'error', text + suffix)

    def _log(self, level, text):
        if self._log_fn is None:
            return
        try:
            self._log_fn(level, text)
        except Exception:  # noqa: BLE001, S110 - logging must not stop the stream
            pass

    def _note_receipt(self):
        now = time.monotonic()
        self._receipts.append(now)
        while self._receipts and now - self._receipts[0] > RATE_WINDOW_S:
            self._receipts.popleft()

    def _rate(self):
        receipts = list(self._receipts)
        if len(receipts) < 2 or time.monotonic() - receipts[-1] > RATE_WINDOW_S:
            return 0.0
        return (len(receipts) - 1) / max(receipts[-1] - receipts[0], 1e-9)

    def _set(self, **changes):
        with self._lock:
            for key, value in changes.items():
                setattr(self._status, key, value)

    @staticmethod
    def _session_counts(session):
        return (session.decoder.dropped_telegrams, session.bad_profiles,
                session.skipped_telegrams, session.missed_profiles)

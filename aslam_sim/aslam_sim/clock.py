"""Simulated time shared by the physics loop and the device emulator plug-ins (thread-safe).

Only Simulation advances the clock; plug-ins pace themselves with ``wait_until`` / ``sleep``,
which block on a condition variable (never on a busy loop) and always honour a stop event.
"""

import threading
import time

# the longest single wall-clock wait, so a stop event or a clock that stopped advancing is
# noticed promptly even when nobody notifies the condition variable
_MAX_WAIT_S = 0.1


class SimClock:
    """Sim seconds since the start (or start_time_s); ``speed`` = sim seconds per wall second."""

    def __init__(self, speed=1.0, start_time_s=0.0):
        if not speed > 0:
            raise ValueError(f'speed must be > 0, got {speed}')
        if start_time_s < 0:
            raise ValueError(f'start_time_s must be >= 0, got {start_time_s}')
        self._cond = threading.Condition()
        self._now = float(start_time_s)
        self._speed = float(speed)

    @property
    def speed(self):
        return self._speed

    @speed.setter
    def speed(self, value):
        if not value > 0:
            raise ValueError(f'speed must be > 0, got {value}')
        with self._cond:
            self._speed = float(value)
            self._cond.notify_all()

    def now(self):
        """Return the current sim time in seconds."""
        with self._cond:
            return self._now

    def advance(self, dt_s):
        """Move sim time forward by dt_s (>= 0) and wake everyone waiting on it."""
        if dt_s < 0:
            raise ValueError(f'cannot advance by a negative dt ({dt_s})')
        with self._cond:
            self._now += dt_s
            self._cond.notify_all()
            return self._now

    def wait_until(self, t_s, stop=None, timeout_s=None):
        """Block until sim time >= t_s; return False if stop was set or timeout_s (wall) passed."""
        deadline = None
        if timeout_s is not None:
            deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._now < t_s:
                if stop is not None and stop.is_set():
                    return False
                wait = _MAX_WAIT_S
                if deadline is not None:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        return False
                    wait = min(wait, left)
                self._cond.wait(wait)
            return not (stop is not None and stop.is_set())

    def sleep(self, dt_s, stop=None, timeout_s=None):
        """Block for dt_s of sim time; False if stopped (or timed out) first."""
        return self.wait_until(self.now() + dt_s, stop, timeout_s)

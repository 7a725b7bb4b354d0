"""A signal that lands inside rclpy's C++ still ends the demo as INTERRUPTED (not exit 1).

CI saw SIGTERM arrive while rclpy converted a message: pybind11 replaced the handler's
Interrupted with "TypeError: Unable to convert call argument '0' to Python object", with no
cause to unwrap, and the demo died with a traceback instead of writing its report. The
stand-in executor below does what pybind11 does to anything raised inside it.
"""

import os
import signal
import time

import pytest

from aslam_bringup import demo as demo_mod
from aslam_bringup.demo import Demo, Interrupted


class _PybindLikeExecutor:
    """spin_once receives a real signal mid-call; whatever it raises becomes a TypeError."""

    def __init__(self, exc=None):
        self.exc = exc

    def spin_once(self, timeout_sec):
        try:
            if self.exc is not None:
                raise self.exc
            os.kill(os.getpid(), signal.SIGTERM)
            end = time.monotonic() + timeout_sec
            while time.monotonic() < end:      # Python runs here: the handler fires
                pass
        except BaseException:                  # noqa: BLE001 - as pybind11 does
            raise TypeError("Unable to convert call argument '0' to Python object") from None


@pytest.fixture
def demo_handlers():
    old = {s: signal.signal(s, demo_mod._raise_interrupted)
           for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, h in old.items():
        signal.signal(s, h)


def _demo(executor):
    demo = Demo.__new__(Demo)                  # only the executor is needed here
    demo.executor = executor
    return demo


def test_a_signal_inside_the_executor_ends_the_run_as_interrupted(demo_handlers):
    with pytest.raises(Interrupted) as info:
        _demo(_PybindLikeExecutor()).spin_once(0.1)
    assert info.value.signum == signal.SIGTERM
    assert demo_mod._LATCH.pending is None and not demo_mod._LATCH.in_ros


def test_outside_the_executor_the_signal_raises_at_once(demo_handlers):
    with pytest.raises(Interrupted):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)


def test_other_errors_pass_through(demo_handlers):
    with pytest.raises(TypeError):
        _demo(_PybindLikeExecutor(ValueError('boom'))).spin_once(0.1)

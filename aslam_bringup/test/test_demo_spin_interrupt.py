"""A signal that lands inside rclpy's C++ still ends the demo as INTERRUPTED (not exit 1).

CI saw SIGTERM arrive while rclpy converted an action feedback message: pybind11 turned the
handler's Interrupted into "TypeError: Unable to convert function return value", raised from
it, and the demo died with a traceback instead of writing its report.
"""

import signal

import pytest

from aslam_bringup.demo import Demo, Interrupted


class _Executor:
    def __init__(self, exc):
        self.exc = exc

    def spin_once(self, timeout_sec):
        raise self.exc


def _demo(exc):
    demo = Demo.__new__(Demo)                  # only the executor is needed here
    demo.executor = _Executor(exc)
    return demo


def _wrapped_interrupt():
    try:
        try:
            raise Interrupted(signal.SIGTERM)
        except Interrupted as inner:
            raise TypeError('Unable to convert function return value') from inner
    except TypeError as exc:
        return exc


def test_interrupt_wrapped_by_pybind_is_unwrapped():
    with pytest.raises(Interrupted) as info:
        _demo(_wrapped_interrupt()).spin_once(0.1)
    assert info.value.signum == signal.SIGTERM


def test_other_errors_pass_through():
    with pytest.raises(ValueError, match='boom'):
        _demo(ValueError('boom')).spin_once(0.1)
    with pytest.raises(Interrupted):
        _demo(Interrupted(signal.SIGINT)).spin_once(0.1)

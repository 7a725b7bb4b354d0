"""A serial port that does not exist: /diagnostics ERROR naming it, retries, optional deadline."""

import os
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from aslam_testing import wait_for


class _Seen(list):
    """DiagnosticStatus entries received, plus spin(period)."""


@pytest.fixture
def diagnostics(rclpy_context):
    node = rclpy.create_node('test_diagnostics', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    seen = _Seen()
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: seen.extend(m.status),
                             10)
    seen.spin = lambda period: executor.spin_once(timeout_sec=period)
    yield seen
    executor.shutdown()
    node.destroy_node()


def test_missing_serial_port_is_an_error_naming_it_until_it_appears(launch, diagnostics,
                                                                   key_file, tmp_path):
    port = tmp_path / 'ttyLORA'
    t0 = time.monotonic()
    driver = launch('aslam_base_lora', 'base_driver', {
        'port': str(port), 'key_file': str(key_file), 'status_period': 0.2})

    def says(text):
        return lambda: diagnostics and diagnostics[-1].level == DiagnosticStatus.ERROR \
            and text in diagnostics[-1].message
    assert wait_for(says(f'cannot open serial port {port}'), 15.0, spin=diagnostics.spin), (
        [d.message for d in diagnostics[-3:]], driver.output())
    assert time.monotonic() - t0 < 15.0
    assert driver.proc.poll() is None             # keeps retrying by default
    master, slave = os.openpty()                  # the module is plugged in
    try:
        port.symlink_to(os.ttyname(slave))
        # opened: the port error is gone, the link is down until the base answers
        assert wait_for(says('no telemetry from the base'), 20.0, spin=diagnostics.spin), (
            diagnostics[-1].message, driver.output())
        assert f'opened {port}' in driver.output()
        assert driver.stop() == 0
    finally:
        os.close(master)
        os.close(slave)


def test_connect_deadline_ends_the_driver_with_code_1(launch, key_file, tmp_path):
    port = tmp_path / 'ttyNONE'
    driver = launch('aslam_base_lora', 'base_driver', {
        'port': str(port), 'key_file': str(key_file), 'status_period': 0.2,
        'connect_deadline_s': 1.5})
    assert driver.proc.wait(20.0) == 1, driver.output()
    assert 'connect_deadline_s' in driver.output() and str(port) in driver.output()

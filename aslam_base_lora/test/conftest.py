"""Fixtures for aslam_base_lora tests: link keys, and a real Simulation + base emulator on a pty.

``sim_base`` runs the real aslam_sim Simulation (physics thread, paced by ``speed``) with the
real BaseFirmwareEmulator on a real pty in the test process, and publishes /clock from the
sim clock on the test's DDS domain, so an installed base_driver started with use_sim_time
talks to it exactly as it would to the sim node.
"""

import os
import threading
import time

import pytest


@pytest.fixture
def key_file(tmp_path):
    """Path of a fresh 32-byte link key."""
    path = tmp_path / 'lora.key'
    path.write_bytes(os.urandom(32))
    path.chmod(0o600)
    return path


class SimBase:
    """Simulation + BaseFirmwareEmulator + /clock publisher, all in this process."""

    def __init__(self, ctx, link_path, key, speed=5.0, world='paper_corridor', clock_delay_s=0.0,
                 **emu_options):
        import rclpy
        from rclpy.qos import QoSProfile
        from rosgraph_msgs.msg import Clock

        from aslam_sim.base_emulator import BaseFirmwareEmulator
        from aslam_sim.clock import SimClock
        from aslam_sim.simulation import Simulation
        from aslam_sim.world import World

        self.sim = Simulation(World.builtin(world), clock=SimClock(speed=speed))
        self.emulator = BaseFirmwareEmulator(link_path, key, **emu_options)
        self.sim.add_plugin(self.emulator)
        self.link_path = str(link_path)
        self._stop = threading.Event()
        self._node = rclpy.create_node('test_sim_clock', context=ctx)
        self._clock_pub = self._node.create_publisher(Clock, '/clock', QoSProfile(depth=10))
        self._clock_msg = Clock
        self._clock_delay_s = clock_delay_s
        self.clock_started = None        # monotonic time of the first /clock message
        self._threads = [threading.Thread(target=self.sim.run, args=(self._stop,), daemon=True),
                         threading.Thread(target=self._publish_clock, daemon=True)]
        for t in self._threads:
            t.start()

    def _publish_clock(self):
        if self._stop.wait(self._clock_delay_s):
            return
        self.clock_started = time.monotonic()
        while not self._stop.is_set():
            t = self.sim.clock.now()
            msg = self._clock_msg()
            msg.clock.sec = int(t)
            msg.clock.nanosec = int((t - int(t)) * 1e9)
            self._clock_pub.publish(msg)
            time.sleep(0.01)

    def now(self):
        return self.sim.clock.now()

    def close(self):
        self._stop.set()
        for t in self._threads:
            t.join(5.0)
        self.sim.close()
        self._node.destroy_node()


@pytest.fixture
def sim_base(rclpy_context, tmp_path):
    """Make SimBase objects: ``sim_base(key, speed=5, clock_delay_s=0, **emulator_options)``.

    clock_delay_s holds /clock back that long (wall) while the sim runs. Closed at teardown.
    """
    made = []

    def _make(key, **kwargs):
        sb = SimBase(rclpy_context, tmp_path / 'base_tty', key, **kwargs)
        made.append(sb)
        return sb

    yield _make
    for sb in made:
        sb.close()

"""Tests for aslam_sim.clock and aslam_sim.simulation: pacing, waiting, plug-ins."""

import threading
import time

import numpy as np
import pytest

from aslam_sim.clock import SimClock
from aslam_sim.raycast import Scanner
from aslam_sim.robot import RobotBody, SlipModel
from aslam_sim.simulation import Simulation
from aslam_sim.world import World


def test_clock_advances_and_rejects_bad_values():
    clock = SimClock(speed=2.0, start_time_s=5.0)
    assert clock.now() == 5.0
    assert clock.advance(0.25) == 5.25
    with pytest.raises(ValueError):
        clock.advance(-1.0)
    with pytest.raises(ValueError):
        SimClock(speed=0.0)
    with pytest.raises(ValueError):
        clock.speed = -1.0


def test_wait_until_wakes_when_time_arrives():
    clock = SimClock()
    woke = []

    def waiter():
        woke.append(clock.wait_until(1.0))

    thread = threading.Thread(target=waiter)
    thread.start()
    time.sleep(0.05)
    assert not woke
    for _ in range(100):
        clock.advance(0.01)
    thread.join(2.0)
    assert woke == [True]


def test_wait_until_returns_false_on_stop_and_timeout():
    clock = SimClock()
    stop = threading.Event()
    threading.Timer(0.1, stop.set).start()
    t0 = time.monotonic()
    assert clock.wait_until(10.0, stop) is False
    assert time.monotonic() - t0 < 2.0
    t0 = time.monotonic()
    assert clock.sleep(10.0, timeout_s=0.1) is False
    assert 0.09 < time.monotonic() - t0 < 2.0


def make_sim(speed, world='small_rooms'):
    w = World.builtin(world)
    robot = RobotBody(w, slip=SlipModel(0.0, 0.0))
    return Simulation(w, robot, Scanner(w, n_beams=90), SimClock(speed))


@pytest.mark.parametrize('speed', [1.0, 8.0])
def test_run_paces_sim_time_by_speed(speed):
    sim = make_sim(speed)
    stop = threading.Event()
    wall = 0.6
    threading.Timer(wall, stop.set).start()
    t0 = time.monotonic()
    sim.run(stop)
    elapsed = time.monotonic() - t0
    # sim time = speed x wall time (loose bounds: the machine is shared)
    assert sim.clock.now() == pytest.approx(speed * elapsed, rel=0.25)
    assert sim.steps == pytest.approx(sim.clock.now() / sim.dt_s, abs=1)


def test_run_until_and_robot_moves():
    sim = make_sim(50.0)
    sim.set_body_velocity(0.3, 0.0, 0.0)
    sim.run(threading.Event(), until_s=2.0)
    assert sim.clock.now() == pytest.approx(2.0)
    x0 = sim.world.start_pose[0]
    assert sim.true_pose[0] > x0 + 0.3
    state = sim.state()
    assert state['time_s'] == pytest.approx(2.0) and state['collisions'] == 0


def test_scan_from_robot_uses_true_pose_and_laser_mount():
    sim = make_sim(1.0)
    x, y, _ = sim.true_pose                       # (0.6, 0.6) in small_rooms
    r = sim.scan_from_robot(np.array([np.pi]))     # behind: wall x = 0 is 0.6 m away
    assert r[0] == pytest.approx(x, abs=1e-9)
    sim.laser_mount = (0.1, 0.0, np.pi / 2)        # laser 0.1 m ahead, looking left
    r = sim.scan_from_robot(np.array([np.pi]))     # laser's back → world -y: wall y = 0
    assert r[0] == pytest.approx(y, abs=1e-9)
    assert sim.laser_pose()[:2] == pytest.approx((x + 0.1, y))


class Recorder:
    """A plug-in that paces itself in sim time, as the device emulators do."""

    def __init__(self, period_s):
        self.period_s = period_s
        self.stamps = []
        self.stopped = False

    def start(self, sim):
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, args=(sim,))
        self._thread.start()

    def _loop(self, sim):
        t = sim.clock.now()
        while sim.clock.wait_until(t + self.period_s, self._stop):
            t += self.period_s
            self.stamps.append((t, sim.clock.now()))

    def stop(self):
        self._stop.set()
        self._thread.join(2.0)
        self.stopped = True


def test_plugins_pace_in_sim_time_and_stop_on_close():
    sim = make_sim(20.0)
    rec = sim.add_plugin(Recorder(0.1))
    sim.run(threading.Event(), until_s=2.0)
    sim.close()
    assert rec.stopped
    assert 18 <= len(rec.stamps) <= 20
    # never woken early; how late depends on thread scheduling on a loaded machine
    assert all(now >= target - 1e-9 for target, now in rec.stamps)
    assert sim.close() == []                 # idempotent
    with pytest.raises(RuntimeError):
        sim.add_plugin(Recorder(0.1))


def test_close_survives_a_broken_plugin():
    class Broken:
        def start(self, sim):
            pass

        def stop(self):
            raise OSError('boom')

    sim = make_sim(1.0)
    good = sim.add_plugin(Recorder(0.1))
    sim.add_plugin(Broken())
    errors = sim.close()
    assert good.stopped and len(errors) == 1

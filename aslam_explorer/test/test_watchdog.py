"""Every input's age is watched: a silent one stops the base, is named, and the loop resumes.

Issue 22, fault 1: SLAM frozen (SIGSTOP) mid-exploration; the node kept combining each /odom
with the last map→odom, so the pose looked fresh and the explorer drove on a frozen map.
"""

import math

import pytest

from aslam_explorer.core.explorer import Explorer
from aslam_explorer.core.types import ExplorerConfig, State
from aslam_explorer.harness import Harness

INPUTS = [('scan', 'LiDAR (/scan)', 'scan_silence_s'),
          ('odom', 'odometry (/odom)', 'odom_silence_s'),
          ('pose', 'SLAM pose (/slam/pose or /tf map→odom)', 'pose_silence_s'),
          ('map', 'map (/map)', 'map_silence_s'),
          ('map_to_odom', 'SLAM correction (/tf map→odom)', 'map_to_odom_silence_s'),
          ('base', 'base status (/base/status)', 'base_silence_s')]


def test_every_watch_is_on_by_default():
    c = ExplorerConfig()
    assert all(getattr(c, field) > 0 for _, _, field in INPUTS)
    assert c.map_silence_travel_m > 0 and c.silence_limit_s > 0


def test_frozen_slam_stops_the_robot_and_no_goal_goes_out_until_it_is_back():
    # the node's view of a SIGSTOPped SLAM: /map and /tf map→odom stop; /odom still comes and
    # the node still makes a pose of it with the last map→odom (so 'pose' stays fresh)
    h = Harness(goals=[(30.0, 0.0), (30.0, 3.0)], speed_mps=0.25, arrival_timeout_max_s=500.0)
    limit_s = h.ex.config.map_to_odom_silence_s
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING and h.robot[0] > 2.0)
    frozen_at, x_at_freeze = h.t, h.robot[0]
    dispatched, follows = len(h.dispatched), len(h.follows)
    h.sensors['map'] = h.sensors['map_to_odom'] = False
    h.run(until=lambda h: h.ex.state == State.PAUSED)
    assert h.t - frozen_at <= limit_s + 2 * h.dt
    assert h.follow is None and h.cancels >= 1                 # the base was told to stop
    assert 'SLAM correction (/tf map→odom) silent for' in h.ex.message
    h.run(until=lambda h: h.t > frozen_at + 25.0)              # SIGSTOP 25 s
    assert h.ex.state == State.PAUSED
    assert h.robot[0] - x_at_freeze <= 0.25 * (limit_s + 0.2)  # ~1 m, not 8 m
    assert len(h.dispatched) == dispatched and len(h.follows) == follows
    h.sensors['map'] = h.sensors['map_to_odom'] = True         # SIGCONT
    assert h.run().state == State.DONE
    assert h.ex.progress.goals_failed == 0


@pytest.mark.parametrize('sensor, name, field', INPUTS)
def test_each_silent_input_pauses_names_itself_with_its_age_and_resumes(sensor, name, field):
    h = Harness(goals=[(30.0, 0.0)], arrival_timeout_max_s=500.0)
    limit_s = getattr(h.ex.config, field)
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING and h.robot[0] > 1.0)
    h.sensors[sensor] = False
    silent_at = h.t
    h.run(until=lambda h: h.ex.state == State.PAUSED)
    waited_s = h.t - silent_at
    assert limit_s - h.dt <= waited_s <= limit_s + 2 * h.dt, waited_s
    assert h.follow is None and h.cancels == 1
    h.run(until=lambda h: h.t > silent_at + limit_s + 5.0)
    assert h.ex.state == State.PAUSED
    assert f'{name} silent for {h.t - silent_at:.1f} s' in h.ex.message   # the age, kept fresh
    h.sensors[sensor] = True
    h.run(until=lambda h: h.ex.state != State.PAUSED)
    assert 'resuming' in h.ex.message
    assert h.run().state == State.DONE


@pytest.mark.parametrize('sensor, name, field', INPUTS)
def test_each_input_silent_past_the_limit_fails_naming_it(sensor, name, field):
    h = Harness(goals=[(40.0, 0.0)], silence_limit_s=15.0, arrival_timeout_max_s=500.0)
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING and h.robot[0] > 1.0)
    h.sensors[sensor] = False
    result = h.run()
    assert result.state == State.FAILED
    assert name in result.message and 'gave up after 15 s paused' in result.message


def test_optional_inputs_never_fed_are_not_waited_for():
    # a caller that feeds neither map→odom nor base status (a lockstep runner) is not paused
    h = Harness(goals=[(3.0, 0.0)])
    h.sensors['map_to_odom'] = h.sensors['base'] = False
    h.start()
    result = h.run()
    assert result.state == State.DONE
    assert not any('silent' in m for m in [h.ex.message, result.message])


def test_optional_input_seen_once_then_silent_pauses():
    ex = Explorer(ExplorerConfig())
    t = 0.0
    ex.start(t)
    for name in ('scan', 'map', 'map_to_odom'):
        getattr(ex, f'on_{name}')(t)
    ex.on_odom(t, (0.0, 0.0))
    ex.on_pose(t, (0.0, 0.0))
    ex.tick(t)
    assert ex.state == State.SELECTING
    t = ex.config.map_to_odom_silence_s + 0.5
    ex.on_scan(t)
    ex.on_odom(t, (0.0, 0.0))
    ex.on_pose(t, (0.0, 0.0))
    ex.tick(t)
    assert ex.state == State.PAUSED and 'map→odom' in ex.message
    assert math.isinf(ex.watchdog.age('base', t))


def test_map_silence_counts_only_after_travel():
    h = Harness(goals=[(30.0, 0.0)], arrival_timeout_max_s=500.0, speed_mps=0.1,
                map_silence_s=5.0, map_silence_travel_m=1.0)
    h.start()
    h.run(until=lambda h: h.ex.state == State.MOVING)
    h.sensors['map'] = False
    silent_at = h.t
    h.run(until=lambda h: h.ex.state == State.PAUSED)
    assert h.t - silent_at == pytest.approx(1.0 / 0.1, abs=0.3)   # 1 m at 0.1 m/s, > 5 s

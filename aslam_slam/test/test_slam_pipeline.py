"""The Slam pipeline object: keyframes every 0.5 m and at rest, map→odom, LoRa-rate odometry."""

import math

import numpy as np
import pytest

from aslam_common import se2
from aslam_common.params import ParameterError
from aslam_slam.config import slam_config
from aslam_slam.core.rest import RestConfig, RestDetector
from aslam_slam.core.slam import Slam, SlamConfig
from aslam_testing.slam_walls import room_scan


def _drive(slam, start=(-3.0, 0.0, 0.0), speed=0.4, seconds=8.0, odom_hz=2.0, odom=True,
           odom_scale=1.0):
    """Drive along +x at speed; odometry (scaled by odom_scale) at odom_hz with twist."""
    results = []
    next_odom = 0.0
    for k in range(int(seconds * 10) + 1):
        t = 0.1 * k
        while odom and next_odom <= t + 1e-9:
            slam.add_odometry(next_odom, (odom_scale * speed * next_odom, 0.0, 0.0),
                              (odom_scale * speed, 0.0, 0.0))
            next_odom += 1.0 / odom_hz
        pose = (start[0] + speed * t, start[1], start[2])
        ranges, angles = room_scan(pose)
        results.append((pose, slam.process_scan(t + 0.05, ranges, angles)))
    return results


def test_keyframes_follow_the_map_update_distance_and_map_to_odom_is_consistent():
    slam = Slam(SlamConfig(initial_pose=(-3.0, 0.0, 0.0)))
    results = _drive(slam, odom_scale=1.05)           # odometry 5 % long
    travelled = 0.4 * 8.0
    assert slam.keyframes == pytest.approx(travelled / 0.5 + 1, abs=1)
    assert sum(r.keyframe for _, r in results) == slam.keyframes
    truth, last = results[-1]
    assert math.hypot(last.pose[0] - truth[0], last.pose[1] - truth[1]) < 0.03
    # map→odom is placed by the newest scan the odometry samples bracket (not extrapolated)
    settled = [r for _, r in results if r.stamp_s <= slam.odometry.latest_stamp][-1]
    odom_then = slam.odometry.pose_at(settled.stamp_s)
    assert se2.compose(last.map_to_odom, odom_then) == pytest.approx(settled.pose, abs=1e-6)
    assert all(r.used_odometry for _, r in results[1:])
    grid = slam.grid()
    values = grid.to_ros_values()
    ix, iy = grid.world_to_cell(0.0, 0.0)
    assert values[int(iy), int(ix)] == 0               # the floor driven over is free
    assert (values == 100).sum() > 100


def test_odometry_not_used_as_prior_still_places_the_odom_frame():
    slam = Slam(SlamConfig(initial_pose=(-3.0, 0.0, 0.0), use_odometry=False,
                           coarse_search='never'))
    results = _drive(slam, seconds=3.0)
    _, last = results[-1]
    assert not any(r.used_odometry for _, r in results)
    settled = [r for _, r in results if r.stamp_s <= slam.odometry.latest_stamp][-1]
    odom_then = slam.odometry.pose_at(settled.stamp_s)
    assert se2.compose(last.map_to_odom, odom_then) == pytest.approx(settled.pose, abs=1e-6)


def test_without_any_odometry_the_registration_frame_is_the_odom_frame():
    slam = Slam(SlamConfig(initial_pose=(-3.0, 0.0, 0.0)))
    results = _drive(slam, seconds=3.0, odom=False)
    truth, last = results[-1]
    assert last.map_to_odom == (0.0, 0.0, 0.0)
    assert math.hypot(last.pose[0] - truth[0], last.pose[1] - truth[1]) < 0.05
    # ... but only once odometry has been missing for odom_timeout_s, not from the first scan
    early = [r for _, r in results if r.stamp_s - results[0][1].stamp_s < 1.5]
    assert early and all(r.map_to_odom is None for r in early)


def test_map_to_odom_waits_for_late_odometry_instead_of_assuming_identity():
    # Over LoRa the first /odom may come after the first scans: map→odom must then place the
    # robot at the initial pose, not at the odom origin (the explorer took that as home).
    slam = Slam(SlamConfig(initial_pose=(1.875, 1.275, 0.0)))
    ranges, angles = room_scan((1.875, 1.275, 0.0))
    first = slam.process_scan(0.0, ranges, angles)
    assert first.map_to_odom is None
    slam.add_odometry(0.3, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    later = slam.process_scan(0.4, ranges, angles)
    assert se2.compose(later.map_to_odom, (0.0, 0.0, 0.0)) == pytest.approx(
        (1.875, 1.275, 0.0), abs=0.02)


def test_bad_scans_are_rejected_not_fatal():
    slam = Slam(SlamConfig())
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    assert slam.process_scan(0.0, np.full(360, np.nan, np.float32), angles) is None
    assert slam.process_scan(0.1, np.full(360, np.inf, np.float32), angles) is None
    assert slam.rejected_scans == 2 and slam.keyframes == 0
    with pytest.raises(ValueError):
        slam.process_scan(0.2, np.ones(10, np.float32), angles)      # counts disagree
    with pytest.raises(ValueError):
        Slam(SlamConfig(map_update_distance_m=-1.0))


# ---- rest keyframes: the scan where the robot stops goes into the map (view from a goal)

STILL = (0.0, 0.001, 0.0)
MOVING = (0.05, 0.0, 0.0)


def test_detector_fires_once_per_stop_after_the_still_scans():
    d = RestDetector(RestConfig(distance_m=0.1, scans=2))
    far = (0.3, 0.0, 0.0)
    assert [d.update(s, far) for s in (MOVING, STILL, STILL, STILL, STILL)] == \
        [False, False, True, False, False]
    assert not d.update(MOVING, far)
    assert [d.update(STILL, far) for _ in range(3)] == [False, True, False]   # a new stop


def test_detector_needs_distance_or_turn_from_the_last_keyframe_and_is_off_at_zero():
    near, turned = (0.05, 0.0, 0.0), (0.0, 0.0, 0.3)
    for since, expected in ((near, False), (turned, True)):
        d = RestDetector(RestConfig(distance_m=0.1, angle_rad=0.2, scans=1))
        assert d.update(STILL, since) is expected
    off = RestDetector(RestConfig())
    assert not off.enabled and not off.update(STILL, (5.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='scans'):
        RestConfig(scans=0).validate()
    with pytest.raises(ValueError, match='distance_m'):
        RestConfig(distance_m=-1.0).validate()


def _drive_and_stop(config, speed=0.4, drive_s=2.0, stop_s=1.5):
    """Drive +x for drive_s (0.8 m: keyframes at 0, 0.5 m), then stand still for stop_s.

    Odometry at 1 Hz, as over LoRa: the buffer extrapolates the last velocity for 0.5 s
    after the stop, so only the registered motion can tell that the robot stands still.
    """
    slam = Slam(config)
    results = []
    for k in range(int((drive_s + stop_s) * 10) + 1):
        t = 0.1 * k
        x = -3.0 + speed * min(t, drive_s)
        if k % 10 == 5:                               # samples at 0.5, 1.5, 2.5 ... s
            moving = t < drive_s
            slam.add_odometry(t, (x + 3.0, 0.0, 0.0), (speed if moving else 0.0, 0.0, 0.0))
        ranges, angles = room_scan((x, 0.0, 0.0))
        results.append((t, slam.process_scan(t + 0.05, ranges, angles)))
    return slam, results


def test_the_view_where_the_robot_stops_becomes_a_keyframe():
    base = {'initial_pose': (-3.0, 0.0, 0.0)}
    plain, _ = _drive_and_stop(SlamConfig(**base))
    slam, results = _drive_and_stop(SlamConfig(**base, rest=RestConfig(distance_m=0.1)))
    assert plain.keyframes == 2                       # at 0 and 0.5 m: the stop at 0.8 m is lost
    assert slam.keyframes == 3 and slam.rest_keyframes == 1
    (t, rest), = [(t, r) for t, r in results if r.rest_keyframe]
    assert rest.keyframe and t > 2.0                   # after the stop, once
    assert slam.keyframe_poses()[-1][0] == pytest.approx(-3.0 + 0.8, abs=0.03)


def test_rest_parameters_reach_the_core_and_bad_values_name_the_parameter():
    config = slam_config({'map_update_rest_distance': 0.1, 'map_update_rest_angle': 0.3})
    assert (config.rest.distance_m, config.rest.angle_rad) == (0.1, 0.3)
    assert slam_config({}).rest.distance_m == 0.0      # off unless asked for
    with pytest.raises(ParameterError, match='map_update_rest_distance'):
        slam_config({'map_update_rest_distance': -0.1})
    assert np.isfinite(config.rest.step_m)


def test_map_to_odom_after_a_stop_is_not_off_by_the_odometry_extrapolation():
    """With 1 Hz odometry a stop is only seen at the next sample; map→odom must not jump.

    Scans past the last sample have extrapolated odometry (still moving at 0.4 m/s after the
    stop): map→odom from them was off by the overshoot (0.2 m here), and with it the robot
    pose a consumer computes from /odom and every path sent in odom.
    """
    slam = Slam(SlamConfig(initial_pose=(-3.0, 0.0, 0.0)))
    worst = 0.0
    for k in range(36):
        t = 0.1 * k
        x = -3.0 + 0.4 * min(t, 2.0)
        if k % 10 == 5:
            moving = t < 2.0
            slam.add_odometry(t, (x + 3.0, 0.0, 0.0), (0.4 if moving else 0.0, 0.0, 0.0))
        ranges, angles = room_scan((x, 0.0, 0.0))
        result = slam.process_scan(t + 0.05, ranges, angles)
        latest = slam.odometry.latest_stamp
        if result.map_to_odom is None or latest is None:
            continue
        seen = se2.compose(result.map_to_odom, slam.odometry.pose_at(latest))
        truth_x = -3.0 + 0.4 * min(latest, 2.0)
        worst = max(worst, math.hypot(seen[0] - truth_x, seen[1]))
    assert worst < 0.06          # the registration's own error; extrapolated: 0.18 m

"""Tests for aslam_sim.robot: kinematics, limits, slip and odometry drift, collisions."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_sim.robot import (
    RobotBody,
    RobotLimits,
    SlipModel,
    WheelGeometry,
    body_twist,
    wheel_speeds,
)
from aslam_sim.world import World

NO_SLIP = SlipModel(noise_std=0.0, bias_std=0.0)


def open_world(size_m=20.0):
    n = int(size_m / 0.05)
    return World(np.zeros((n, n), bool), 0.05, (-size_m / 2, -size_m / 2),
                 start_pose=(0.0, 0.0, 0.0))


def run(robot, seconds, dt=0.01):
    for _ in range(int(round(seconds / dt))):
        robot.step(dt)


def test_inverse_kinematics_matches_ros2_controllers_formulas():
    g = WheelGeometry()            # r 0.05, lx 0.2, ly 0.2 → L = 0.4
    np.testing.assert_allclose(wheel_speeds(0.1, 0.0, 0.0, g), [2.0, 2.0, 2.0, 2.0])
    # pure +y: FL and RR turn backwards, FR and RL forwards (FL, FR, RR, RL order)
    np.testing.assert_allclose(wheel_speeds(0.0, 0.1, 0.0, g), [-2.0, 2.0, -2.0, 2.0])
    # CCW yaw: left wheels backwards, right wheels forwards
    np.testing.assert_allclose(wheel_speeds(0.0, 0.0, 1.0, g), [-8.0, 8.0, 8.0, -8.0])


@settings(max_examples=50, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-2, 2))
def test_forward_kinematics_inverts_inverse(vx, vy, wz):
    g = WheelGeometry(0.04, 0.15, 0.22)
    np.testing.assert_allclose(body_twist(wheel_speeds(vx, vy, wz, g), g), (vx, vy, wz),
                               atol=1e-12)


def test_velocity_limits_clip_the_command():
    robot = RobotBody(open_world(), slip=NO_SLIP,
                      limits=RobotLimits(0.3, 0.2, 1.0, 100.0, 100.0))
    robot.set_body_velocity(5.0, -5.0, 9.0)
    assert robot.target_velocity == (0.3, -0.2, 1.0)


def test_acceleration_limit_ramps_speed():
    robot = RobotBody(open_world(), slip=NO_SLIP, limits=RobotLimits(max_lin_acc_mps2=0.5))
    robot.set_body_velocity(0.5, 0.0, 0.0)
    run(robot, 0.5)
    assert robot.commanded_velocity[0] == pytest.approx(0.25, abs=1e-9)
    run(robot, 1.0)
    assert robot.commanded_velocity[0] == pytest.approx(0.5)
    # distance = ramp (0.25 m in 1 s to 0.5 m/s) + 0.5 s at 0.5 m/s
    assert robot.true_pose[0] == pytest.approx(0.25 + 0.25, abs=0.01)


def test_no_slip_odometry_equals_truth():
    robot = RobotBody(open_world(), slip=NO_SLIP)
    robot.set_body_velocity(0.3, 0.1, 0.4)
    run(robot, 4.0)
    np.testing.assert_allclose(robot.odom_in_world(), robot.true_pose, atol=1e-9)


def test_wheel_angles_measure_distance_driven():
    robot = RobotBody(open_world(), slip=NO_SLIP)
    robot.set_body_velocity(0.4, 0.0, 0.0)
    run(robot, 3.0)
    # straight ahead every wheel rolls the distance: angle = x / r
    np.testing.assert_allclose(robot.wheel_angles_rad, robot.true_pose[0] / 0.05, rtol=1e-9)
    robot = RobotBody(open_world(), slip=NO_SLIP)
    robot.set_body_velocity(0.0, -0.3, 0.0)
    run(robot, 2.0)
    d = -robot.true_pose[1] / 0.05            # sideways to the right: FL, RR forwards
    np.testing.assert_allclose(robot.wheel_angles_rad, [d, -d, d, -d], rtol=1e-9)


def test_slip_makes_odometry_drift_reproducibly():
    def drive(seed):
        robot = RobotBody(open_world(), slip=SlipModel(0.05, 0.02), seed=seed)
        robot.set_body_velocity(0.4, 0.0, 0.2)
        run(robot, 10.0)
        return robot
    a, b, c = drive(1), drive(1), drive(2)
    assert a.true_pose == b.true_pose
    np.testing.assert_array_equal(a.wheel_angles_rad, b.wheel_angles_rad)
    drift = math.dist(a.odom_in_world()[:2], a.true_pose[:2])
    assert 0.005 < drift < 0.5
    assert a.true_pose != c.true_pose
    # the encoders measure the command, so they are identical whatever the slip
    np.testing.assert_allclose(a.wheel_angles_rad, c.wheel_angles_rad)


def test_rotation_in_place_turns_the_heading():
    robot = RobotBody(open_world(), slip=NO_SLIP, limits=RobotLimits(max_ang_acc_radps2=100.0))
    robot.set_body_velocity(0.0, 0.0, 1.0)
    run(robot, math.pi / 2)
    assert robot.true_pose[2] == pytest.approx(math.pi / 2, abs=0.02)
    assert robot.true_pose[:2] == pytest.approx((0.0, 0.0), abs=1e-9)


def walled(start_pose, corner=False):
    """Return (world, robot): a 5 m square with a wall at x = 3.0 m (and at y = 3.0 m)."""
    occ = np.zeros((100, 100), bool)
    occ[:, 60:] = True
    if corner:
        occ[60:, :] = True
    w = World(occ, 0.05, (0.0, 0.0), start_pose=start_pose)
    return w, RobotBody(w, radius_m=0.25, slip=NO_SLIP)


def test_collision_stops_the_body_and_counts_once_per_contact():
    w, robot = walled((1.0, 2.5, 0.0))
    robot.set_body_velocity(0.5, 0.0, 0.0)
    run(robot, 8.0)
    assert robot.collisions == 1
    assert robot.stopped_by_collision
    assert 2.7 < robot.true_pose[0] <= 2.75
    assert w.is_free_disc(robot.true_pose[0], robot.true_pose[1], robot.radius_m)
    # backing off ends the contact; driving in again is a second collision
    robot.set_body_velocity(-0.5, 0.0, 0.0)
    run(robot, 1.0)
    assert not robot.stopped_by_collision
    robot.set_body_velocity(0.5, 0.0, 0.0)
    run(robot, 3.0)
    assert robot.collisions == 2


def test_sliding_along_a_wall_is_allowed():
    _, robot = walled((2.7, 1.0, 0.0))
    robot.set_body_velocity(0.0, 0.5, 0.0)
    run(robot, 2.0)
    assert robot.collisions == 0
    assert robot.true_pose[1] > 1.7


def test_a_body_pushed_against_a_wall_at_an_angle_slides_along_it():
    # A real base in contact is not glued to the wall: a command into it at an angle moves
    # it along the wall (one contact), and the odometry sees the slide, not the push.
    w, robot = walled((2.6, 1.0, 0.0))
    robot.set_body_velocity(0.3, 0.3, 0.0)
    run(robot, 3.0)
    x, y, _ = robot.true_pose
    assert robot.collisions == 1 and robot.stopped_by_collision
    assert 2.7 < x <= 2.75 and y > 1.6      # along the wall, never into it
    assert w.is_free_disc(x, y, robot.radius_m)
    assert robot.odom_pose[0] == pytest.approx(x - 2.6, abs=1e-6)
    assert robot.odom_pose[1] == pytest.approx(y - 1.0, abs=1e-6)
    robot.set_body_velocity(0.3, 0.0, 0.0)  # straight in: no slide (once vy has ramped down)
    run(robot, 0.5)
    before = robot.true_pose
    run(robot, 1.0)
    assert robot.true_pose[:2] == pytest.approx(before[:2], abs=1e-3)


def test_a_body_pushed_into_a_corner_stops():
    w, robot = walled((2.6, 2.6, 0.0), corner=True)
    robot.set_body_velocity(0.3, 0.3, 0.0)
    run(robot, 3.0)
    x, y, _ = robot.true_pose
    assert robot.collisions == 1
    assert x <= 2.75 and y <= 2.75 and max(x, y) > 2.7
    assert w.is_free_disc(x, y, robot.radius_m)


def test_bad_configuration_is_rejected():
    with pytest.raises(ValueError, match='radius_m'):
        RobotBody(open_world(), radius_m=0.0)
    with pytest.raises(ValueError, match='max_vx_mps'):
        RobotBody(open_world(), limits=RobotLimits(max_vx_mps=-1.0))

"""Walking people: free space only, doors, determinism, the scanner sees them, who hit whom."""

import math

import numpy as np
import pytest

from aslam_sim.people import People, PeopleError
from aslam_sim.raycast import Scanner, cast_discs
from aslam_sim.robot import RobotBody, SlipModel
from aslam_sim.simulation import Simulation
from aslam_sim.world import World

NO_SLIP = SlipModel(noise_std=0.0, bias_std=0.0)


def box_world(size_m=10.0):
    """Return an empty square room size_m wide, walls 0.25 m, start in the middle."""
    n = int(round(size_m / 0.05))
    occ = np.zeros((n, n), bool)
    occ[:5, :] = occ[-5:, :] = occ[:, :5] = occ[:, -5:] = True
    return World(occ, 0.05, (0.0, 0.0), start_pose=(size_m / 2, size_m / 2, 0.0))


@pytest.fixture(scope='module')
def corridor():
    return World.load('paper_corridor')


def test_people_stay_in_free_space_walk_through_doors_and_keep_the_speed_limit(corridor):
    people = People(corridor, 6, seed=3)
    dt = 0.01
    start = people.discs()
    sides = set()
    travelled = np.zeros(6)
    prev = start[:, :2].copy()
    for k in range(int(120.0 / dt)):
        people.step(dt)
        d = people.discs()
        step = np.hypot(*(d[:, :2] - prev).T)
        assert (step <= 1.0 * dt + 1e-9).all()
        travelled += step
        prev = d[:, :2].copy()
        if k % 5 == 0:
            for x, y, r in d:
                assert corridor.is_free_disc(x, y, r), (k, x, y)
                sides.add('upper' if y > 2.0 else 'lower' if y < -0.5 else 'corridor')
    assert sides == {'upper', 'lower', 'corridor'}     # rooms on both sides were entered
    assert (travelled > 20.0).all(), travelled
    assert (np.hypot(*(start[:, :2] - corridor.start_pose[:2]).T) >= 2.0).all()
    assert (start[:, 2] == 0.2).all()


def test_same_seed_same_walks_other_seed_other_walks(corridor):
    a, b, c = (People(corridor, 3, seed=s) for s in (7, 7, 8))
    for _ in range(500):
        for p in (a, b, c):
            p.step(0.01)
    assert np.array_equal(a.discs(), b.discs())
    assert not np.array_equal(a.discs(), c.discs())


def test_no_people_and_worlds_too_narrow():
    assert People(box_world(), 0, seed=1).discs().shape == (0, 3)
    occ = np.zeros((40, 40), bool)
    occ[::6, :] = True                                 # 0.25 m slots: nobody fits
    with pytest.raises(PeopleError):
        People(World(occ, 0.05, (0.0, 0.0), start_pose=(0.1, 0.1, 0.0)), 2)


def test_people_wait_for_the_robot_in_their_way():
    world = box_world()
    people = People(world, 1, seed=0)
    people.xy[0] = (3.0, 5.0)
    people._last[0] = (3.0, 5.0)
    people._path[0] = [(7.0, 5.0)]
    people._pause[0] = 0.0
    people.speed[0] = 1.0
    robot = (4.0, 5.0, 0.25)
    for _ in range(100):
        people.step(0.01, robot_disc=robot)
        x, y, r = people.discs()[0]
        assert math.hypot(x - robot[0], y - robot[1]) >= r + robot[2]
    assert people.xy[0][0] == pytest.approx(4.0 - 0.47, abs=0.02)


def test_cast_discs_hand_computed():
    discs = np.array([[3.0, 2.0, 0.2], [1.0, 4.0, 0.5]])
    tangent = math.asin(0.2 / 2.0)
    r = cast_discs(1.0, 2.0, [0.0, math.pi / 2, math.pi, tangent - 1e-9, tangent + 1e-6],
                   discs)
    assert r[0] == pytest.approx(1.8)
    assert r[1] == pytest.approx(1.5)
    assert r[2] == np.inf
    assert r[3] == pytest.approx(math.sqrt(2.0 ** 2 - 0.2 ** 2), abs=1e-3)   # grazing it
    assert r[4] == np.inf
    assert cast_discs(3.0, 2.1, [1.0], discs)[0] == 0.0              # inside a disc


def test_scanner_returns_the_nearer_of_wall_and_person():
    world = box_world()
    scanner = Scanner(world, n_beams=360, noise_std_m=0.0, glass_transmit_prob=0.0)
    walls = scanner.scan(5.0, 5.0, 0.0)
    person = np.array([[7.0, 5.0, 0.2]])
    seen = scanner.scan(5.0, 5.0, 0.0, discs=person)
    beam0 = int(np.argmin(np.abs(scanner.angles_rad)))
    assert walls[beam0] == pytest.approx(4.75)
    assert seen[beam0] == pytest.approx(1.8)
    changed = np.flatnonzero(seen < walls - 1e-9)
    # a 0.4 m disc at 2 m covers about 2 * asin(0.2 / 2) = 11.5 deg: ~11 beams at 1 deg
    assert 9 <= changed.size <= 13
    assert np.all(np.abs(scanner.angles_rad[changed]) < math.radians(6.5))
    others = np.setdiff1d(np.arange(360), changed)
    np.testing.assert_array_equal(seen[others], walls[others])
    # a person behind the wall is not seen; one beyond range_max neither
    far = Scanner(world, range_max_m=1.0, noise_std_m=0.0).scan(5.0, 5.0, 0.0, discs=person)
    assert np.isinf(far[beam0])


def test_robot_driving_into_a_person_collides_once_and_stops():
    world = box_world()
    robot = RobotBody(world, start_pose=(3.0, 5.0, 0.0), slip=NO_SLIP)
    person = np.array([[4.0, 5.0, 0.2]])
    robot.set_body_velocity(0.5, 0.0, 0.0)
    for _ in range(300):
        robot.step(0.01, person)
    assert robot.collisions == 1 and robot.people_collisions == 1
    assert robot.people_contacts == 0
    x = robot.true_pose[0]
    assert 4.0 - 0.45 - 0.02 < x < 4.0 - 0.45
    # backing off is allowed, and a second run into the person is a second collision
    robot.set_body_velocity(-0.5, 0.0, 0.0)
    for _ in range(100):
        robot.step(0.01, person)
    assert robot.true_pose[0] < x - 0.2
    robot.set_body_velocity(0.5, 0.0, 0.0)
    for _ in range(200):
        robot.step(0.01, person)
    assert robot.collisions == 2 and robot.people_collisions == 2


def test_person_walking_into_a_standing_robot_is_a_contact_not_a_collision():
    world = box_world()
    robot = RobotBody(world, start_pose=(5.0, 5.0, 0.0), slip=NO_SLIP)
    for k in range(200):            # the person walks from x = 3 through the robot's place
        robot.step(0.01, np.array([[3.0 + 0.01 * k, 5.0, 0.2]]))
    assert robot.collisions == 0 and robot.people_collisions == 0
    assert robot.people_contacts == 1
    assert robot.true_pose == (5.0, 5.0, 0.0)


def test_without_discs_the_body_moves_exactly_as_before():
    world = box_world()
    a = RobotBody(world, start_pose=(3.0, 5.0, 0.0), seed=4)
    b = RobotBody(world, start_pose=(3.0, 5.0, 0.0), seed=4)
    a.set_body_velocity(0.5, 0.2, 0.3)
    b.set_body_velocity(0.5, 0.2, 0.3)
    for _ in range(300):
        a.step(0.01)
        b.step(0.01, np.zeros((0, 3)))
    assert a.true_pose == b.true_pose and a.collisions == b.collisions


def test_simulation_steps_people_and_its_scans_include_them():
    world = box_world()
    people = People(world, 3, seed=5, avoid_xy=(5.0, 5.0))
    sim = Simulation(world, RobotBody(world, slip=NO_SLIP),
                     Scanner(world, noise_std_m=0.0, glass_transmit_prob=0.0), people=people)
    before = sim.people_discs()
    sim.run_unpaced(3.0)
    after = sim.people_discs()
    assert after.shape == (3, 3) and not np.array_equal(before, after)
    x, y, yaw = sim.laser_pose()
    ranges = sim.scan_from_robot()
    walls = Scanner(world, noise_std_m=0.0).scan(x, y, yaw)
    expected = np.minimum(walls, cast_discs(x, y, sim.scanner.angles_rad + yaw, after))
    np.testing.assert_allclose(ranges, expected)
    assert (ranges < walls - 1e-6).any()
    state = sim.state()
    assert state['people_collisions'] == 0 and 'people_contacts' in state

"""A SLAM recording made on the spot in the simulator: scans, LoRa-rate odometry, ground truth.

The robot (aslam_sim.robot.RobotBody, wheel slip on) follows waypoints holonomically;
scans come from aslam_sim.raycast.Scanner at the true pose, odometry from the wheel
encoders at the LoRa telemetry rate. ``reference`` is the ground-truth pose. It yields an
aslam_slam Recording, so SLAM evaluation runs on simulated data exactly as on real logs
(it lives here, not in aslam_slam, so that aslam_slam never depends on the simulator).
"""

import math

import numpy as np

from aslam_common import se2
from aslam_slam.datasets.recording import OdometrySample, Recording, Scan

# 30.6 m down the paper corridor (clear of the plant pots) with sideways (mecanum) moves.
CORRIDOR_ROUTE = ((0.0, 0.0), (2.0, 0.4), (10.0, 0.4), (10.0, 1.2), (20.0, 1.2), (20.0, 0.4),
                  (29.0, 0.4))


# 30 m down the middle of featureless_corridor().
STRAIGHT_ROUTE = ((0.0, 0.0), (30.0, 0.0))


def featureless_corridor(length_m=40.0, width_m=2.0):
    """Return an aslam_sim World: a straight corridor with plain walls and closed ends.

    The case the issue measured: with a 12 m range, KISS-ICP alone saw 30 m as 9–12 m.
    """
    from aslam_sim.world import World

    res = 0.05
    w = int(round((length_m + 2.0) / res))
    h = int(round((width_m + 1.0) / res))
    occupied = np.ones((h, w), bool)
    y0 = int(round(0.5 / res))
    occupied[y0:y0 + int(round(width_m / res)), int(round(1.0 / res)):w - int(round(1.0 / res))] \
        = False
    origin = (-5.0 - 1.0, -width_m / 2.0 - 0.5)
    return World(occupied, res, origin, start_pose=(0.0, 0.0, 0.0), name='featureless_corridor')


def simulate(world='paper_corridor', route=CORRIDOR_ROUTE, speed_mps=0.4, scan_hz=10.0,
             odom_hz=2.0, n_beams=720, range_max_m=30.0, noise_std_m=0.01, slip_noise=0.05,
             slip_bias=0.03, seed=0, physics_dt_s=0.01):
    """Drive the route in the world (a name or an aslam_sim World) and record it.

    Returns a Recording whose reference is the ground-truth pose at each scan.
    """
    from aslam_sim.raycast import Scanner
    from aslam_sim.robot import RobotBody, SlipModel
    from aslam_sim.world import World

    w = world if isinstance(world, World) else World.load(world)
    robot = RobotBody(w, start_pose=(route[0][0], route[0][1], 0.0),
                      slip=SlipModel(noise_std=slip_noise, bias_std=slip_bias), seed=seed)
    scanner = Scanner(w, n_beams=n_beams, range_max_m=range_max_m, noise_std_m=noise_std_m,
                      glass_transmit_prob=0.5, seed=seed + 1)
    angle_min = float(scanner.angles_rad[0])
    increment = 2.0 * math.pi / n_beams
    scans, odometry, truth = [], [], []
    t, target = 0.0, 1
    steps_per_scan = max(1, int(round(1.0 / (scan_hz * physics_dt_s))))
    steps_per_odom = max(1, int(round(1.0 / (odom_hz * physics_dt_s))))
    step = 0
    length = sum(math.dist(a, b) for a, b in zip(route[:-1], route[1:]))
    limit = int(3.0 * length / speed_mps / physics_dt_s) + 1000   # stuck robots end the run
    while target < len(route) and step < limit:
        x, y, yaw = robot.true_pose
        gx, gy = route[target]
        dx, dy = gx - x, gy - y
        dist = math.hypot(dx, dy)
        if dist < 0.05:
            target += 1
            continue
        v = min(speed_mps, 1.5 * dist)
        c, s = math.cos(yaw), math.sin(yaw)
        # Holonomic: command the world-frame direction in the body frame, hold yaw at 0.
        robot.set_body_velocity(v * (c * dx + s * dy) / dist, v * (-s * dx + c * dy) / dist,
                                -1.5 * yaw)
        if step % steps_per_scan == 0:
            ranges = scanner.scan(x, y, yaw).astype(np.float32)
            scans.append(Scan(t, ranges, angle_min, increment, scanner.range_min_m, range_max_m))
            truth.append((t, x, y, yaw))
        if step % steps_per_odom == 0:
            odometry.append(OdometrySample(t, robot.odom_pose, robot.commanded_velocity))
        robot.step(physics_dt_s)
        step += 1
        t = step * physics_dt_s
    return Recording(w.name, scans, odometry, np.array(truth), (0.0, 0.0, 0.0),
                     {'format': 'simulation', 'collisions': robot.collisions,
                      'distance_m': robot.distance_travelled_m,
                      'start_pose': robot.start_pose})


def odometry_in_world(recording):
    """Return (N, 4) t, x, y, yaw: the wheel odometry placed at the start pose (dead reckoning)."""
    start = recording.notes.get('start_pose', (0.0, 0.0, 0.0))
    return np.array([(o.stamp_s, *se2.compose(start, o.pose)) for o in recording.odometry])

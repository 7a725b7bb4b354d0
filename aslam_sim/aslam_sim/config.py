"""Parameters of the `sim` node: world, clock, device emulators, robot body and scanner.

Plain Python (no rclpy): ``scripts/gen_params.py`` generates config/sim.yaml and the README
table from ``NODES``. The robot limits, wheels and slip are the core dataclasses of
aslam_sim.robot, flattened into this namespace (``wheel_``, ``slip_`` prefixes).
"""

from dataclasses import dataclass

from aslam_common.params import nested, param, require
from aslam_sim.robot import RobotLimits, SlipModel, WheelGeometry


@dataclass(frozen=True)
class SimConfig:
    """Everything the sim node is started with; only ``speed`` changes while it runs."""

    world: str = param('paper_corridor', 'built-in world name or a nav2 map yaml path')
    seed: int = param(0, 'random seed for slip, scan noise, dropout and glass', low=0)
    people: int = param(0, 'walking people: 0.4 m discs at up to 1 m/s, seen by the LiDAR',
                        low=0, high=100)
    people_seed: int = param(0, "random seed of the people's start places and walks", low=0)
    speed: float = param(1.0, 'sim seconds per wall second, > 0; a change applies at once',
                         runtime=True, gt=0.0)
    start_time_s: float = param(0.0, 'sim time at start', unit='s', low=0.0)
    start_pose: tuple = param((), "[x, y, yaw] start pose in map; empty = the world's own",
                              unit='m, m, rad', type='floats')
    clock_period_s: float = param(0.02, 'wall period of /clock messages', unit='s', gt=0.0)
    ground_truth_rate_hz: float = param(
        20.0, 'rate of /sim/ground_truth and its TF, in sim time', unit='Hz', gt=0.0)
    lidar_port: int = param(0, 'TCP port of the LD-OEM emulator; 0 = off', low=0, high=65535)
    lidar_host: str = param('127.0.0.1', 'address the LD-OEM emulator listens on')
    base_port: str = param('', "path where the base emulator's pty end is linked; empty = off")
    key_file: str = param('', 'file with the raw link key (>= 16 bytes, mode 0600 or 0400); '
                          'needed with base_port')
    robot_radius_m: float = param(0.25, 'disc footprint radius', unit='m', gt=0.0)
    limits: RobotLimits = nested(RobotLimits)
    wheel: WheelGeometry = nested(WheelGeometry, prefix='wheel_')
    slip: SlipModel = nested(SlipModel, prefix='slip_')
    scan_range_min_m: float = param(0.05, 'simulated scanner minimum range', unit='m', low=0.0)
    scan_range_max_m: float = param(30.0, 'simulated scanner maximum range, > scan_range_min_m',
                                    unit='m')
    scan_noise_std_m: float = param(0.01, 'Gaussian range noise', unit='m', low=0.0)
    scan_dropout_prob: float = param(0.0, 'probability a beam returns nothing', low=0.0,
                                     high=1.0)
    glass_transmit_prob: float = param(0.5, 'probability a beam passes through glass', low=0.0,
                                       high=1.0)
    laser_mount: tuple = param((0.0, 0.0, 0.0), '[x, y, yaw] of the laser on the body',
                               unit='m, m, rad', length=3)

    def validate(self):
        """Raise ParameterError naming the first value the simulation cannot run with."""
        require(self.scan_range_min_m < self.scan_range_max_m, 'scan_range_min_m',
                f'must be < scan_range_max_m ({self.scan_range_max_m}), got '
                f'{self.scan_range_min_m}')
        require(len(self.start_pose) in (0, 3), 'start_pose',
                f'must be [x, y, yaw] numbers or empty, got {list(self.start_pose)}')


NODES = {'sim': (SimConfig,)}

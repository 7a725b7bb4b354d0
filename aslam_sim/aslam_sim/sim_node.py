"""ROS node `sim`: runs the Simulation and publishes /clock, ground truth and collisions.

The node paces itself on the wall clock (a steady-clock timer publishes /clock every
clock_period_s) and never on sim time, whatever use_sim_time says. Device emulators (LD-OEM
TCP server, base firmware on a pty) are plug-ins started when their port parameter is set.
"""

import math
import pathlib
import sys
import threading

from nav_msgs.msg import Odometry
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import UInt32

from . import conversions
from .base_emulator import BaseFirmwareEmulator
from .clock import SimClock
from .ld_oem_emulator import LdOemEmulator
from .raycast import Scanner
from .robot import RobotBody, RobotLimits, SlipModel, WheelGeometry
from .simulation import Simulation
from .world import World, WorldError

MIN_KEY_BYTES = 16
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class ParameterError(ValueError):
    """A parameter value the node cannot start with (the message names the parameter)."""


# name: (default, description). Every parameter is declared here and only here.
PARAMETERS = {
    'world': ('paper_corridor', 'built-in world name or a nav2 map yaml path'),
    'seed': (0, 'random seed for slip, scan noise, dropout and glass'),
    'speed': (1.0, 'sim seconds per wall second (> 0)'),
    'start_time_s': (0.0, 'sim time at start (s)'),
    'start_pose': ([], "[x, y, yaw] start pose in map; empty = the world's own"),
    'clock_period_s': (0.02, 'wall period of /clock messages (s)'),
    'ground_truth_rate_hz': (20.0, 'rate of /sim/ground_truth and its TF, in sim time'),
    'lidar_port': (0, 'TCP port of the LD-OEM emulator; 0 = off'),
    'lidar_host': ('127.0.0.1', 'address the LD-OEM emulator listens on'),
    'base_port': ('', "path where the base emulator's pty end is linked; empty = off"),
    'key_file': ('', 'file with the raw link key (>= 16 bytes); needed with base_port'),
    'robot_radius_m': (0.25, 'disc footprint radius (m)'),
    'max_vx_mps': (0.5, 'body x speed limit (m/s)'),
    'max_vy_mps': (0.5, 'body y speed limit (m/s)'),
    'max_wz_radps': (1.5, 'yaw rate limit (rad/s)'),
    'max_lin_acc_mps2': (1.0, 'linear acceleration limit (m/s^2)'),
    'max_ang_acc_radps2': (3.0, 'angular acceleration limit (rad/s^2)'),
    'wheel_radius_m': (0.05, 'mecanum wheel radius r (m)'),
    'wheel_lx_m': (0.2, 'half wheelbase l (m)'),
    'wheel_ly_m': (0.2, 'half track b (m)'),
    'slip_noise_std': (0.02, 'multiplicative wheel slip noise (fraction)'),
    'slip_bias_std': (0.01, 'per-wheel constant scale error std (fraction)'),
    'scan_range_min_m': (0.05, 'simulated scanner minimum range (m)'),
    'scan_range_max_m': (30.0, 'simulated scanner maximum range (m)'),
    'scan_noise_std_m': (0.01, 'Gaussian range noise (m)'),
    'scan_dropout_prob': (0.0, 'probability a beam returns nothing'),
    'glass_transmit_prob': (0.5, 'probability a beam passes through glass'),
    'laser_mount': ([0.0, 0.0, 0.0], '[x, y, yaw] of the laser on the body'),
}

POSITIVE = ('speed', 'clock_period_s', 'ground_truth_rate_hz', 'robot_radius_m', 'max_vx_mps',
            'max_vy_mps', 'max_wz_radps', 'max_lin_acc_mps2', 'max_ang_acc_radps2',
            'wheel_radius_m', 'wheel_lx_m', 'wheel_ly_m', 'scan_range_max_m')
NON_NEGATIVE = ('seed', 'start_time_s', 'slip_noise_std', 'slip_bias_std', 'scan_range_min_m',
                'scan_noise_std_m')
PROBABILITIES = ('scan_dropout_prob', 'glass_transmit_prob')


def _descriptor(name, default, text):
    desc = ParameterDescriptor(name=name, description=text)
    if isinstance(default, list):
        desc.dynamic_typing = True     # accept [0, 1, 0] as well as [0.0, 1.0, 0.0]
    elif name == 'lidar_port':
        desc.integer_range = [IntegerRange(from_value=0, to_value=65535, step=1)]
    return desc


class SimNode(Node):
    """Owns a Simulation; publishes /clock, /sim/ground_truth, /tf and /sim/collisions."""

    def __init__(self):
        super().__init__('sim')
        try:
            self.p = self._read_parameters()
            self.sim = self._build_simulation(self.p)
        except Exception:
            self.destroy_node()
            raise
        self._stop = threading.Event()
        self._threads = []
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', QoSProfile(depth=10))
        self.gt_pub = self.create_publisher(Odometry, 'sim/ground_truth', 10)
        self.tf_pub = None
        if conversions.TFMessage is not None:
            self.tf_pub = self.create_publisher(conversions.TFMessage, '/tf', TF_QOS)
        else:
            self.get_logger().warning('tf2_msgs is not installed: no map→sim_ground_truth TF')
        self.collisions_pub = self.create_publisher(UInt32, 'sim/collisions', LATCHED_QOS)
        self._last_collisions = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.p['clock_period_s'], self._publish_clock, clock=steady)
        self.create_timer(1.0, self._publish_collisions, clock=steady)
        self._publish_clock()
        self._publish_collisions()
        try:
            self._start_plugins()
        except Exception:
            self.sim.close()
            self.destroy_node()
            raise
        self._spawn(self._physics_loop, 'sim-physics')
        self._spawn(self._ground_truth_loop, 'sim-ground-truth')
        w = self.sim.world
        self.get_logger().info(
            f'world {w.name} {w.shape[1]}x{w.shape[0]} @ {w.resolution} m, start '
            f'{tuple(round(v, 3) for v in self.sim.robot.true_pose)}, speed {self.p["speed"]}')

    # ---- parameters -----------------------------------------------------------------------

    def _read_parameters(self):
        values = {}
        for name, (default, text) in PARAMETERS.items():
            try:
                values[name] = self.declare_parameter(
                    name, default, _descriptor(name, default, text)).value
            except Exception as exc:   # wrong type or out of range at declare time
                raise ParameterError(f'parameter {name!r}: {exc}') from exc
        for name in POSITIVE:
            if not (isinstance(values[name], (int, float)) and values[name] > 0
                    and math.isfinite(values[name])):
                raise ParameterError(f'parameter {name!r} must be > 0, got {values[name]!r}')
        for name in NON_NEGATIVE:
            if not values[name] >= 0:
                raise ParameterError(f'parameter {name!r} must be >= 0, got {values[name]!r}')
        for name in PROBABILITIES:
            if not 0.0 <= values[name] <= 1.0:
                raise ParameterError(f'parameter {name!r} must be in [0, 1], got '
                                     f'{values[name]!r}')
        if values['scan_range_min_m'] >= values['scan_range_max_m']:
            raise ParameterError("parameter 'scan_range_min_m' must be < scan_range_max_m")
        for name, sizes in (('start_pose', (0, 3)), ('laser_mount', (3,))):
            value = list(values[name] or [])
            if len(value) not in sizes or not all(
                    isinstance(v, (int, float)) and math.isfinite(v) for v in value):
                raise ParameterError(f'parameter {name!r} must be [x, y, yaw] numbers'
                                     f'{" or empty" if 0 in sizes else ""}, got {value!r}')
            values[name] = [float(v) for v in value]
        if values['base_port']:
            values['key'] = self._read_key(values['key_file'])
        return values

    @staticmethod
    def _read_key(key_file):
        if not key_file:
            raise ParameterError("parameter 'key_file' is required when base_port is set")
        try:
            key = pathlib.Path(key_file).read_bytes()
        except OSError as exc:
            raise ParameterError(f"parameter 'key_file': cannot read {key_file}: "
                                 f'{exc.strerror}') from exc
        if len(key) < MIN_KEY_BYTES:
            raise ParameterError(f"parameter 'key_file': key must be >= {MIN_KEY_BYTES} bytes, "
                                 f'file has {len(key)}')
        return key

    def _build_simulation(self, p):
        try:
            world = World.load(p['world'])
        except WorldError as exc:
            raise ParameterError(f"parameter 'world': {exc}") from exc
        start = p['start_pose'] or list(world.start_pose)
        if not world.is_free_disc(start[0], start[1], p['robot_radius_m']):
            raise ParameterError(f"parameter 'start_pose': {start} is not free for a robot of "
                                 f"radius {p['robot_radius_m']} m in world {world.name}")
        robot = RobotBody(
            world, start, p['robot_radius_m'],
            RobotLimits(p['max_vx_mps'], p['max_vy_mps'], p['max_wz_radps'],
                        p['max_lin_acc_mps2'], p['max_ang_acc_radps2']),
            WheelGeometry(p['wheel_radius_m'], p['wheel_lx_m'], p['wheel_ly_m']),
            SlipModel(p['slip_noise_std'], p['slip_bias_std']), seed=p['seed'])
        scanner = Scanner(world, range_min_m=p['scan_range_min_m'],
                          range_max_m=p['scan_range_max_m'], noise_std_m=p['scan_noise_std_m'],
                          dropout_prob=p['scan_dropout_prob'],
                          glass_transmit_prob=p['glass_transmit_prob'], seed=p['seed'] + 1)
        clock = SimClock(p['speed'], p['start_time_s'])
        return Simulation(world, robot, scanner, clock, laser_mount=p['laser_mount'])

    def _start_plugins(self):
        p = self.p
        if p['lidar_port'] > 0:
            try:
                self.sim.add_plugin(LdOemEmulator(host=p['lidar_host'], port=p['lidar_port']))
            except OSError as exc:
                raise PluginError(f'LD-OEM emulator cannot serve {p["lidar_host"]}:'
                                  f'{p["lidar_port"]} (lidar_host/lidar_port): {exc}') from exc
            self.get_logger().info(f'LD-OEM emulator on {p["lidar_host"]}:{p["lidar_port"]}')
        if p['base_port']:
            try:
                self.sim.add_plugin(BaseFirmwareEmulator(link_path=p['base_port'], key=p['key']))
            except OSError as exc:
                raise PluginError(f'base emulator cannot link its pty at base_port '
                                  f'{p["base_port"]}: {exc}') from exc
            self.get_logger().info(f'base firmware emulator linked at {p["base_port"]}')

    # ---- loops and publishers -------------------------------------------------------------

    def _spawn(self, target, name):
        thread = threading.Thread(target=target, name=name, daemon=True)
        thread.start()
        self._threads.append(thread)

    def _physics_loop(self):
        try:
            self.sim.run(self._stop)
        except Exception as exc:  # noqa: BLE001 - report, then let the node exit
            self.get_logger().fatal(f'physics loop failed: {exc!r}')
            self._stop.set()

    def _ground_truth_loop(self):
        period = 1.0 / self.p['ground_truth_rate_hz']
        t_next = self.sim.clock.now()
        while not self._stop.is_set():
            if not self.sim.clock.wait_until(t_next, self._stop):
                break
            state = self.sim.state()
            t = state['time_s']
            try:
                self.gt_pub.publish(conversions.ground_truth_odometry(
                    t, state['true_pose'], state['body_velocity']))
                if self.tf_pub is not None:
                    self.tf_pub.publish(conversions.ground_truth_tf(t, state['true_pose']))
                if state['collisions'] != self._last_collisions:
                    self._publish_collisions()
            except Exception:  # noqa: BLE001 - the context is shutting down under us
                if not rclpy.ok(context=self.context):
                    break
                raise
            # never fall behind by more than one period (e.g. when the machine is loaded)
            t_next = max(t_next + period, t - period)

    def _publish_clock(self):
        self.clock_pub.publish(conversions.clock_msg(self.sim.clock.now()))

    def _publish_collisions(self):
        count = self.sim.collisions
        self._last_collisions = count
        self.collisions_pub.publish(UInt32(data=count))

    def shutdown(self):
        """Stop the loops and every plug-in; idempotent."""
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=5.0)
        for plugin, exc in self.sim.close():
            self.get_logger().error(f'plug-in {type(plugin).__name__} failed to stop: {exc!r}')


class PluginError(RuntimeError):
    """A device emulator that was asked for but cannot be started."""


def main(args=None):
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = SimNode()
        rclpy.spin(node)
    except (ParameterError, PluginError) as exc:
        print(f'[sim] error: {exc}', file=sys.stderr, flush=True)
        code = 2 if isinstance(exc, ParameterError) else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:  # a take racing SIGINT's shutdown (rclpy): a clean stop
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())

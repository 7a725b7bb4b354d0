"""ROS node `sim`: runs the Simulation and publishes /clock, ground truth and collisions.

With ``people`` > 0 walking people share the world: the LiDAR sees them and their discs are
published on /sim/people (visualization_msgs/MarkerArray) with the ground truth.

The node paces itself on the wall clock (a steady-clock timer publishes /clock every
clock_period_s) and never on sim time, whatever use_sim_time says. Device emulators (LD-OEM
TCP server, base firmware on a pty) are plug-ins started when their port parameter is set.
"""

import threading

from nav_msgs.msg import Odometry
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import UInt32
from visualization_msgs.msg import MarkerArray

from aslam_common.params import ParameterError
from aslam_common.ros.params import NodeParameters
from aslam_common.ros.qos import LATCHED_QOS, TF_QOS
from aslam_common.ros.runner import main_for
from aslam_lora_protocol.key_file import KeyFileError, read_key_file

from . import conversions
from .base_emulator import BaseFirmwareEmulator
from .clock import SimClock
from .config import SimConfig
from .ld_oem_emulator import LdOemEmulator
from .people import People, PeopleError
from .raycast import Scanner
from .robot import RobotBody
from .simulation import Simulation
from .world import World, WorldError


class SimNode(Node):
    """Owns a Simulation; publishes /clock, /sim/ground_truth, /tf and /sim/collisions."""

    def __init__(self):
        super().__init__('sim')
        try:
            self.params = NodeParameters(self, SimConfig, on_change=self._on_params)
            self.p = self.params[SimConfig]
            self.key = self._read_key(self.p.key_file) if self.p.base_port else None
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
        self.people_pub = None
        if self.sim.people is not None:
            self.people_pub = self.create_publisher(MarkerArray, 'sim/people', 10)
        self._last_collisions = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.p.clock_period_s, self._publish_clock, clock=steady)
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
            f'{tuple(round(v, 3) for v in self.sim.robot.true_pose)}, speed {self.p.speed}, '
            f'people {self.p.people}')

    # ---- parameters -----------------------------------------------------------------------

    def _on_params(self, configs, names):
        """Apply a new speed: the physics loop re-anchors and /clock runs at the new rate."""
        self.p = configs[SimConfig]
        self.sim.clock.speed = self.p.speed

    @staticmethod
    def _read_key(key_file):
        if not key_file:
            raise ParameterError('key_file', 'is required when base_port is set')
        try:
            return read_key_file(key_file)
        except KeyFileError as exc:
            raise ParameterError('key_file', str(exc)) from None

    @staticmethod
    def _build_simulation(p):
        try:
            world = World.load(p.world)
        except WorldError as exc:
            raise ParameterError('world', str(exc)) from exc
        start = list(p.start_pose) or list(world.start_pose)
        if not world.is_free_disc(start[0], start[1], p.robot_radius_m):
            raise ParameterError('start_pose', f'{start} is not free for a robot of radius '
                                 f'{p.robot_radius_m} m in world {world.name}')
        robot = RobotBody(world, start, p.robot_radius_m, p.limits, p.wheel, p.slip,
                          seed=p.seed)
        scanner = Scanner(world, range_min_m=p.scan_range_min_m,
                          range_max_m=p.scan_range_max_m, noise_std_m=p.scan_noise_std_m,
                          dropout_prob=p.scan_dropout_prob,
                          glass_transmit_prob=p.glass_transmit_prob, seed=p.seed + 1)
        clock = SimClock(p.speed, p.start_time_s)
        people = None
        if p.people:
            try:
                people = People(world, p.people, seed=p.people_seed, avoid_xy=start[:2])
            except PeopleError as exc:
                raise ParameterError('people', str(exc)) from exc
        return Simulation(world, robot, scanner, clock, laser_mount=p.laser_mount,
                          people=people)

    def _start_plugins(self):
        """Start the device emulators asked for; a port that cannot be served is a bad value."""
        p = self.p
        if p.lidar_port > 0:
            try:
                self.sim.add_plugin(LdOemEmulator(host=p.lidar_host, port=p.lidar_port))
            except OSError as exc:
                raise ParameterError('lidar_port', f'the LD-OEM emulator cannot serve '
                                     f'{p.lidar_host}:{p.lidar_port}: {exc}') from exc
            self.get_logger().info(f'LD-OEM emulator on {p.lidar_host}:{p.lidar_port}')
        if p.base_port:
            try:
                self.sim.add_plugin(BaseFirmwareEmulator(link_path=p.base_port, key=self.key))
            except OSError as exc:
                raise ParameterError('base_port', f'the base emulator cannot link its pty at '
                                     f'{p.base_port}: {exc}') from exc
            self.get_logger().info(f'base firmware emulator linked at {p.base_port}')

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
        period = 1.0 / self.p.ground_truth_rate_hz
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
                if self.people_pub is not None:
                    self.people_pub.publish(conversions.people_markers(
                        t, self.sim.people_discs()))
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


main = main_for(SimNode, 'sim')

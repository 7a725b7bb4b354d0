"""`ros2 run aslam_tools record -o DIR [TOPIC ...|--all]`: record topics into a rosbag2 MCAP bag.

Raw CDR subscriptions (no deserialisation), each topic's type and QoS resolved from the ROS
graph when its first publisher appears (discovery is repeated, so late topics are recorded too).
Messages are stamped with the receive time of the node clock, so ``--ros-args -p
use_sim_time:=true`` records simulation time. SIGINT/SIGTERM stop discovery, take every message
DDS already delivered, write the queue out and finalise the bag (exit code 0). The open chunk
goes to disk at least every ``--flush-period`` s and metadata.yaml is kept current, so after a
SIGKILL the bag loses at most that last period; it is readable as is (play, report,
offline_slam salvage it) and ``reindex`` completes it.
"""

import argparse
import datetime
import signal
import sys
import threading
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from .conversions import message_class, offered_qos, to_rclpy_qos
from .core import qos_yaml
from .core.bag_writer import BagWriter, BagWriterError
from .core.recording import ThreadedBagRecorder, TopicSelector
from .core.schemas import message_definition

DRAIN_IDLE_S = 0.3       # after a stop signal, keep taking messages until DDS is quiet this long
DRAIN_MAX_S = 3.0


class Recorder(Node):
    """Subscribe (raw) to every selected topic and hand the bytes to a ThreadedBagRecorder."""

    def __init__(self, recorder, selector, discovery_period_s=0.1):
        super().__init__('aslam_recorder')
        self._recorder = recorder
        self._selector = selector
        self._subs = {}
        self._skipped = set()
        self.received = 0
        self._discover()
        # graph discovery runs on the steady clock: with use_sim_time and no /clock yet, a ROS
        # time timer would never fire
        self._timer = self.create_timer(discovery_period_s, self._discover,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not self._selector.wanted(topic):
                continue
            offers = offered_qos(self, topic)
            if not offers:
                continue               # only subscribers so far: type and QoS not yet known
            self._subscribe(topic, types, offers)

    def _subscribe(self, topic, types, offers):
        type_name = types[0]
        if len(types) > 1:
            self.get_logger().warning(f'{topic} has several types {types}; recording {type_name}')
        try:
            msg_type = message_class(type_name)
        except ImportError as exc:
            self.get_logger().error(f'not recording {topic}: type {type_name} not installed '
                                    f'({exc})')
            self._skipped.add(topic)
            return
        profile, warning = qos_yaml.subscription_profile(offers, topic)
        if warning:
            self.get_logger().warning(warning)
        self._recorder.add_topic(topic, type_name, message_definition(type_name), offers)
        self._subs[topic] = self.create_subscription(
            msg_type, topic, self._callback_for(topic), to_rclpy_qos(profile), raw=True)
        self.get_logger().info(f'recording {topic} [{type_name}] '
                               f'({profile.reliability}, {profile.durability})')

    def _callback_for(self, topic):
        clock = self.get_clock()
        record = self._recorder.record

        def callback(data, info):
            self.received += 1
            record(topic, clock.now().nanoseconds, data, info.get('source_timestamp'))
        return callback

    def stop_discovery(self):
        self._timer.cancel()


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='record', description='Record ROS topics into a rosbag2 bag (MCAP storage).')
    parser.add_argument('topics', nargs='*', help='topics to record')
    parser.add_argument('-o', '--output', help='bag directory to create '
                        '(default rosbag2_YYYY_MM_DD-HH_MM_SS)')
    parser.add_argument('-a', '--all', action='store_true', help='record every topic')
    parser.add_argument('-e', '--regex', default='', help='also record topics matching this')
    parser.add_argument('-x', '--exclude', default='', help='skip topics matching this')
    parser.add_argument('--include-hidden-topics', action='store_true',
                        help='with --all/--regex, also record hidden topics (/_action/...)')
    parser.add_argument('-s', '--storage', default='mcap', choices=['mcap'],
                        help='storage plugin (only mcap)')
    parser.add_argument('-b', '--max-bag-size', type=int, default=0,
                        help='split when a file reaches this many bytes (0 = off)')
    parser.add_argument('-d', '--max-bag-duration', type=float, default=0.0,
                        help='split when a file spans this many seconds (0 = off)')
    parser.add_argument('--compression', default='zstd', choices=['zstd', 'lz4', 'none'],
                        help='MCAP chunk compression (default zstd)')
    parser.add_argument('--custom-data', nargs='+', default=[], metavar='KEY=VALUE',
                        help='strings stored in metadata.yaml custom_data (e.g. world=...)')
    parser.add_argument('--flush-period', type=float, default=0.5, metavar='SEC',
                        help='write the open chunk to disk at least every SEC (bounds the loss '
                        'on a crash; 0 = only when a chunk is full, 1 MiB)')
    parser.add_argument('--discovery-period', type=float, default=0.1,
                        help='seconds between topic discovery passes')
    args = parser.parse_args(argv)
    if args.max_bag_size < 0 or args.max_bag_duration < 0:
        parser.error('--max-bag-size and --max-bag-duration must be >= 0')
    if not (args.flush_period == 0 or 0.01 <= args.flush_period <= 60.0):
        parser.error('--flush-period must be 0 or within [0.01, 60] s')
    if not 0.01 <= args.discovery_period <= 10.0:
        parser.error('--discovery-period must be within [0.01, 10] s')
    try:
        args.selector = TopicSelector(tuple(args.topics), args.all, args.include_hidden_topics,
                                      args.regex, args.exclude)
    except ValueError as exc:
        parser.error(str(exc))
    args.custom = {}
    for item in args.custom_data:
        key, sep, value = item.partition('=')
        if not sep or not key:
            parser.error(f'bad --custom-data {item!r}: expected KEY=VALUE')
        args.custom[key] = value
    if not args.output:
        args.output = datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    return args


def _drain(executor, node):
    """Take what DDS already delivered: spin until quiet for DRAIN_IDLE_S (at most DRAIN_MAX_S)."""
    start = last_activity = time.monotonic()
    seen = node.received
    while time.monotonic() - last_activity < DRAIN_IDLE_S and \
            time.monotonic() - start < DRAIN_MAX_S:
        executor.spin_once(timeout_sec=0.02)
        if node.received != seen:
            seen = node.received
            last_activity = time.monotonic()


def main(args=None):
    argv = sys.argv if args is None else args
    options = parse_args(remove_ros_args(argv)[1:])
    try:
        writer = BagWriter(options.output, max_bag_size_bytes=options.max_bag_size,
                           max_bag_duration_ns=int(options.max_bag_duration * 1e9),
                           compression=options.compression, custom_data=options.custom,
                           flush_period_s=options.flush_period)
    except BagWriterError as exc:
        print(f'record: {exc}', file=sys.stderr)
        return 2
    stop = threading.Event()

    def on_signal(signum, _frame):
        stop.set()
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    recorder = ThreadedBagRecorder(writer)
    executor = SingleThreadedExecutor()
    try:
        node = Recorder(recorder, options.selector, options.discovery_period)
        recorder._on_error = lambda text: node.get_logger().error(f'write failed: {text}')
        executor.add_node(node)
        node.get_logger().info(f'recording into {writer.path}')
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
        node.stop_discovery()
        _drain(executor, node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        finished = recorder.stop()
        if node is not None:
            counts = ', '.join(f'{t}: {n}' for t, n in sorted(recorder.stats.written.items()))
            node.get_logger().info(f'bag {writer.path} closed: {writer.message_count} messages '
                                   f'in {len(writer.files)} file(s) ({counts or "none"})')
            if recorder.stats.errors:
                node.get_logger().error(f'{recorder.stats.errors} messages could not be written')
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return 0 if finished and not recorder.stats.errors else 1


if __name__ == '__main__':
    sys.exit(main())

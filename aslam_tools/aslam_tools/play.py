"""`ros2 run aslam_tools play BAG [--rate R] [--loop] [--clock [HZ]] [--topics ..] [--remap a:=b]`.

Replays a rosbag2 bag (ours, or one from ``ros2 bag record -s mcap``) with the recorded QoS and
timing: publishers offer what the original publishers offered (latched topics stay latched),
messages go out as the recorded CDR bytes, each at its recorded receive time scaled by the rate.
``--clock`` publishes /clock (bag time) at HZ and just before every message, for nodes running
with use_sim_time. Late messages are published late, never dropped; the summary says how late.
A bag whose last MCAP has no footer (a killed recorder) plays what is on disk, after one
warning line saying how many messages were recovered.
"""

import argparse
import math
import signal
import sys
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from .conversions import message_class, to_rclpy_qos
from .core import qos_yaml
from .core.bag_reader import BagReader, BagReaderError
from .core.playback import PlaybackClock, PlaybackStats, parse_remaps

CLOCK_LEAD_S = 0.002       # /clock goes out this long before the message it announces


class Player(Node):
    """Publishers for the bag's topics (recorded QoS) and an optional /clock publisher."""

    def __init__(self, reader, topics, remaps, clock_hz):
        super().__init__('aslam_player')
        self.reader = reader
        self.publishers_by_topic = {}
        self.clock_pub = None
        if clock_hz > 0:
            self.clock_pub = self.create_publisher(
                Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        for name in topics:
            info = reader.topics[name]
            if self.clock_pub is not None and name == '/clock':
                self.get_logger().warning('bag has /clock; publishing generated /clock instead')
                continue
            try:
                msg_type = message_class(info.type_name)
            except ImportError as exc:
                self.get_logger().error(f'not playing {name}: type {info.type_name} is not '
                                        f'installed ({exc})')
                continue
            profile, warning = qos_yaml.playback_profile(list(info.offered_qos), name)
            if warning:
                self.get_logger().warning(warning)
            target = remaps.get(name, name)
            self.publishers_by_topic[name] = self.create_publisher(
                msg_type, target, to_rclpy_qos(profile))
            self.get_logger().info(f'{name} -> {target} [{info.type_name}] '
                                   f'({profile.reliability}, {profile.durability}, '
                                   f'depth {profile.depth})')

    def publish_clock(self, bag_ns):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 10**9)
        self.clock_pub.publish(msg)

    def wait_for_subscribers(self, timeout_s, stop):
        """Wait until every non-latched topic has a subscriber; return the topics still alone."""
        deadline = time.monotonic() + timeout_s
        lonely = list(self.publishers_by_topic)
        while lonely and time.monotonic() < deadline and not stop.is_set():
            lonely = [t for t, p in self.publishers_by_topic.items()
                      if p.get_subscription_count() == 0
                      and p.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL]
            stop.wait(0.05)
        return lonely

    def wait_for_acks(self, timeout_s):
        """Let reliable subscribers acknowledge the last messages before the publishers go."""
        deadline = time.monotonic() + timeout_s
        for pub in self.publishers_by_topic.values():
            left = max(0.0, deadline - time.monotonic())
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def play(player, options, stop):
    """Publish the bag's messages on schedule (looping if asked); return PlaybackStats."""
    reader = player.reader
    stats = PlaybackStats()
    topics = list(player.publishers_by_topic)
    start_ns = reader.start_ns + int(options.start_offset * 1e9)
    clock_period = 1.0 / options.clock if options.clock else 0.0
    while not stop.is_set():
        clock = PlaybackClock(options.rate, start_ns, time.monotonic())
        next_tick = clock.wall_start_s
        last_clock_ns = -1
        if player.clock_pub is not None:
            player.publish_clock(start_ns)
            last_clock_ns = start_ns
        for msg in reader.messages(topics, start_ns=start_ns):
            due = clock.wall_time_of(msg.log_time_ns)
            # /clock reaches the message's time CLOCK_LEAD_S before the message goes out, so a
            # use_sim_time subscriber has already seen that time when the message arrives.
            clock_due = due - CLOCK_LEAD_S if clock_period else math.inf
            while not stop.is_set():
                now = time.monotonic()
                if clock_period and next_tick <= min(now, clock_due):
                    tick_ns = clock.bag_time_at(next_tick)
                    if tick_ns > last_clock_ns:
                        player.publish_clock(tick_ns)
                        last_clock_ns = tick_ns
                    next_tick += clock_period
                    continue
                if now >= clock_due:
                    if msg.log_time_ns > last_clock_ns:
                        player.publish_clock(msg.log_time_ns)
                        last_clock_ns = msg.log_time_ns
                    clock_due = math.inf
                if now >= due:
                    break
                wake = min(due, next_tick, clock_due) if clock_period else due
                stop.wait(max(0.0, wake - now))
            if stop.is_set():
                break
            player.publishers_by_topic[msg.topic].publish(msg.data)
            stats.count(msg.topic, time.monotonic() - due)
        stats.loops += 1
        if not options.loop:
            break
    return stats


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='play', description='Replay a rosbag2 bag.')
    parser.add_argument('bag', help='bag directory (metadata.yaml) or one .mcap file')
    parser.add_argument('-r', '--rate', type=float, default=1.0, help='playback rate factor')
    parser.add_argument('-l', '--loop', action='store_true', help='play again and again')
    parser.add_argument('--clock', type=float, nargs='?', const=40.0, default=0.0,
                        metavar='HZ', help='publish /clock at HZ (default 40) and before each '
                        'message')
    parser.add_argument('--topics', nargs='+', default=None, help='only play these topics')
    parser.add_argument('--remap', '-m', nargs='+', default=[], metavar='FROM:=TO',
                        help='publish topic FROM on TO')
    parser.add_argument('--start-offset', type=float, default=0.0,
                        help='skip this many seconds from the start of the bag')
    parser.add_argument('-d', '--delay', type=float, default=0.0,
                        help='wait this many seconds before playing')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='SEC',
                        help='wait up to SEC for a subscriber on every volatile topic')
    parser.add_argument('--wait-for-all-acked', type=float, default=1000.0, metavar='MS',
                        help='at the end, wait up to MS for reliable subscribers to acknowledge '
                        '(0 = exit at once)')
    args = parser.parse_args(argv)
    if not args.rate > 0:
        parser.error('--rate must be > 0')
    if args.clock < 0 or args.delay < 0 or args.start_offset < 0 \
            or args.wait_for_subscribers < 0 or args.wait_for_all_acked < 0:
        parser.error('--clock, --delay, --start-offset, --wait-for-subscribers and '
                     '--wait-for-all-acked must be >= 0')
    try:
        args.remaps = parse_remaps(args.remap)
    except ValueError as exc:
        parser.error(str(exc))
    return args


def main(args=None):
    argv = sys.argv if args is None else args
    options = parse_args(remove_ros_args(argv)[1:])
    try:
        reader = BagReader(options.bag)
    except BagReaderError as exc:
        print(f'play: {exc}', file=sys.stderr)
        return 2
    if reader.salvage_note:
        print(f'play: warning: {reader.salvage_note}', file=sys.stderr, flush=True)
    topics = [t for t in reader.topics if options.topics is None or t in options.topics]
    missing = sorted(set(options.topics or ()) - set(reader.topics))
    if missing:
        print(f'play: topics not in the bag: {", ".join(missing)}', file=sys.stderr)
        return 2
    stop = threading.Event()

    def on_signal(signum, _frame):
        stop.set()
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    player = None
    code = 0
    try:
        player = Player(reader, topics, options.remaps, options.clock)
        if options.wait_for_subscribers:
            lonely = player.wait_for_subscribers(options.wait_for_subscribers, stop)
            if lonely:
                player.get_logger().warning(f'no subscriber yet on {", ".join(lonely)}')
        if options.delay:
            stop.wait(options.delay)
        player.get_logger().info(f'playing {reader.path} ({reader.message_count} messages, '
                                 f'{(reader.end_ns - reader.start_ns) * 1e-9:.1f} s) '
                                 f'at {options.rate:g}x')
        stats = play(player, options, stop)
        if options.wait_for_all_acked > 0:
            player.wait_for_acks(options.wait_for_all_acked / 1000.0)
        player.get_logger().info(
            f'published {stats.total} messages in {stats.loops} pass(es); latest '
            f'{stats.max_late_s * 1e3:.1f} ms late, {stats.late_over_10ms} over 10 ms')
    except BagReaderError as exc:
        print(f'play: {exc}', file=sys.stderr)
        code = 1
    except KeyboardInterrupt:
        pass
    finally:
        reader.close()
        if player is not None:
            player.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())

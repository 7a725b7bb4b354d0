"""Bags & Foxglove benchmark: recording without drops, bridge latency, 10x replay without drops.

    python bench/bench_bags.py [--record-s 15] [--replay-s 60] [--bridge-s 8]
    python bench/bench_bags.py --record-s 600     # the issue's 10-minute recording figure

1. record: 20 Hz full-resolution scans (2881 points, ranges + intensities), 1 Hz 1000x1000
   maps, 50 Hz TF (tf2_msgs/TFMessage if installed, else 50 Hz nav_msgs/Odometry), through the
   real `record` process. Baseline: a plain raw subscriber counting the same stream in this
   process (what DDS delivered).
2. bridge: added latency of foxglove_bridge = (WebSocket client receive - header stamp) minus
   (direct DDS subscriber receive - header stamp), for 20 Hz scans.
3. replay: a demo-like bag (scans, TF, odom, status, growing map) played by `play` at 1x and
   10x into a raw subscriber; drops = bag messages not received.
Each section runs the installed executables as separate processes on a private DDS domain.
"""

import argparse
import asyncio
import math
import os
import pathlib
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
# one private domain for this run, inherited by the child processes it starts
os.environ.setdefault('ASLAM_BENCH_DOMAIN', str(random.randint(200, 229)))
os.environ['ROS_DOMAIN_ID'] = os.environ['ASLAM_BENCH_DOMAIN']
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from geometry_msgs.msg import TransformStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

from aslam_tools.core.bag_reader import BagReader  # noqa: E402
from aslam_tools.core.bag_writer import BagWriter  # noqa: E402
from aslam_tools.core.foxglove_client import FoxgloveClient  # noqa: E402
from aslam_tools.core.qos_yaml import QosProfile  # noqa: E402
from aslam_tools.core.schemas import message_definition  # noqa: E402

try:
    from tf2_msgs.msg import TFMessage
except ImportError:          # the pip-only environment may lack tf2_msgs
    TFMessage = None

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def exe(package, name):
    return [sys.executable, str(ROOT / 'install' / package / 'lib' / package / name)]


def start(cmd, log):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def stop(proc, timeout=30):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    return proc.returncode


def scan_msg(n=2881):
    msg = LaserScan()
    msg.header.frame_id = 'laser'
    msg.angle_min, msg.angle_max = -math.pi, math.pi
    msg.angle_increment = 2 * math.pi / (n - 1)
    msg.range_max = 40.0
    msg.ranges = np.random.uniform(0.5, 30.0, n).astype(np.float32).tolist()
    msg.intensities = np.random.uniform(0, 255, n).astype(np.float32).tolist()
    return msg


def map_msg(side=1000):
    msg = OccupancyGrid()
    msg.header.frame_id = 'map'
    msg.info.width = msg.info.height = side
    msg.info.resolution = 0.05
    msg.data = np.random.choice(np.array([-1, 0, 100], np.int8), side * side).tobytes()
    return msg


def tf_msg():
    if TFMessage is None:
        return Odometry()
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = 'odom', 'base_link'
    t.transform.rotation.w = 1.0
    return TFMessage(transforms=[t])


class Counter:
    """Raw subscriber that counts messages (and keeps receive times) per topic."""

    def __init__(self, node, topics):
        self.counts = {t: 0 for t, _, _ in topics}
        self.first = {}
        self.subs = [node.create_subscription(cls, t, self._cb(t), qos, raw=True)
                     for t, cls, qos in topics]

    def _cb(self, topic):
        def cb(_data):
            self.counts[topic] += 1
            self.first.setdefault(topic, time.monotonic())
        return cb


def spin_in_thread(executor):
    stop_event = threading.Event()

    def run():
        while not stop_event.is_set():
            executor.spin_once(timeout_sec=0.05)
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return stop_event, thread


PROFILE = ROOT / 'aslam_tools' / 'config' / 'fastdds_large_messages.xml'


def count_only(seconds, out_path):
    """Child process: a plain raw subscriber counting /scan, /map, /tf (the baseline)."""
    rclpy.init()
    node = rclpy.create_node('bench_counter')
    counter = Counter(node, [('/scan', LaserScan, QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)),
        ('/map', OccupancyGrid, QoSProfile(depth=1000,
                                           durability=DurabilityPolicy.TRANSIENT_LOCAL)),
        ('/tf', TFMessage or Odometry, QoSProfile(depth=1000))])
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        pathlib.Path(out_path).write_text(repr(counter.counts))
    node.destroy_node()
    rclpy.try_shutdown()


def bench_record(node, executor, work, seconds):
    tf_type = TFMessage or Odometry
    topics = [('/scan', LaserScan, qos_profile_sensor_data), ('/map', OccupancyGrid, LATCHED),
              ('/tf', tf_type, QoSProfile(depth=100))]
    pubs = {t: node.create_publisher(cls, t, qos) for t, cls, qos in topics}
    log = open(work / 'record.log', 'wb')
    rec = start(exe('aslam_tools', 'record') + ['-o', str(work / 'rec'), '/scan', '/map', '/tf'],
                log)
    counter = start([sys.executable, __file__, '--count-only', str(seconds + 12),
                     str(work / 'counts.txt')], log)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not all(p.get_subscription_count() >= 2
                                                  for p in pubs.values()):
        time.sleep(0.05)
    time.sleep(0.5)
    scan, grid, tf = scan_msg(), map_msg(), tf_msg()
    sent = dict.fromkeys(pubs, 0)
    t0 = time.monotonic()
    tick = 0                              # 50 Hz tick: TF every tick, scans at 20 Hz, map 1 Hz
    while time.monotonic() - t0 < seconds:
        now = node.get_clock().now().to_msg()
        if TFMessage is not None:
            tf.transforms[0].header.stamp = now
        else:
            tf.header.stamp = now
        pubs['/tf'].publish(tf)
        sent['/tf'] += 1
        if (tick * 20) // 50 != ((tick - 1) * 20) // 50:   # 20 Hz from the 50 Hz tick
            scan.header.stamp = now
            pubs['/scan'].publish(scan)
            sent['/scan'] += 1
        if tick % 50 == 0:
            grid.header.stamp = now
            pubs['/map'].publish(grid)
            sent['/map'] += 1
        tick += 1
        time.sleep(max(0.0, t0 + tick * 0.02 - time.monotonic()))
    time.sleep(1.0)
    code = stop(rec, timeout=120)
    stop(counter)
    log.close()
    counts = eval((work / 'counts.txt').read_text()) if (work / 'counts.txt').exists() else {}
    with BagReader(work / 'rec') as bag:
        recorded = {t: bag.topics[t].message_count if t in bag.topics else 0 for t in pubs}
        size_mb = sum(f.stat().st_size for f in (work / 'rec').glob('*.mcap')) / 1e6
    for pub in pubs.values():
        node.destroy_publisher(pub)
    rows = []
    for t in pubs:
        rows.append((f'record {t}', sent[t], counts.get(t, '?'), recorded[t],
                     sent[t] - recorded[t]))
    return rows, code, size_mb


def bench_bridge(node, executor, work, seconds):
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    log = open(work / 'bridge.log', 'wb')
    bridge = start(exe('aslam_tools', 'foxglove_bridge') + [
        '--ros-args', '-p', f'port:={port}', '-p', 'discovery_period_s:=0.2'], log)
    pub = node.create_publisher(LaserScan, '/scan', qos_profile_sensor_data)
    direct = []

    def on_scan(data):
        msg = deserialize_message(data, LaserScan)
        direct.append(time.time() - (msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9))
    sub = node.create_subscription(LaserScan, '/scan', on_scan, qos_profile_sensor_data,
                                   raw=True)
    scan = scan_msg()
    via_bridge = []
    stop_pub = threading.Event()

    def publish():
        while not stop_pub.is_set():
            now = time.time()
            scan.header.stamp.sec, scan.header.stamp.nanosec = int(now), int((now % 1) * 1e9)
            pub.publish(scan)
            time.sleep(0.05)
    thread = threading.Thread(target=publish, daemon=True)
    thread.start()

    async def client():
        async with FoxgloveClient(f'ws://127.0.0.1:{port}') as c:
            await c.subscribe(['/scan'], 30)
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                m = await c.next_message(10)
                msg = deserialize_message(m.payload, LaserScan)
                via_bridge.append(m.received_s - (msg.header.stamp.sec
                                                  + msg.header.stamp.nanosec * 1e-9))
    try:
        asyncio.run(client())
    finally:
        stop_pub.set()
        thread.join(5)
        stop(bridge)
        log.close()
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)
    d = np.array(direct[5:]) * 1e3
    b = np.array(via_bridge[5:]) * 1e3
    return [('bridge latency direct DDS [ms]', np.median(d), np.percentile(d, 95), len(d)),
            ('bridge latency via WebSocket [ms]', np.median(b), np.percentile(b, 95), len(b)),
            ('bridge added latency [ms]', np.median(b) - np.median(d),
             np.percentile(b, 95) - np.percentile(d, 95), len(b))]


def write_demo_bag(path, seconds):
    """Demo-like traffic: 5 Hz 720-beam scans, 20 Hz TF, 2 Hz odom, 1 Hz status and map."""
    tf_type = 'tf2_msgs/msg/TFMessage' if TFMessage is not None else 'nav_msgs/msg/Odometry'
    scan = serialize_message(scan_msg(720))
    tf = serialize_message(tf_msg())
    odom = serialize_message(Odometry())
    grid = serialize_message(map_msg(400))
    status = serialize_message(Odometry())
    streams = [('/scan', 'sensor_msgs/msg/LaserScan', 5, scan, [QosProfile(
                   reliability='best_effort', depth=5)]),
               ('/tf', tf_type, 20, tf, [QosProfile(depth=100)]),
               ('/odom', 'nav_msgs/msg/Odometry', 2, odom, [QosProfile()]),
               ('/exploration/status_bench', 'nav_msgs/msg/Odometry', 1, status, [QosProfile()]),
               ('/map', 'nav_msgs/msg/OccupancyGrid', 1, grid, [QosProfile(
                   depth=1, durability='transient_local')])]
    events = []
    for topic, _, hz, data, _ in streams:
        events += [(int(1e9 + k * 1e9 / hz), topic, data) for k in range(int(seconds * hz))]
    events.sort(key=lambda e: e[0])
    with BagWriter(path) as w:
        for topic, type_name, _, _, qos in streams:
            w.add_topic(topic, type_name, message_definition(type_name), qos)
        for t, topic, data in events:
            w.write(topic, t, data)
    return {topic: int(seconds * hz) for topic, _, hz, _, _ in streams}


def bench_replay(node, work, seconds):
    expected = write_demo_bag(work / 'demo', seconds)
    tf_type = TFMessage or Odometry
    deep = QoSProfile(depth=1000)
    topics = [('/scan', LaserScan,
               QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)),
              ('/tf', tf_type, deep), ('/odom', Odometry, deep),
              ('/exploration/status_bench', Odometry, deep), ('/map', OccupancyGrid, deep)]
    rows = []
    for rate, offset in ((1.0, seconds - 3.0), (10.0, 0.0)):
        counter = Counter(node, topics)
        log = open(work / f'play_{rate:g}.log', 'wb')
        t0 = time.monotonic()
        player = start(exe('aslam_tools', 'play') + [
            str(work / 'demo'), '--rate', str(rate), '--start-offset', str(max(0.0, offset)),
            '--wait-for-subscribers', '20'], log)
        player.wait(180)
        wall = time.monotonic() - t0
        log.close()
        time.sleep(0.5)
        span = seconds - max(0.0, offset)
        want = {t: n if offset <= 0 else int(round(n * span / seconds))
                for t, n in expected.items()}
        got = sum(counter.counts.values())
        summary = (work / f'play_{rate:g}.log').read_text().strip().splitlines()[-1:]
        note = summary[0].split('; ')[-1] if summary else ''
        rows.append((f'replay {span:.0f} s bag at {rate:g}x', sum(want.values()), got,
                     sum(want.values()) - got, f'{wall:.1f} s wall; {note}'))
        for sub in counter.subs:
            node.destroy_subscription(sub)
    return rows


def record_child(seconds, out_path):
    """Child process: the recording section under this process's Fast DDS configuration."""
    rclpy.init()
    node = rclpy.create_node('bench_bags_record')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop_event, thread = spin_in_thread(executor)
    work = pathlib.Path(tempfile.mkdtemp(prefix='bench_bags_rec_'))
    try:
        result = bench_record(node, executor, work, seconds)
    finally:
        stop_event.set()
        thread.join(5)
        node.destroy_node()
        rclpy.try_shutdown()
    pathlib.Path(out_path).write_text(repr(result))


def run_record(seconds, profile, work):
    env = os.environ.copy()
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    if profile:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    out = work / f'record_{bool(profile)}.txt'
    subprocess.run([sys.executable, __file__, '--record-only', str(seconds), str(out)], env=env,
                   timeout=seconds + 120, check=False)
    rows, code, size_mb = eval(out.read_text())
    label = 'large-message profile' if profile else 'Fast DDS defaults'
    return [(f'{row[0]} ({label})', *row[1:]) for row in rows], code, size_mb


def main():
    if len(sys.argv) == 4 and sys.argv[1] == '--count-only':
        return count_only(float(sys.argv[2]), sys.argv[3])
    if len(sys.argv) == 4 and sys.argv[1] == '--record-only':
        return record_child(float(sys.argv[2]), sys.argv[3])
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--record-s', type=float, default=6.0)
    parser.add_argument('--replay-s', type=float, default=40.0)
    parser.add_argument('--bridge-s', type=float, default=5.0)
    parser.add_argument('--compare-defaults', action='store_true',
                        help='also record once with Fast DDS defaults (drops best-effort scans '
                        'while 1 MB maps are sent)')
    args = parser.parse_args()
    work = pathlib.Path(tempfile.mkdtemp(prefix='bench_bags_'))
    rec_rows, codes, sizes = [], [], []
    for profile in ((False, True) if args.compare_defaults else (True,)):
        rows, code, size_mb = run_record(args.record_s, profile, work)
        rec_rows += rows
        codes.append(code)
        sizes.append(size_mb)
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    rclpy.init()
    node = rclpy.create_node('bench_bags')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop_event, thread = spin_in_thread(executor)
    try:
        bridge_rows = bench_bridge(node, executor, work, args.bridge_s)
        replay_rows = bench_replay(node, work, args.replay_s)
    finally:
        stop_event.set()
        thread.join(5)
        node.destroy_node()
        rclpy.try_shutdown()
    tf_note = '' if TFMessage is not None else ' (tf2_msgs missing: /tf carries Odometry)'
    print(f'\n## bench_bags: record {args.record_s:g} s{tf_note}; bag '
          f'{" / ".join(f"{x:.1f}" for x in sizes)} MB; recorder exit {codes}')
    print('| case | sent | baseline: plain subscriber process got | recorded | dropped |')
    print('|---|---:|---:|---:|---:|')
    for row in rec_rows:
        print('| {} | {} | {} | {} | {} |'.format(*row))
    print('\n| case | median | p95 | samples |')
    print('|---|---:|---:|---:|')
    for name, med, p95, n in bridge_rows:
        print(f'| {name} | {med:.1f} | {p95:.1f} | {n} |')
    print('\n| case | in bag | received | dropped | notes |')
    print('|---|---:|---:|---:|---|')
    for row in replay_rows:
        print('| {} | {} | {} | {} | {} |'.format(*row))
    from results import write as write_results
    rows = [{'table': '1. record', 'case': c, 'sent': s, 'plain subscriber got': g,
             'recorded': r, 'dropped': d} for c, s, g, r, d in rec_rows]
    rows += [{'table': '2. Foxglove bridge', 'case': name, 'median': round(float(med), 1),
              'p95': round(float(p95), 1), 'samples': n} for name, med, p95, n in bridge_rows]
    rows += [{'table': '3. replay', 'case': c, 'in bag': b, 'received': g, 'dropped': d,
              'notes': note} for c, b, g, d, note in replay_rows]
    write_results('bench_bags', rows,
                  baseline={'record': 'a plain raw subscriber process counting the same stream',
                            'bridge': 'a direct DDS subscriber (added latency = difference)'},
                  notes=f'record {args.record_s:g} s{tf_note}; bag '
                        f'{" / ".join(f"{x:.1f}" for x in sizes)} MB; recorder exit {codes}.')


if __name__ == '__main__':
    main()

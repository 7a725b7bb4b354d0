"""Recording loss on SIGKILL: messages published vs on disk, with and without the timed flush.

    python bench/bench_record_loss.py [--kills 2,4,7,10,14]

A realistic topic mix is published from this process with real rclpy publishers, all
reliable: /scan at the LD-OEM's default 10 Hz (1440 points, ranges + intensities), /odom and
/tf at 50 Hz, a latched 400 x 400 /map every 2 s. The real `record` process records it and
is killed with SIGKILL after each of the given times, counted after a 2 s warm-up of
publishing (each message carries its number).
For each kill the table gives the messages published, those the salvage reader recovers,
those left after `reindex`, those lost at the end (published after the last one of their
topic that reached the disk) and the loss window: how long before the kill the first of
those was published. Baseline, same run: `record --flush-period 0` (chunks written only when
they reach 1 MiB, as before the timed flush existed).
"""

import argparse
import os
import pathlib
import random
import signal
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
# a private DDS domain per kill: a killed recorder's readers stay matched (until their lease
# runs out) and would slow the next run's reliable publishers
os.environ.setdefault('ASLAM_BENCH_DOMAIN', str(random.randint(200, 219)))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from geometry_msgs.msg import TransformStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from results import write  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from aslam_tools import reindex  # noqa: E402
from aslam_tools.core.bag_reader import BagReader  # noqa: E402

RATES_HZ = {'/scan': 10, '/odom': 50, '/tf': 50, '/map': 0.5}
TYPES = {'/scan': LaserScan, '/odom': Odometry, '/tf': TFMessage, '/map': OccupancyGrid}
TICK_HZ = 50
SETTLE_S = 1.0
WARMUP_S = 2.0     # published before the kill clock starts: record has finished starting up


def number(topic, msg, i):
    """Write message number i into a field each type has (read back by numbered())."""
    if topic == '/scan':
        msg.intensities[0] = float(i)
    elif topic == '/odom':
        msg.pose.covariance[0] = float(i)
    elif topic == '/tf':
        msg.transforms[0].transform.translation.x = float(i)
    else:
        msg.info.origin.position.x = float(i)


def numbered(topic, data):
    msg = deserialize_message(data, TYPES[topic])
    if topic == '/scan':
        return int(msg.intensities[0])
    if topic == '/odom':
        return int(msg.pose.covariance[0])
    if topic == '/tf':
        return int(msg.transforms[0].transform.translation.x)
    return int(msg.info.origin.position.x)


def exe(package, name):
    return [sys.executable, str(ROOT / 'install' / package / 'lib' / package / name)]


def scan_msg(n=1440):
    msg = LaserScan()
    msg.header.frame_id = 'laser'
    msg.angle_min, msg.angle_increment = -np.pi, 2 * np.pi / n
    msg.range_max = 40.0
    msg.ranges = np.random.uniform(0.5, 30.0, n).astype(np.float32).tolist()
    msg.intensities = np.random.uniform(0, 255, n).astype(np.float32).tolist()
    return msg


def map_msg(side=400):
    msg = OccupancyGrid()
    msg.header.frame_id = 'map'
    msg.info.width = msg.info.height = side
    msg.info.resolution = 0.05
    msg.data = np.random.choice(np.array([-1, 0, 100], np.int8), side * side).tolist()
    return msg


def tf_msg():
    tf = TransformStamped()
    tf.header.frame_id, tf.child_frame_id = 'odom', 'base_link'
    tf.transform.rotation.w = 1.0
    return TFMessage(transforms=[tf])


def record_until_kill(domain, msgs, kill_s, flush_period, out):
    """Publish the mix into a `record` process, SIGKILL it after kill_s; return send times."""
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('bench_record_loss', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    reliable = QoSProfile(depth=100)
    pubs = {'/scan': node.create_publisher(LaserScan, '/scan', reliable),
            '/odom': node.create_publisher(Odometry, '/odom', reliable),
            '/tf': node.create_publisher(TFMessage, '/tf', reliable),
            '/map': node.create_publisher(OccupancyGrid, '/map', latched)}
    try:
        return _publish_and_kill(executor, pubs, msgs, kill_s, flush_period, out, domain)
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


def _publish_and_kill(executor, pubs, msgs, kill_s, flush_period, out, domain):
    log = open(out.parent / f'{out.name}.log', 'wb')
    proc = subprocess.Popen(exe('aslam_tools', 'record') + [
        '-o', str(out), *RATES_HZ, '--flush-period', str(flush_period)],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        env=dict(os.environ, ROS_DOMAIN_ID=str(domain)))
    deadline = time.monotonic() + 60
    while not all(p.get_subscription_count() for p in pubs.values()):
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise RuntimeError(f'record did not subscribe: {(out.parent / out.name).name}.log')
    settle = time.monotonic() + SETTLE_S        # both sides matched: no discovery-time drops
    while time.monotonic() < settle:
        executor.spin_once(timeout_sec=0.05)
    kill_s += WARMUP_S
    sent = {t: [] for t in RATES_HZ}
    start = time.monotonic()
    tick = 0
    while time.monotonic() - start < kill_s:
        time.sleep(max(0.0, start + tick / TICK_HZ - time.monotonic()))
        for topic, hz in RATES_HZ.items():
            if tick % round(TICK_HZ / hz) == 0:
                msg = msgs[topic]
                number(topic, msg, len(sent[topic]))
                pubs[topic].publish(msg)
                sent[topic].append(time.time())
        tick += 1
    killed_at = time.time()
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(10)
    log.close()
    return sent, killed_at


def measure(sent, killed_at, bag):
    """Return published, salvaged, after reindex, lost at the end, dropped earlier, window s.

    Lost at the end: published after the last message of its topic that reached the disk
    (what the kill cost). Dropped earlier: missing before that point (never delivered by DDS,
    a latched /map sample renewed, ...), not a recording loss. Loss window: kill time minus
    the publish time of the first message lost at the end.
    """
    with BagReader(bag) as reader:
        got = {t: {numbered(m.topic, m.data) for m in reader.messages([t])}
               if t in reader.topics else set() for t in sent}
    lost_end, dropped, first_lost = 0, 0, []
    for topic, times in sent.items():
        last = max(got[topic], default=-1)
        dropped += sum(1 for i in range(last + 1) if i not in got[topic])
        lost_end += len(times) - (last + 1)
        if last + 1 < len(times):
            first_lost.append(times[last + 1])
    window = killed_at - min(first_lost) if first_lost else 0.0
    reindex.reindex(bag, progress=lambda _line: None)
    with BagReader(bag) as reader:
        after = reader.message_count
        assert not reader.salvage_note
    salvaged = sum(len(v) for v in got.values())
    return sum(map(len, sent.values())), salvaged, after, lost_end, dropped, window


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--kills', default='2,4,7,10,14',
                        help='seconds after the warm-up at which record is killed')
    args = parser.parse_args()
    kills = [float(k) for k in args.kills.split(',')]
    msgs = {'/scan': scan_msg(), '/odom': Odometry(), '/tf': tf_msg(), '/map': map_msg()}
    rows = []
    work = pathlib.Path(tempfile.mkdtemp(prefix='bench_record_loss_'))
    domain = int(os.environ['ASLAM_BENCH_DOMAIN'])
    for mode, period in (('timed flush 0.5 s (default)', 0.5), ('size only (baseline)', 0)):
        for kill_s in kills:
            bag = work / f'{"timed" if period else "size"}_{len(rows)}'
            sent, killed_at = record_until_kill(domain + len(rows), msgs, kill_s, period, bag)
            published, salvaged, after, lost, dropped, window = measure(sent, killed_at, bag)
            rows.append({'flush': mode, 'kill_s': kill_s, 'published': published,
                         'salvaged': salvaged, 'after_reindex': after, 'lost': lost,
                         'lost_pct': round(100.0 * lost / published, 1),
                         'loss_window_s': round(window, 2), 'dropped_before': dropped})
            print(rows[-1], flush=True)
    print()
    print(f'{"flush":30} {"kill s":>6} {"sent":>6} {"salvaged":>8} {"reindexed":>9} '
          f'{"lost":>5} {"lost %":>6} {"window s":>8} {"dropped":>7}')
    for r in rows:
        print(f'{r["flush"]:30} {r["kill_s"]:6.1f} {r["published"]:6d} {r["salvaged"]:8d} '
              f'{r["after_reindex"]:9d} {r["lost"]:5d} {r["lost_pct"]:6.1f} '
              f'{r["loss_window_s"]:8.2f} {r["dropped_before"]:7d}')
    timed = [r for r in rows if r['flush'].startswith('timed')]
    base = [r for r in rows if not r['flush'].startswith('timed')]
    baseline = {'flush': 'record --flush-period 0: chunks written only at 1 MiB',
                'max_loss_window_s': max(r['loss_window_s'] for r in base),
                'max_lost_pct': max(r['lost_pct'] for r in base)}
    notes = (f'SIGKILL of `record` at {args.kills} s after a {WARMUP_S:g} s warm-up; '
             f'load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; timed flush: '
             f'worst loss window {max(r["loss_window_s"] for r in timed):.2f} s (target <= 1 s), '
             f'worst {max(r["lost_pct"] for r in timed):.1f} % of the messages; size-only flush: '
             f'{baseline["max_loss_window_s"]:.2f} s, {baseline["max_lost_pct"]:.1f} %. '
             'Lost = published after the last message of its topic on disk; loss window = '
             'kill time - publish time of the first of those; dropped = missing before that '
             '(not delivered by DDS, not a recording loss). reindex keeps every salvaged '
             'message.')
    write('bench_record_loss', rows, baseline, notes)
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""record -> play round trip over real DDS: same bytes, order and timestamps for every message.

The recorder stores the CDR bytes as they came off the wire (padding bytes included, which the
sender's serializer leaves undefined), so a live message is compared with what the test sent by
value, and the replayed bytes with the live bytes exactly.
"""

import math
import os
import signal
import sys
import time

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from aslam_testing import NodeProcess, wait_for
from aslam_tools.core.bag_reader import BagReader

N_SCANS, N_ODOM = 40, 20
TOPICS = ['/scan', '/odom', '/map']


def _scan(i):
    msg = LaserScan()
    msg.header.frame_id = 'laser'
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1000 + i, 123 * i
    msg.angle_min, msg.angle_increment = -math.pi, math.pi / 360
    msg.range_max = 40.0
    msg.ranges = [2.0 + 0.01 * ((i * 7 + k) % 100) for k in range(720)]
    return msg


def _odom(i):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    msg.header.stamp.sec = 2000 + i
    msg.pose.pose.position.x = 0.01 * i
    return msg


def _map():
    msg = OccupancyGrid()
    msg.header.frame_id = 'map'
    msg.info.width, msg.info.height, msg.info.resolution = 40, 30, 0.05
    msg.data = [(-1, 0, 100)[k % 3] for k in range(1200)]
    return msg


class _Node(NodeProcess):
    """NodeProcess whose output() still works after stop() closed the log."""

    def output(self):
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')


@pytest.fixture
def launch(tmp_path, ros_domain):
    """Start installed executables on the test's domain; stop them and show their logs after."""
    started = []

    def _launch(package, name, params=None, args=()):
        started.append(_Node(package, name, params, args, log_dir=tmp_path))
        return started[-1]
    yield _launch
    for node in reversed(started):
        node.stop()
        sys.stdout.write(f'\n----- {node.name} -----\n{node.output()[-4000:]}')


def _key(topic, msg):
    """Identify a test message by value (float32 fields compared as float32)."""
    stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id)
    if topic == '/scan':
        return topic, stamp, np.asarray(msg.ranges, np.float32).tobytes()
    if topic == '/odom':
        return topic, stamp, msg.pose.pose.position.x
    return topic, stamp, (msg.info.width, msg.info.height), bytes(np.asarray(msg.data, np.int8))


@pytest.fixture
def ros(rclpy_context):
    node = rclpy.create_node('bag_test', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()


def _spin(executor):
    return lambda period: executor.spin_once(timeout_sec=period)


def test_record_play_round_trip(ros, launch, tmp_path):
    node, executor = ros
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    scan_pub = node.create_publisher(LaserScan, '/scan', qos_profile_sensor_data)
    odom_pub = node.create_publisher(Odometry, '/odom', 10)
    map_pub = node.create_publisher(OccupancyGrid, '/map', latched)
    map_pub.publish(_map())                 # before the recorder exists: latched pickup

    rec1 = launch('aslam_tools', 'record', args=['-o', str(tmp_path / 'live'), *TOPICS])
    assert wait_for(lambda: scan_pub.get_subscription_count() and
                    odom_pub.get_subscription_count() and map_pub.get_subscription_count(),
                    30, spin=_spin(executor)), rec1.output()
    time.sleep(0.5)                         # the latched map reaches the recorder
    sent, sent_ns = [], []
    for i in range(N_SCANS):
        for topic, pub, msg in (('/scan', scan_pub, _scan(i)), ('/odom', odom_pub, _odom(i))):
            if topic == '/odom' and not i % 2:
                continue
            sent_ns.append(time.time_ns())
            pub.publish(msg)
            sent.append((topic, msg))
            time.sleep(0.012)
    time.sleep(0.5)
    assert rec1.stop() == 0, rec1.output()

    with BagReader(tmp_path / 'live') as live:
        recorded = [(m.topic, m.data, m.log_time_ns) for m in live.messages()]
        assert live.topics['/map'].offered_qos[0].durability == 'transient_local'
        assert live.topics['/scan'].offered_qos[0].reliability == 'best_effort'
    types = {'/scan': LaserScan, '/odom': Odometry, '/map': OccupancyGrid}
    keys = [_key(t, deserialize_message(d, types[t])) for t, d, _ in recorded]
    # the latched map, picked up from the publisher's history. A historical sample can come
    # again when DDS renews the reader's match (a CI run failed an exact one-map check, with a
    # map recorded; the message shows how many and which): at least one, and every one the map
    maps = [k for k in keys if k[0] == '/map']
    assert maps and all(k == _key('/map', _map()) for k in maps), (len(maps), maps[:2])
    expected = [_key(t, m) for t, m in sent]
    for topic in ('/scan', '/odom'):        # every live message of each topic, in order
        assert [k for k in keys if k[0] == topic] == [k for k in expected if k[0] == topic]
    # stamped with the receive time (system clock here): after the send, and soon after it
    delays_ms = sorted((rec[2] - sent_ns[expected.index(key)]) / 1e6
                       for rec, key in zip(recorded, keys) if key[0] != '/map')
    assert delays_ms[0] >= 0 and delays_ms[len(delays_ms) // 2] < 20, delays_ms

    # Replay with /clock into a recorder running on simulation time: it must see the same
    # bytes in the same order, stamped (from /clock) with the times recorded live.
    for pub in (scan_pub, odom_pub, map_pub):
        node.destroy_publisher(pub)
    rec2 = launch('aslam_tools', 'record', {'use_sim_time': True},
                  args=['-o', str(tmp_path / 'replay'), *TOPICS])
    time.sleep(1.0)
    player = launch('aslam_tools', 'play', args=[str(tmp_path / 'live'), '--clock', '100',
                                                 '--wait-for-subscribers', '20'])
    assert wait_for(lambda: not player.alive(), 40), player.output()
    assert player.proc.returncode == 0, player.output()
    assert f'published {len(recorded)} messages' in player.output()
    time.sleep(0.5)
    assert rec2.stop() == 0, rec2.output()
    with BagReader(tmp_path / 'replay') as replay:
        replayed = [(m.topic, m.data, m.log_time_ns) for m in replay.messages()]
        assert replay.topics['/map'].offered_qos[0].durability == 'transient_local'
    def of(records, topic):
        return [r for r in records if r[0] == topic]
    for topic in ('/scan', '/odom'):        # byte for byte, per topic
        assert [r[1] for r in of(replayed, topic)] == [r[1] for r in of(recorded, topic)]
    # the map: at least one copy, each the recorded map (a latched sample may come twice)
    assert of(replayed, '/map') and {r[1] for r in of(replayed, '/map')} == \
        {r[1] for r in of(recorded, '/map')}
    # each replayed message against the live one it copies (per topic, in order)
    live_time = {id(a): b[2] for topic in TOPICS
                 for a, b in zip(of(replayed, topic), of(recorded, topic))}
    paired = [r for r in replayed if id(r) in live_time]
    assert len(paired) >= len(recorded) - len(of(recorded, '/map')) + 1
    errors_ms = sorted(abs(r[2] - live_time[id(r)]) / 1e6 for r in paired)
    # a message that overtakes its /clock in the recorder is stamped with the previous tick
    exact = sum(e < 0.001 for e in errors_ms) / len(errors_ms)
    # (most are exact; under CPU load fewer, never further off than a few /clock ticks)
    assert exact >= 0.5 and errors_ms[-1] < 60.0, errors_ms
    # across topics the replay keeps the recorded order: no message replayed after one that was
    # recorded more than the stamp tolerance later (two topics' messages a few ms apart may swap
    # in the recorder's executor under CPU load; the player sends them in recorded order)
    latest, overtaken_ns = 0, 0
    for r in paired:
        overtaken_ns = max(overtaken_ns, latest - live_time[id(r)])
        latest = max(latest, live_time[id(r)])
    assert overtaken_ns < 60e6, overtaken_ns / 1e6


def test_play_rejects_missing_bag_and_bad_rate(launch, tmp_path):
    missing = launch('aslam_tools', 'play', args=[str(tmp_path / 'nope')])
    assert wait_for(lambda: not missing.alive(), 20)
    assert missing.proc.returncode == 2 and 'does not exist' in missing.output()
    bad = launch('aslam_tools', 'play', args=[str(tmp_path), '--rate', '0'])
    assert wait_for(lambda: not bad.alive(), 20)
    assert bad.proc.returncode == 2 and '--rate' in bad.output()


def test_sigint_mid_record_keeps_every_message_and_valid_crcs(ros, launch, tmp_path):
    node, executor = ros
    pub = node.create_publisher(String, '/chatter', QoSProfile(depth=1000))
    rec = launch('aslam_tools', 'record', args=['-o', str(tmp_path / 'cut'), '/chatter',
                                                '--max-bag-size', '150000'])
    assert wait_for(lambda: pub.get_subscription_count(), 30, spin=_spin(executor)), \
        rec.output()
    filler = 'x' * 2000
    for i in range(400):                    # ~2 s at 200 Hz, 2 kB each: several split files
        pub.publish(String(data=f'{i:06d}{filler}'))
        time.sleep(0.005)
    os.killpg(rec.proc.pid, signal.SIGINT)  # right after the last publish, no grace period
    rec.proc.wait(30)
    assert rec.proc.returncode == 0, rec.output()
    files = sorted((tmp_path / 'cut').glob('*.mcap'))
    assert len(files) >= 3
    seen = []
    for path in files:
        with open(path, 'rb') as f:         # every record's CRC, linearly
            assert list(StreamReader(f, validate_crcs=True, skip_magic=False).records)
        with open(path, 'rb') as f:
            reader = make_reader(f, validate_crcs=True)
            messages = list(reader.iter_messages())
            assert reader.get_summary().statistics.message_count == len(messages)
            seen += [deserialize_message(m.data, String).data[:6] for _, _, m in messages]
    assert seen == [f'{i:06d}' for i in range(400)]
    with BagReader(tmp_path / 'cut') as bag:
        assert bag.message_count == 400

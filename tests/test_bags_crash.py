"""SIGKILL of a real `record` process (real DDS): bounded loss, and a bag every tool reads.

A publisher sends /scan (10 Hz) and /odom (50 Hz), both reliable, each message numbered; the
recorder is killed with SIGKILL at a time that varies from run to run (3-5 s, printed). What
reached the disk must be the messages up to some point, per topic, in order, and everything
published after that point must have been published within the last second before the kill.
play, offline_slam and report then read the bag as it is (one warning line each), and reindex
makes it complete.
"""

import math
import os
import random
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import LaserScan
import yaml

from aslam_testing import executable, wait_for
from aslam_tools.core.bag_reader import BagReader

SCAN_HZ, ODOM_HZ = 10, 50
LOSS_WINDOW_S = 1.0
TYPES = {'/scan': LaserScan, '/odom': Odometry}


def _scan(i, t):
    msg = LaserScan()
    msg.header.frame_id = 'laser'
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
    msg.angle_min, msg.angle_increment = -math.pi, 2 * math.pi / 360
    msg.range_min, msg.range_max = 0.1, 20.0
    # a 4 m x 3 m room seen from its centre: a scene scan matching can lock on
    msg.ranges = [min(2.0 / max(abs(math.cos(a)), 1e-3), 1.5 / max(abs(math.sin(a)), 1e-3))
                  for a in (-math.pi + k * msg.angle_increment for k in range(360))]
    msg.intensities = [float(i)] * 1                     # the message number
    return msg


def _odom(i, t):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
    msg.pose.pose.orientation.w = 1.0
    msg.pose.covariance[0] = float(i)                   # the message number
    return msg


def _number(topic, data):
    msg = deserialize_message(data, TYPES[topic])
    return int(msg.intensities[0]) if topic == '/scan' else int(msg.pose.covariance[0])


@pytest.fixture
def ros(rclpy_context):
    node = rclpy.create_node('crash_test', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()


def _run(package, name, *args, timeout=180):
    return subprocess.run([sys.executable, str(executable(package, name)), *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def _sigkill(proc):
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(10)


def test_sigkill_mid_record_loses_at_most_the_last_second(ros, launch, tmp_path):
    node, executor = ros
    kill_after_s = random.Random().uniform(3.0, 5.0)
    print(f'killing record {kill_after_s:.2f} s after the first message')
    qos = QoSProfile(depth=200)
    pubs = {'/scan': node.create_publisher(LaserScan, '/scan', qos),
            '/odom': node.create_publisher(Odometry, '/odom', qos)}
    bag = tmp_path / 'bag'
    rec = launch('aslam_tools', 'record', args=['-o', str(bag), '/scan', '/odom'])
    assert wait_for(lambda: all(p.get_subscription_count() for p in pubs.values()), 30,
                    spin=lambda s: executor.spin_once(timeout_sec=s)), rec.output()
    sent = {'/scan': [], '/odom': []}             # publish wall times, by message number
    start = time.monotonic()
    tick = 0
    while time.monotonic() - start < kill_after_s:
        due = start + tick / ODOM_HZ
        time.sleep(max(0.0, due - time.monotonic()))
        now = time.time()
        if tick % (ODOM_HZ // SCAN_HZ) == 0:
            pubs['/scan'].publish(_scan(len(sent['/scan']), now))
            sent['/scan'].append(now)
        pubs['/odom'].publish(_odom(len(sent['/odom']), now))
        sent['/odom'].append(now)
        tick += 1
    killed_at = time.time()
    _sigkill(rec.proc)

    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    with BagReader(bag) as reader:
        note = reader.salvage_note
        got = {t: [_number(m.topic, m.data) for m in reader.messages([t])] for t in sent}
    assert 'recovered' in note and 'no footer' in note, note
    lost_s = {}
    for topic, times in sent.items():
        numbers = got[topic]
        assert numbers == sorted(set(numbers)), topic          # in order, no duplicates
        # (a reliable stream has no gaps unless the machine starves the recorder for longer
        # than its 100-message queue lasts; those are not crash losses, but must stay rare)
        gaps = numbers[-1] + 1 - len(numbers) if numbers else 0
        missing = times[numbers[-1] + 1 if numbers else 0:]   # after the last one on disk
        lost_s[topic] = killed_at - missing[0] if missing else 0.0
        print(f'{topic}: sent {len(times)}, on disk {len(numbers)} ({gaps} missing before '
              f'the last one), lost the last {lost_s[topic]:.2f} s')
        assert lost_s[topic] <= LOSS_WINDOW_S, (topic, lost_s)
        assert gaps <= 0.1 * len(times) and len(numbers) >= 0.5 * len(times)
    recovered = sum(len(v) for v in got.values())
    assert 0 < meta['message_count'] <= recovered        # metadata.yaml: what is on disk

    player = launch('aslam_tools', 'play', args=[str(bag), '--rate', '20'])
    assert wait_for(lambda: not player.alive(), 60), player.output()
    assert player.proc.returncode == 0, player.output()
    assert f'play: warning: bag {bag} is incomplete' in player.output()
    assert f'published {recovered} messages' in player.output()

    slam = _run('aslam_slam', 'offline_slam', '--bag', bag, '--out', tmp_path / 'slam',
                '--no-global-pass')
    assert slam.returncode == 0, slam.stderr
    warnings = [line for line in slam.stderr.splitlines() if 'warning' in line]
    assert len(warnings) == 1 and f'recovered {recovered} messages' in warnings[0]
    assert (tmp_path / 'slam' / 'trajectory.tum').is_file()

    rep = _run('aslam_tools', 'report', bag, '--world', 'small_rooms', '-o', tmp_path / 'rep')
    assert rep.returncode == 0, rep.stderr
    assert f'report: warning: bag {bag} is incomplete' in rep.stderr
    assert (tmp_path / 'rep' / 'report.json').is_file()

    fixed = _run('aslam_tools', 'reindex', bag)
    assert fixed.returncode == 0, fixed.stderr
    assert f'{recovered} messages, 1 file(s) rewritten' in fixed.stdout
    with AnyReader([bag]) as r:
        assert r.message_count == recovered
    with open(bag / 'bag_0.mcap', 'rb') as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary.statistics.message_count == recovered and summary.chunk_indexes
    assert (bag / 'bag_0.mcap.bak').is_file()


def test_sigkill_in_the_first_second_leaves_a_readable_bag(ros, launch, tmp_path):
    node, executor = ros
    pub = node.create_publisher(Odometry, '/odom', QoSProfile(depth=50))
    bag = tmp_path / 'early'
    rec = launch('aslam_tools', 'record', args=['-o', str(bag), '/odom'])
    assert wait_for(lambda: (bag / 'metadata.yaml').is_file(), 30), rec.output()
    opened = time.monotonic()                   # the bag exists: kill within its first second
    wait_for(lambda: pub.get_subscription_count(), 0.5,
             spin=lambda s: executor.spin_once(timeout_sec=s))
    i = 0
    while time.monotonic() - opened < 0.85:
        executor.spin_once(timeout_sec=0.02)
        pub.publish(_odom(i, time.time()))
        i += 1
    _sigkill(rec.proc)
    assert time.monotonic() - opened < 1.0
    killed_s = time.monotonic() - opened
    files = list(bag.glob('*.mcap'))
    assert len(files) == 1 and files[0].stat().st_size > 0
    with BagReader(bag) as reader:
        count = sum(1 for _ in reader.messages())
        assert reader.salvage_note and count == reader.message_count
    print(f'killed {killed_s:.2f} s after the bag opened: {count} of {i} '
          'messages on disk')
    player = launch('aslam_tools', 'play', args=[str(bag)])
    assert wait_for(lambda: not player.alive(), 30), player.output()
    assert player.proc.returncode == 0, player.output()
    assert f'published {count} messages' in player.output()

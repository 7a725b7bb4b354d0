"""Crash-safe bags: periodic flush, metadata.yaml kept current, salvage of cut files, reindex.

A copy of the bag directory taken while the writer is still open is exactly what a SIGKILL
leaves on disk (the flushed bytes are in the OS; nothing else is), so these tests kill the
writer by copying its directory. tests/test_bags_crash.py kills a real `record` process.
"""

import math
import os
import pathlib
import shutil

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
import pytest
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import LaserScan
import yaml

from aslam_slam import offline_slam
from aslam_slam.datasets import rosbag
from aslam_tools import play, reindex, report
from aslam_tools.core import bag_writer
from aslam_tools.core.bag_reader import BagReader, BagReaderError
from aslam_tools.core.bag_run import read_bag_run
from aslam_tools.core.bag_writer import BagWriter
from aslam_tools.core.qos_yaml import QosProfile
from aslam_tools.core.schemas import message_definition

SENSOR = QosProfile(depth=5, reliability='best_effort')
T0 = 1_700_000_000 * 10**9
PERIOD_NS = 20_000_000                    # one message every 20 ms of log time


def scan_bytes(i, n=90):
    msg = LaserScan()
    msg.header.frame_id = 'laser'
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + i, 0
    msg.angle_min, msg.angle_increment = -math.pi, 2 * math.pi / n
    msg.range_min, msg.range_max = 0.1, 30.0
    msg.ranges = [1.0 + 0.01 * ((i + k) % 50) for k in range(n)]
    return serialize_message(msg)


def odom_bytes(i):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + i // 5, (i % 5) * 200_000_000
    msg.pose.pose.position.x = 0.01 * i
    msg.pose.pose.orientation.w = 1.0
    return serialize_message(msg)


def open_writer(path, **kwargs):
    w = BagWriter(path, **kwargs)
    w.add_topic('/scan', 'sensor_msgs/msg/LaserScan',
                message_definition('sensor_msgs/msg/LaserScan'), [SENSOR])
    w.add_topic('/odom', 'nav_msgs/msg/Odometry', message_definition('nav_msgs/msg/Odometry'),
                [QosProfile()])
    return w


def write_messages(w, first, count):
    """Write count messages (every 5th a scan); return [(topic, log ns, bytes)]."""
    out = []
    for i in range(first, first + count):
        topic, data = ('/scan', scan_bytes(i)) if i % 5 == 0 else ('/odom', odom_bytes(i))
        w.write(topic, T0 + i * PERIOD_NS, data)
        out.append((topic, T0 + i * PERIOD_NS, bytes(data)))
    return out


def kill(bag_dir, into):
    """Copy the bag directory as it is on disk now: what a SIGKILL leaves."""
    shutil.copytree(bag_dir, into)
    return into


def read_all(path):
    with BagReader(path) as r:
        return [(m.topic, m.log_time_ns, m.data) for m in r.messages()], r.salvage_note


def test_metadata_at_open_flush_on_time_and_salvage(tmp_path, monkeypatch):
    monkeypatch.setattr(bag_writer, 'METADATA_PERIOD_S', 0.0)    # metadata at every flush
    w = open_writer(tmp_path / 'bag', flush_period_s=0.5, chunk_size=1 << 20)
    empty = kill(w.path, tmp_path / 'at_open')
    meta = yaml.safe_load((empty / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == 0 and meta['relative_file_paths'] == ['bag_0.mcap']
    assert {t['topic_metadata']['name'] for t in meta['topics_with_message_count']} == \
        {'/scan', '/odom'}
    assert (empty / 'bag_0.mcap').stat().st_size > 0      # never a 0-byte file
    assert read_all(empty)[0] == []

    flushed = write_messages(w, 0, 40)
    assert w.tick() is False                # within the period: nothing forced yet
    assert w.tick(now_s=w._last_flush + 0.5) is True
    pending = write_messages(w, 40, 7)      # in memory only, lost by a kill now
    killed = kill(w.path, tmp_path / 'killed')
    w.close()
    got, note = read_all(killed)
    assert got == flushed
    assert 'recovered 40 messages' in note and 'no footer' in note
    meta = yaml.safe_load((killed / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == 40
    assert meta['duration']['nanoseconds'] == 39 * PERIOD_NS
    assert read_all(tmp_path / 'bag') == (flushed + pending, '')


def test_size_flush_keeps_chunks_within_chunk_size(tmp_path):
    w = open_writer(tmp_path / 'bag', flush_period_s=0, chunk_size=16384, compression='none')
    written = write_messages(w, 0, 400)
    w.close()
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) > 10
    assert max(c.uncompressed_size for c in chunks) <= 16384 + 4096   # + schemas/channels
    assert sorted(c.uncompressed_size for c in chunks)[-2] <= 16384
    assert read_all(tmp_path / 'bag')[0] == written


def test_every_truncation_recovers_a_prefix(tmp_path):
    w = open_writer(tmp_path / 'bag', flush_period_s=0, chunk_size=4096)
    written = write_messages(w, 0, 300)
    w.close()
    data = (tmp_path / 'bag' / 'bag_0.mcap').read_bytes()
    counts = []
    for k, cut in enumerate(range(0, len(data), max(1, len(data) // 60))):
        path = tmp_path / f'cut{k}.mcap'
        path.write_bytes(data[:cut])
        try:
            got, note = read_all(path)
        except BagReaderError as exc:       # too short to be an MCAP at all
            assert cut < 8 and str(path) in str(exc)
            continue
        assert got == written[:len(got)] and note
        counts.append(len(got))
    assert counts == sorted(counts) and counts[-1] >= 250


def test_salvage_feeds_offline_slam_and_report_readers(tmp_path):
    w = open_writer(tmp_path / 'bag', chunk_size=4096)
    write_messages(w, 0, 200)
    w.flush()
    killed = kill(w.path, tmp_path / 'killed')
    w.close()
    recording = rosbag.read(killed)
    assert len(recording.scans) == 40 and len(recording.odometry) == 160
    assert 'recovered 200 messages' in recording.notes['salvage']
    run = read_bag_run(killed)
    assert 'recovered 200' in run.salvage_note and len(run.trajectory) == 160


def test_reindex_makes_a_complete_indexed_bag(tmp_path, capsys):
    w = open_writer(tmp_path / 'bag', chunk_size=4096, max_bag_size_bytes=20000)
    write_messages(w, 0, 500)
    w.flush()
    killed = kill(w.path, tmp_path / 'killed')
    w.close()
    salvaged, note = read_all(killed)
    files = sorted((p.name for p in killed.glob('*.mcap')), key=lambda n: int(n[4:-5]))
    assert len(files) > 2 and note
    assert reindex.main([str(killed)]) == 0
    out = capsys.readouterr().out
    assert f'{len(salvaged)} messages, 1 file(s) rewritten, originals kept as *.bak' in out
    assert (killed / f'{files[-1]}.bak').is_file() and (killed / 'metadata.yaml.bak').is_file()
    assert read_all(killed) == (salvaged, '')
    with AnyReader([killed]) as r:
        assert r.message_count == len(salvaged)
        assert {c.topic for c in r.connections} == {'/scan', '/odom'}
    for name in files:
        with open(killed / name, 'rb') as f:
            reader = make_reader(f, validate_crcs=True)
            summary = reader.get_summary()
            assert summary.chunk_indexes and summary.statistics.message_count == \
                sum(1 for _ in reader.iter_messages())
            assert [m.name for m in reader.iter_metadata()] == ['rosbag2']
            assert summary.channels[1].metadata['offered_qos_profiles']
    meta = yaml.safe_load((killed / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == len(salvaged) and meta['relative_file_paths'] == files
    assert sum(t['message_count'] for t in meta['topics_with_message_count']) == len(salvaged)
    assert reindex.main([str(killed)]) == 0          # already complete: nothing rewritten
    assert '0 file(s) rewritten' in capsys.readouterr().out


@pytest.mark.parametrize('tool', ['play', 'report', 'offline_slam', 'reindex'])
@pytest.mark.parametrize('kind', ['plain', 'empty_dir'])
def test_not_a_bag_is_exit_2_with_one_line(tmp_path, capsys, tool, kind):
    path = tmp_path / 'input'
    if kind == 'plain':
        path.write_text('scan 1 2 3\n' * 50)
    else:
        path.mkdir()
        (path / 'notes.txt').write_text('x')
    argv = {'play': lambda: play.main(['play', str(path)]),
            'report': lambda: report.main([str(path), '--world', 'small_rooms']),
            'offline_slam': lambda: offline_slam.main(['--bag', str(path), '--out',
                                                       str(tmp_path / 'out')]),
            'reindex': lambda: reindex.main([str(path)])}
    assert argv[tool]() == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and 'Traceback' not in err


# -- fuzz ---------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def small_bags(tmp_path_factory):
    """Return the .mcap bytes of a closed bag and of a killed one (several chunks each)."""
    root = tmp_path_factory.mktemp('fuzz')
    w = open_writer(root / 'bag', chunk_size=2048)
    write_messages(w, 0, 60)
    w.flush()
    killed = kill(w.path, root / 'killed')
    w.close()
    return [(root / 'bag' / 'bag_0.mcap').read_bytes(),
            (killed / 'bag_0.mcap').read_bytes()]


def every_reader(path):
    """Run play's, offline_slam's and report's readers; only their clean errors may escape."""
    try:
        read_all(path)
    except BagReaderError:
        pass
    try:
        rosbag.read(path)
    except ValueError:                      # BagError: not a bag, or no /scan in what is left
        pass
    try:
        read_bag_run(path)
    except ValueError:
        pass


FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(which=st.integers(0, 1), cut=st.floats(0, 1),
       flips=st.lists(st.tuples(st.floats(0, 1), st.integers(1, 255)), max_size=4))
def test_fuzz_truncated_and_flipped_bags(small_bags, tmp_path_factory, which, cut, flips):
    data = bytearray(small_bags[which][:int(len(small_bags[which]) * cut)])
    for where, xor in flips:
        if data:
            data[min(len(data) - 1, int(where * len(data)))] ^= xor
    path = tmp_path_factory.mktemp('f') / 'x.mcap'
    path.write_bytes(bytes(data))
    every_reader(path)


@FUZZ
@given(st.binary(max_size=4000), st.booleans())
def test_fuzz_random_bytes(tmp_path_factory, blob, with_magic):
    path = tmp_path_factory.mktemp('r') / 'x.mcap'
    path.write_bytes((b'\x89MCAP0\r\n' if with_magic else b'') + blob)
    every_reader(path)


def test_fuzz_damaged_metadata_yaml(tmp_path):
    w = open_writer(tmp_path / 'bag')
    write_messages(w, 0, 20)
    w.close()
    for text in ('', ':', 'rosbag2_bagfile_information: [1, 2]', '\x00\xff', 'a: {b: [}'):
        (tmp_path / 'bag' / 'metadata.yaml').write_bytes(text.encode('utf-8', 'replace'))
        assert len(read_all(tmp_path / 'bag')[0]) == 20
    os.remove(tmp_path / 'bag' / 'metadata.yaml')
    assert len(read_all(pathlib.Path(tmp_path / 'bag'))[0]) == 20

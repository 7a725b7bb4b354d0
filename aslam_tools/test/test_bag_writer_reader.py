"""rosbag2 MCAP bags: round trips, splitting, metadata v9, CRCs, interop with rosbags."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Channel, Metadata, Schema
from mcap.stream_reader import StreamReader
import pytest
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String
import yaml

from aslam_msgs.msg import Frontier, FrontierArray
from aslam_tools.core import qos_yaml
from aslam_tools.core.bag_reader import BagReader, BagReaderError
from aslam_tools.core.bag_writer import BagWriter, BagWriterError
from aslam_tools.core.qos_yaml import QosProfile
from aslam_tools.core.schemas import message_definition

LATCHED = QosProfile(depth=1, durability='transient_local')
SENSOR = QosProfile(depth=5, reliability='best_effort')
JAZZY_KEYS = ['version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
              'topics_with_message_count', 'compression_format', 'compression_mode',
              'relative_file_paths', 'files', 'custom_data', 'ros_distro']


def scan_bytes(i, n=360):
    msg = LaserScan()
    msg.header.frame_id = 'laser'
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + i, 1000 * i
    msg.angle_min, msg.angle_increment = -math.pi, 2 * math.pi / n
    msg.ranges = [1.0 + 0.001 * (i + k) for k in range(n)]
    return serialize_message(msg)


def new_writer(path, **kwargs):
    w = BagWriter(path, **kwargs)
    w.add_topic('/scan', 'sensor_msgs/msg/LaserScan',
                message_definition('sensor_msgs/msg/LaserScan'), [SENSOR])
    w.add_topic('/tf_static', 'std_msgs/msg/String', message_definition('std_msgs/msg/String'),
                [LATCHED])
    return w


def validate_file(path):
    """Check every record CRC linearly, and the summary against the messages; return them."""
    with open(path, 'rb') as f:
        records = list(StreamReader(f, validate_crcs=True, skip_magic=False).records)
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        messages = list(reader.iter_messages(log_time_order=True))
        header = reader.get_header()
    assert summary.statistics.message_count == len(messages)
    assert header.profile == 'ros2'
    return records, messages


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(['/scan', '/tf_static']), st.integers(1, 10**9),
                          st.binary(min_size=4, max_size=300)), max_size=40),
       st.sampled_from([0, 2000]))
def test_round_trip_keeps_bytes_order_and_times(tmp_path_factory, items, split_bytes):
    path = tmp_path_factory.mktemp('bag') / 'b'
    t, expected = 10**15, []
    with new_writer(path, max_bag_size_bytes=split_bytes) as w:
        for topic, dt, data in items:
            t += dt
            w.write(topic, t, data)
            expected.append((topic, t, data))
    with BagReader(path) as r:
        got = [(m.topic, m.log_time_ns, m.data) for m in r.messages()]
        assert r.message_count == len(expected)
        assert r.topics['/scan'].message_count == sum(e[0] == '/scan' for e in expected)
    assert got == expected


def test_metadata_v9_and_mcap_records_match_rosbag2(tmp_path):
    path = tmp_path / 'run_bag'
    with new_writer(path, custom_data={'world': 'small_rooms'}) as w:
        for i in range(20):
            w.write('/scan', 10**9 + i * 50_000_000, scan_bytes(i), publish_time_ns=7 + i)
        w.write('/tf_static', 10**9, serialize_message(String(data='base_link->laser')))
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert list(info) == JAZZY_KEYS
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run_bag_0.mcap']
    assert info['message_count'] == 21 and info['custom_data'] == {'world': 'small_rooms'}
    assert info['duration']['nanoseconds'] == 19 * 50_000_000
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    latched = topics['/tf_static']['topic_metadata']['offered_qos_profiles']
    assert latched[0]['durability'] == 'transient_local' and latched[0]['history'] == 'keep_last'
    scan_meta = topics['/scan']['topic_metadata']
    assert scan_meta['type_description_hash'] == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(
        'sensor_msgs/msg/LaserScan')
    records, messages = validate_file(path / 'run_bag_0.mcap')
    channels = {r.topic: r for r in records if isinstance(r, Channel)}
    assert qos_yaml.load_profiles(channels['/tf_static'].metadata['offered_qos_profiles']) == [
        LATCHED]
    assert channels['/scan'].metadata['topic_type_hash'] == scan_meta['type_description_hash']
    assert all(c.message_encoding == 'cdr' for c in channels.values())
    assert {r.encoding for r in records if isinstance(r, Schema)} == {'ros2msg'}
    (meta,) = [r for r in records if isinstance(r, Metadata) and r.name == 'rosbag2']
    assert yaml.safe_load(meta.metadata['serialized_metadata'])['version'] == 9
    scans = [m for _, ch, m in messages if ch.topic == '/scan']
    assert [m.publish_time for m in scans] == [7 + i for i in range(20)]


def test_split_by_size_and_duration_loses_nothing(tmp_path):
    for name, kwargs in (('size', {'max_bag_size_bytes': 4000}),
                         ('time', {'max_bag_duration_ns': 200_000_000})):
        path = tmp_path / name
        with new_writer(path, **kwargs) as w:
            for i in range(30):
                w.write('/scan', 10**9 + i * 50_000_000, scan_bytes(i, 100))
        info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        files = info['relative_file_paths']
        assert len(files) >= 3 and files == [f'{name}_{k}.mcap' for k in range(len(files))]
        assert sum(f['message_count'] for f in info['files']) == 30
        for entry in info['files']:
            _, messages = validate_file(path / entry['path'])
            assert len(messages) == entry['message_count']
            if name == 'time':
                assert entry['duration']['nanoseconds'] < 200_000_000
        with BagReader(path) as r:
            assert [m.data for m in r.messages()] == [scan_bytes(i, 100) for i in range(30)]


def test_closed_files_stay_readable_when_the_writer_dies(tmp_path):
    path = tmp_path / 'crash'
    w = new_writer(path, max_bag_size_bytes=5000)
    for i in range(12):
        w.write('/scan', 10**9 + i, scan_bytes(i, 200))
    assert len(w.files) >= 3                    # never closed: the last file is incomplete
    with BagReader(path) as r:
        got = [m.data for m in r.messages()]
    assert 0 < len(got) < 12 and got == [scan_bytes(i, 200) for i in range(len(got))]


def test_rosbags_decodes_our_bags_from_the_embedded_definitions(tmp_path):
    frontier = FrontierArray(strategy='paper', candidate_cells=42,
                             frontiers=[Frontier(size=7, weight=2.5)])
    frontier.goal.x = 1.25
    path = tmp_path / 'decode'
    with BagWriter(path) as w:
        w.add_topic('/frontiers', 'aslam_msgs/msg/FrontierArray',
                    message_definition('aslam_msgs/msg/FrontierArray'))
        w.add_topic('/scan', 'sensor_msgs/msg/LaserScan',
                    message_definition('sensor_msgs/msg/LaserScan'), [SENSOR])
        w.write('/frontiers', 5, serialize_message(frontier))
        w.write('/scan', 6, scan_bytes(3))
    with AnyReader([path]) as r:               # no typestore: custom types from the bag
        msgs = {c.topic: r.deserialize(raw, c.msgtype) for c, _, raw in r.messages()}
    assert msgs['/frontiers'].strategy == 'paper' and msgs['/frontiers'].goal.x == 1.25
    assert msgs['/frontiers'].frontiers[0].size == 7
    assert msgs['/scan'].header.stamp.sec == 103 and len(msgs['/scan'].ranges) == 360


@pytest.mark.parametrize('version', [8, 9])
def test_reads_bags_written_by_an_independent_rosbag2_writer(tmp_path, version):
    ts = get_typestore(Stores.ROS2_JAZZY)
    qos = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
              QosTime(0, 0), QosTime(0, 0), QosLiveliness.AUTOMATIC,
              QosTime(9223372036, 854775807), False)
    path = tmp_path / f'v{version}'
    w = RosbagsWriter(path, version=version, storage_plugin=StoragePlugin.MCAP)
    with w:
        conn = w.add_connection('/map', 'std_msgs/msg/String', typestore=ts,
                                offered_qos_profiles=[qos])
        for i in range(3):
            w.write(conn, 10 + i, bytes(ts.serialize_cdr(ts.types['std_msgs/msg/String'](
                data=f'm{i}'), 'std_msgs/msg/String')))
    with BagReader(path) as r:
        (profile,) = r.topics['/map'].offered_qos
        assert (profile.durability, profile.depth) == ('transient_local', 1)
        assert profile.liveliness_lease_duration_ns == qos_yaml.INFINITE_NS
        assert [m.log_time_ns for m in r.messages(['/map'])] == [10, 11, 12]
        assert r.topics['/map'].encoding == 'ros2msg'


def test_reads_a_bare_mcap_file(tmp_path):
    with new_writer(tmp_path / 'bare') as w:
        w.write('/scan', 3, scan_bytes(0))
    with BagReader(tmp_path / 'bare' / 'bare_0.mcap') as r:
        assert [m.topic for m in r.messages()] == ['/scan']


def test_errors(tmp_path):
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'x').write_text('x')
    with pytest.raises(BagWriterError):
        BagWriter(tmp_path / 'full')
    with pytest.raises(BagWriterError):
        BagWriter(tmp_path / 'c', compression='bz2')
    w = new_writer(tmp_path / 'ok')
    with pytest.raises(BagWriterError):
        w.write('/unknown', 1, b'')
    w.close()
    w.close()
    with pytest.raises(BagWriterError):
        w.write('/scan', 1, b'')
    with pytest.raises(BagReaderError):
        BagReader(tmp_path / 'missing')
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}')
    with pytest.raises(BagReaderError):
        BagReader(tmp_path / 'junk')

"""rosbag2 bags (MCAP or SQLite, metadata v8/v9) with /scan and /odom, read with rosbags.

Message stamps (header.stamp) are used, not the bag's receive times, as the live node does.
A base_link→laser transform on /tf_static becomes the laser mount.

``open_bag`` is the one entry point for every bag reader of the project (offline_slam, play,
report, reindex): complete bags go to rosbags' AnyReader; a bag whose MCAP files lack a footer
or summary (a recorder killed mid-run) is read by ``SalvagedBag``, which walks what is on disk
record by record, chunk by chunk (CRCs checked), and stops cleanly at the first truncated or
damaged record. Anything that is not a bag raises BagError naming the path.
"""

import math
import pathlib

import numpy as np

from aslam_common import se2
from aslam_slam.datasets.mcap_salvage import MCAP_MAGIC, BagError, SalvagedBag, mcap_is_complete
from aslam_slam.datasets.recording import OdometrySample, Recording, Scan

SQLITE_MAGIC = b'SQLite format 3\x00'


def _stamp(header):
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _yaw(q):
    return se2.quaternion_to_yaw(q.x, q.y, q.z, q.w)


# -- locating the storage files ------------------------------------------------------------
def _file_kind(path):
    try:
        with open(path, 'rb') as f:
            head = f.read(16)
    except OSError as exc:
        raise BagError(f'cannot read {path}: {exc.strerror}') from exc
    if head.startswith(MCAP_MAGIC):
        return 'mcap'
    if head.startswith(SQLITE_MAGIC):
        return 'sqlite3'
    if not head:
        return 'empty'
    return None


def _file_index(path):
    stem = path.stem.rpartition('_')[2]
    return (int(stem) if stem.isdigit() else math.inf, path.name)


def _listed_files(directory):
    """Files named by metadata.yaml (None when it is missing or unreadable)."""
    import yaml
    try:
        info = yaml.safe_load((directory / 'metadata.yaml').read_text())
        names = info['rosbag2_bagfile_information']['relative_file_paths']
        return [directory / str(n) for n in names]
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return None


def storage_files(path):
    """Return (storage files, whether metadata.yaml lists them all) of a bag dir or file.

    Files in the directory that metadata.yaml does not list (a recorder killed right after
    it split) come after the listed ones.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise BagError(f'bag {path} does not exist')
    if path.is_file():
        return [path], False
    listed = [p for p in _listed_files(path) or () if p.is_file()]
    found = sorted((p for p in path.iterdir() if p.suffix in ('.mcap', '.db3') and p.is_file()
                    and p not in listed), key=_file_index)
    if not listed and not found:
        raise BagError(f'{path} holds no bag files (no metadata.yaml, .mcap or .db3)')
    return listed + found, bool(listed) and not found


def open_bag(path):
    """Return (reader, note): an AnyReader-like reader (use `with`) and '' or a salvage note.

    The reader has topics, connections, messages(connections, start, stop), deserialize,
    start_time, end_time and message_count, as rosbags' AnyReader. note says what a salvage
    recovered, in one line. Raises BagError for a path that is not a readable bag.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = pathlib.Path(path)
    files, all_listed = storage_files(path)
    kinds = [_file_kind(p) for p in files]
    for p, kind in zip(files, kinds):
        if kind is None:
            raise BagError(f'{p} is not an MCAP or SQLite bag file')
    if 'sqlite3' in kinds and set(kinds) != {'sqlite3'}:
        raise BagError(f'{path} mixes SQLite and MCAP files')
    if 'sqlite3' in kinds or all(k == 'mcap' and mcap_is_complete(p)
                                 for p, k in zip(files, kinds)):
        # a directory with metadata.yaml, or the bare storage files
        target = [path] if path.is_file() or all_listed else files
        reader = AnyReader(target, default_typestore=get_typestore(Stores.ROS2_JAZZY))
        try:
            with reader:
                pass
            return reader, ''
        except Exception as exc:  # noqa: BLE001 - rosbags raises several types; salvage instead
            if 'sqlite3' in kinds:
                raise BagError(f'cannot read bag {path}: {exc}') from exc
    reader = SalvagedBag(files)
    return reader, reader.note(path)


def read(path, scan_topic='/scan', odom_topic='/odom', base_frame='base_link', name=None):
    """Read a bag directory (or a bare .mcap/.db3 file) into a Recording.

    A salvaged bag (no footer) is read as far as it is intact; notes['salvage'] says so.
    Raises BagError (a ValueError) for a path that is not a readable bag.
    """
    from rosbags.highlevel import AnyReaderError

    path = pathlib.Path(path)
    reader, note = open_bag(path)
    scans, odometry, mounts = [], [], {}
    bad = 0
    scan_frame = None
    try:
        with reader:
            topics = reader.topics
            if scan_topic not in topics:
                raise BagError(f'bag {path} has no {scan_topic} topic (has {sorted(topics)})')
            wanted = [c for c in reader.connections
                      if c.topic in (scan_topic, odom_topic, '/tf_static')]
            for conn, _, raw in reader.messages(connections=wanted):
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                    if conn.topic == scan_topic:
                        ranges = np.asarray(msg.ranges, dtype=np.float32)
                        scan_frame = msg.header.frame_id.strip('/')
                        scans.append(Scan(_stamp(msg.header), ranges, float(msg.angle_min),
                                          float(msg.angle_increment), float(msg.range_min),
                                          float(msg.range_max)))
                    elif conn.topic == odom_topic:
                        p, t = msg.pose.pose, msg.twist.twist
                        pose = (p.position.x, p.position.y, _yaw(p.orientation))
                        twist = (t.linear.x, t.linear.y, t.angular.z)
                        if not all(math.isfinite(v) for v in (*pose, *twist)):
                            raise ValueError('non-finite odometry')
                        odometry.append(OdometrySample(_stamp(msg.header), pose, twist))
                    else:
                        for tf in msg.transforms:
                            if tf.header.frame_id.strip('/') == base_frame:
                                tr = tf.transform
                                mounts[tf.child_frame_id.strip('/')] = (
                                    tr.translation.x, tr.translation.y, _yaw(tr.rotation))
                except (ValueError, AttributeError, KeyError, IndexError, TypeError,
                        AnyReaderError):
                    bad += 1
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags' reader errors on a damaged file
        raise BagError(f'cannot read bag {path}: {exc}') from exc
    scans.sort(key=lambda s: s.stamp_s)
    odometry.sort(key=lambda o: o.stamp_s)
    mount = mounts.get(scan_frame, (0.0, 0.0, 0.0))
    notes = {'bad_messages': bad, 'format': 'rosbag2', 'scan_frame': scan_frame}
    if note:
        notes['salvage'] = note
    return Recording(name or path.name, scans, odometry, None, mount, notes)


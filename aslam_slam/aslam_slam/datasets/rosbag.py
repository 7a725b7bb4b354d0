"""rosbag2 bags (MCAP or SQLite, metadata v8/v9) with /scan and /odom, read with rosbags.

Message stamps (header.stamp) are used, not the bag's receive times, as the live node does.
A base_link→laser transform on /tf_static becomes the laser mount.
"""

import math
import pathlib

import numpy as np

from aslam_common import se2
from aslam_slam.datasets.recording import OdometrySample, Recording, Scan


def _stamp(header):
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _yaw(q):
    return se2.quaternion_to_yaw(q.x, q.y, q.z, q.w)


def read(path, scan_topic='/scan', odom_topic='/odom', base_frame='base_link', name=None):
    """Read a bag directory (or a bare .mcap/.db3 file) into a Recording."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f'no bag at {path}')
    scans, odometry, mounts = [], [], {}
    bad = 0
    scan_frame = None
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        topics = reader.topics
        if scan_topic not in topics:
            raise ValueError(f'bag {path} has no {scan_topic} topic (has {sorted(topics)})')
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
            except (ValueError, AttributeError, KeyError):
                bad += 1
    scans.sort(key=lambda s: s.stamp_s)
    odometry.sort(key=lambda o: o.stamp_s)
    mount = mounts.get(scan_frame, (0.0, 0.0, 0.0))
    return Recording(name or path.name, scans, odometry, None, mount,
                     {'bad_messages': bad, 'format': 'rosbag2', 'scan_frame': scan_frame})

"""Extract what a run report needs from a bag of a run (no rclpy: rosbags decodes the CDR).

Topics used, all optional: the last /map (OccupancyGrid); /slam/pose
(PoseWithCovarianceStamped) as the SLAM trajectory, or /odom when there is none;
/sim/ground_truth (Odometry); /exploration/status (ExplorationStatus) for status, strategy,
iterations, scans, distance, goals and the coverage timeline. Types are built from the
definitions stored in the bag, so aslam_msgs need not be installed to read it. A bag whose last
MCAP has no footer (a killed recorder) is read as far as it is intact; ``BagRun.salvage_note``
then says what was recovered.
"""

from dataclasses import dataclass, field
import pathlib

import numpy as np

from aslam_common import se2
from aslam_slam.datasets.rosbag import BagError, open_bag

MAP_TOPIC = '/map'
POSE_TOPICS = ('/slam/pose', '/odom')
GROUND_TRUTH_TOPIC = '/sim/ground_truth'
STATUS_TOPIC = '/exploration/status'


@dataclass
class BagRun:
    """A run as seen in a bag: meta for run_report, map and (N, 4) t, x, y, yaw arrays."""

    meta: dict
    map_data: np.ndarray | None = None
    map_resolution: float = 0.05
    map_origin_xy: tuple = (0.0, 0.0)
    map_origin_yaw: float = 0.0
    trajectory: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    ground_truth: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    topics: tuple = ()
    salvage_note: str = ''


def _yaw(q):
    return se2.quaternion_to_yaw(q.x, q.y, q.z, q.w)


def _stamp_s(header):
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _pose_row(header, pose):
    return (_stamp_s(header), pose.position.x, pose.position.y, _yaw(pose.orientation))


def read_bag_run(path):
    """Read a bag into a BagRun; raise FileNotFoundError / ValueError for unusable input."""
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f'bag {path} does not exist')
    reader, note = open_bag(path)
    try:
        return _read(reader, note)
    except (BagError, FileNotFoundError):
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags' errors on damaged chunks or types
        raise BagError(f'cannot read bag {path}: {exc}') from exc


def _read(reader, note):
    run = BagRun(meta={}, salvage_note=note)
    poses = {t: [] for t in POSE_TOPICS}
    truth, timeline, goals = [], [], []
    last_status = None
    failed_before = 0
    with reader:
        run.topics = tuple(sorted(reader.topics))
        wanted = [c for c in reader.connections
                  if c.topic in (MAP_TOPIC, GROUND_TRUTH_TOPIC, STATUS_TOPIC, *POSE_TOPICS)]
        last_map = None
        for conn, _t_ns, raw in reader.messages(connections=wanted):
            if conn.topic == MAP_TOPIC:
                last_map = (conn, raw)           # decode only the last one
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == GROUND_TRUTH_TOPIC:
                truth.append(_pose_row(msg.header, msg.pose.pose))
            elif conn.topic in poses:
                poses[conn.topic].append(_pose_row(msg.header, msg.pose.pose))
            elif conn.topic == STATUS_TOPIC:
                timeline.append([_stamp_s(msg.header), float(msg.coverage_pct)])
                if msg.iteration and (not goals or goals[-1]['iteration'] != msg.iteration):
                    if goals:
                        goals[-1]['reached'] = msg.goals_failed == failed_before
                    failed_before = msg.goals_failed
                    goals.append({'iteration': int(msg.iteration), 'x': float(msg.goal.x),
                                  'y': float(msg.goal.y), 'weight': None, 'reached': None})
                last_status = msg
        duration_s = (reader.end_time - reader.start_time) * 1e-9 if reader.message_count else 0
        if last_map is not None:
            grid = reader.deserialize(last_map[1], last_map[0].msgtype)
            info = grid.info
            run.map_data = np.asarray(grid.data, dtype=np.int8).reshape(info.height, info.width)
            run.map_resolution = float(info.resolution)
            run.map_origin_xy = (float(info.origin.position.x), float(info.origin.position.y))
            run.map_origin_yaw = _yaw(info.origin.orientation)
    if goals and last_status is not None:
        goals[-1]['reached'] = last_status.goals_failed == failed_before
    source = next((t for t in POSE_TOPICS if poses[t]), None)
    if source:
        run.trajectory = np.asarray(poses[source], float).reshape(-1, 4)
    if truth:
        run.ground_truth = np.asarray(truth, float).reshape(-1, 4)
    meta = {'coverage_timeline': timeline, 'goals': goals, 'sim_duration_s': duration_s,
            'trajectory_source': source or ''}
    if last_status is not None:
        meta.update(status=last_status.state_name, message=last_status.message,
                    strategy=last_status.strategy, iterations=int(last_status.iteration),
                    scans_integrated=int(last_status.scans_integrated),
                    odometry_distance_m=float(last_status.distance_m),
                    explorer_coverage_pct=float(last_status.coverage_pct))
    run.meta = meta
    return run

"""Log readers (CARMEN, BreezySLAM, rosbag2/MCAP) and the offline_slam tool end to end."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from aslam_common import map_io
from aslam_slam import evaluation
from aslam_slam.datasets import breezy, carmen, rosbag
from aslam_testing import executable


@pytest.fixture(scope='module')
def logs():
    from aslam_testing import SHARED
    return SHARED / 'data' / 'logs'


def test_carmen_reader_on_intel_and_csail(logs):
    intel = carmen.read(logs / 'intel-corrected.log.gz')
    assert len(intel.scans) == 910 and len(intel.scans[0].ranges_m) == 180
    assert intel.scans[0].angle_increment_rad == pytest.approx(math.radians(1.0))
    assert intel.scans[0].angle_min_rad == pytest.approx(-math.pi / 2)
    assert np.isinf(np.concatenate([s.ranges_m for s in intel.scans])).any()   # 81.83 m
    # 841 ODOM lines have no stamp; 854 step back (jitter): dropped (test_log_quirks)
    assert len(intel.odometry) == 14541 - 841 - 854
    assert intel.notes['skip_reasons'] == {'ODOM without timestamp': 841}
    assert intel.reference.shape == (910, 4) and intel.notes['backward_stamps'] == 4
    assert intel.duration_s == pytest.approx(2651, abs=1.0)
    csail = carmen.read(logs / 'mit-csail.clf')
    assert len(csail.scans) == 1988 and len(csail.scans[0].ranges_m) == 361
    last = csail.scans[0].angle_min_rad + 360 * csail.scans[0].angle_increment_rad
    assert last == pytest.approx(math.pi / 2)
    stamps = [e[1].stamp_s for e in csail.events()]
    assert stamps == sorted(stamps)


def test_carmen_reader_robotlaser_lines_and_bad_lines(tmp_path):
    log = tmp_path / 'mini.log'
    ranges = ' '.join(['2.0'] * 5)
    log.write_text(
        'PARAM robot_frontlaser_offset 0.2 nohost 0\n'
        f'ROBOTLASER1 0 -1.0 2.0 0.5 10.0 0.01 0 5 {ranges} 0 '
        '1.2 0.0 0.0 1.0 0.0 0.0 0 0 0 0 0 12.5 host 12.5\n'
        'ODOM 1.0 0.0 0.0 0.1 0.0 0 12.0 host 12.0\n'
        'FLASER 3 nonsense\n')
    rec = carmen.read(log)
    assert len(rec.scans) == 1 and rec.notes['skipped_lines'] == 1
    s = rec.scans[0]
    assert s.angle_min_rad == -1.0 and s.angle_increment_rad == 0.5 and s.stamp_s == 12.5
    assert rec.laser_mount == (0.2, 0.0, 0.0)
    assert rec.reference[0, 1] == pytest.approx(1.0)          # laser pose → base pose
    assert [o.stamp_s for o in rec.odometry] == [12.0]       # ODOM lines win


def test_breezy_reader_on_exp1(logs):
    rec = breezy.read(logs / 'exp1.dat')
    assert len(rec.scans) == 756 and len(rec.scans[0].ranges_m) == 682
    assert rec.duration_s == pytest.approx(74.6, abs=0.5)
    r = rec.scans[100].ranges_m
    assert np.isnan(r[:70]).all() and np.isnan(r[-70:]).all()      # edge rays ignored
    assert rec.laser_mount == (0.145, 0.0, 0.0)
    odo = np.array([o.pose for o in rec.odometry])
    assert 40.0 < evaluation.path_length(odo[:, :2]) < 55.0      # wheel ticks → metres


def _write_bag(path, n_scans=40, speed=0.5):
    """Write an MCAP bag (metadata v9): a drive down a 2 m corridor with pillars.

    Returns the true final x.
    """
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    qos = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE,
              QosTime(0, 0), QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0), False)
    n = 360
    angles = -math.pi + np.arange(n) * 2 * math.pi / n

    def header(t, frame):
        return T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=int(t), nanosec=int((t % 1) * 1e9)),
            frame_id=frame)

    def scan_ranges(x):
        d = np.stack((np.cos(angles), np.sin(angles)), 1)
        with np.errstate(divide='ignore'):
            r = np.where(d[:, 1] > 0, 1.0 / d[:, 1], -1.0 / d[:, 1])
        for px in np.arange(0.0, 20.0, 1.7):           # pillars along the wall
            ox, oy = x - px, -0.8
            b = ox * d[:, 0] + oy * d[:, 1]
            disc = b * b - (ox * ox + oy * oy - 0.04)
            t = -b - np.sqrt(np.maximum(disc, 0))
            r = np.where((disc > 0) & (t > 0) & (t < r), t, r)
        return np.minimum(r, 40.0).astype(np.float32)

    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    with writer:
        scan_c = writer.add_connection('/scan', 'sensor_msgs/msg/LaserScan', typestore=ts,
                                       offered_qos_profiles=[qos])
        odom_c = writer.add_connection('/odom', 'nav_msgs/msg/Odometry', typestore=ts,
                                       offered_qos_profiles=[qos])
        for k in range(n_scans):
            t = 100.0 + 0.1 * k
            x = speed * 0.1 * k
            if k % 5 == 0:
                pose = T['geometry_msgs/msg/Pose'](
                    position=T['geometry_msgs/msg/Point'](x=x * 1.02, y=0.0, z=0.0),
                    orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0))
                cov = np.zeros(36)
                odom = T['nav_msgs/msg/Odometry'](
                    header=header(t, 'odom'), child_frame_id='base_link',
                    pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=cov),
                    twist=T['geometry_msgs/msg/TwistWithCovariance'](
                        twist=T['geometry_msgs/msg/Twist'](
                            linear=T['geometry_msgs/msg/Vector3'](x=speed * 1.02, y=0.0, z=0.0),
                            angular=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)),
                        covariance=cov))
                writer.write(odom_c, int(t * 1e9),
                             ts.serialize_cdr(odom, 'nav_msgs/msg/Odometry'))
            msg = T['sensor_msgs/msg/LaserScan'](
                header=header(t + 0.01, 'base_link'), angle_min=float(angles[0]),
                angle_max=float(angles[-1]), angle_increment=2 * math.pi / n,
                time_increment=0.0, scan_time=0.1, range_min=0.05, range_max=30.0,
                ranges=scan_ranges(x), intensities=np.zeros(0, np.float32))
            writer.write(scan_c, int((t + 0.01) * 1e9),
                         ts.serialize_cdr(msg, 'sensor_msgs/msg/LaserScan'))
    return speed * 0.1 * (n_scans - 1)


def test_rosbag_reader_reads_an_mcap_bag(tmp_path):
    bag = tmp_path / 'bag'
    _write_bag(bag)
    assert (bag / 'metadata.yaml').exists() and list(bag.glob('*.mcap'))
    rec = rosbag.read(bag)
    assert len(rec.scans) == 40 and len(rec.odometry) == 8
    assert rec.scans[0].stamp_s == pytest.approx(100.01)
    assert rec.odometry[1].twist == pytest.approx((0.51, 0.0, 0.0))
    with pytest.raises(ValueError):
        rosbag.read(bag, scan_topic='/nope')


def _offline(*args):
    exe = executable('aslam_slam', 'offline_slam')
    return subprocess.run([sys.executable, str(exe), *args], capture_output=True, text=True,
                          timeout=110)


def test_offline_slam_on_a_bag_writes_tum_map_and_report(tmp_path):
    bag = tmp_path / 'bag'
    end_x = _write_bag(bag, n_scans=60)
    out = tmp_path / 'out'
    run = _offline('--bag', str(bag), '--out', str(out))
    assert run.returncode == 0, run.stderr
    report = json.loads((out / 'report.json').read_text())
    for key in ('scans', 'processing_s', 'real_time_factor', 'per_scan_ms'):
        assert key in report
    assert report['scans'] == 60 and report['used_odometry']
    assert set(report['per_scan_ms']['total']) == {'median', 'p90', 'p99', 'max'}
    traj = evaluation.read_tum(out / 'trajectory.tum')
    assert len(traj) == 60 and traj[0, 0] == pytest.approx(100.01)
    # odometry says 2 % further; the pillars let registration correct it
    assert traj[-1, 1] == pytest.approx(end_x, abs=0.05)
    m = map_io.load_map(out / 'map.yaml')
    assert m.resolution == pytest.approx(0.05) and (m.data == 100).any()


def test_offline_slam_on_carmen_subset_without_odometry(tmp_path, logs):
    out = tmp_path / 'intel'
    run = _offline('--carmen', str(logs / 'intel-corrected.log.gz'), '--count', '40',
                   '--no-odom', '--out', str(out), '--set', 'loop_closure=false')
    assert run.returncode == 0, run.stderr
    report = json.loads((out / 'report.json').read_text())
    assert report['scans'] == 40 and not report['used_odometry']
    assert report['vs_recording_poses']['rmse_m'] < 0.3
    # the localisation trust (core/health.py): these 40 scans are all trusted
    assert report['lost'] is False and report['lost_scans'] == 0
    assert report['localisation']['state'] in ('OK', 'DEGRADED')
    assert 0 <= report['degraded_scans'] < 40
    # progress on stderr while it runs: every 10 % of the scans, then the global pass
    assert 'offline_slam: 40 / 40 scans' in run.stderr
    assert 'offline_slam: global pass: not needed' in run.stderr       # loop closure off


def test_offline_slam_rejects_bad_input(tmp_path, logs):
    bad = _offline('--carmen', str(logs / 'exp1.dat'), '--out', str(tmp_path / 'x'),
                   '--set', 'resolution=-1')
    assert bad.returncode == 2 and 'resolution' in bad.stderr
    missing = _offline('--bag', str(tmp_path / 'nothing'), '--out', str(tmp_path / 'y'))
    assert missing.returncode == 2 and 'cannot read' in missing.stderr
    unknown = _offline('--breezy', str(logs / 'exp1.dat'), '--out', str(tmp_path / 'z'),
                       '--set', 'colour=blue')
    assert unknown.returncode == 2 and 'colour' in unknown.stderr

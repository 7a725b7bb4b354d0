"""Scan-to-pose latency of the live `slam` node over DDS, at 10 Hz and 20 Hz, and dropped scans.

A 6 m drive down aslam_sim's paper corridor (720-beam ray-cast scans, LoRa-rate 2 Hz odometry,
wheel slip) is published from this process to a fresh `slam` node (default parameters, its
initial pose at the start) at the scan rate (the 10 Hz scans are every second one of the
20 Hz drive), paced in wall time and stamped with it. For every
scan the latency is the time from its publication to the /slam/pose carrying its stamp; a scan
with no pose is dropped (the node's own count of scans it dropped because the SLAM was behind,
``dropped_busy``, is read from its log). Baseline, in the same run: the SLAM core alone over
the same scans offline (Slam.process_scan per scan, odometry fed in time order), which is the
floor the node's latency can reach.

    python bench/bench_slam_latency.py [--seconds 12]

Prints a table and writes bench/results/bench_slam_latency.json.
"""

import argparse
import contextlib
import os
import pathlib
import random
import re
import subprocess
import sys
import tempfile
import threading
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
# one private domain for this run, inherited by the node process it starts
os.environ.setdefault('ASLAM_BENCH_DOMAIN', str(random.randint(200, 229)))
os.environ['ROS_DOMAIN_ID'] = os.environ['ASLAM_BENCH_DOMAIN']
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
import results  # noqa: E402, I001 - bench/results.py, beside this script
from sensor_msgs.msg import LaserScan  # noqa: E402

from aslam_common import se2  # noqa: E402
from aslam_common.ros.qos import SENSOR_QOS  # noqa: E402
from aslam_sim.slam_recording import simulate  # noqa: E402
from aslam_slam import conversions  # noqa: E402
from aslam_slam.config import slam_config  # noqa: E402
from aslam_slam.core.slam import Slam  # noqa: E402
from aslam_slam.datasets.recording import Recording  # noqa: E402
from aslam_testing import NodeProcess, wait_for  # noqa: E402

RATES_HZ = (10.0, 20.0)
ROUTE = ((0.0, 0.0), (2.0, 0.4), (6.0, 0.4))     # the first 6 m of the paper corridor
SPEED_MPS = 0.4


def recordings(seconds):
    """Return {rate: Recording}: the drive at 20 Hz, and every second scan of it at 10 Hz."""
    rec = simulate('paper_corridor', route=ROUTE, speed_mps=SPEED_MPS, scan_hz=max(RATES_HZ),
                   odom_hz=2.0, seed=1)
    out = {}
    for rate in RATES_HZ:
        step = int(round(max(RATES_HZ) / rate))
        scans = rec.scans[::step][:int(seconds * rate)]
        out[rate] = Recording(rec.name, scans, rec.odometry, None, rec.laser_mount,
                              dict(rec.notes)).subset(0, len(scans))
    return out


def _start_pose(rec):
    return tuple(float(v) for v in rec.notes['start_pose'])


def offline_ms(rec):
    """Return the per-scan milliseconds of Slam.process_scan over the recording."""
    slam = Slam(slam_config({'initial_pose': list(_start_pose(rec))}))
    times = []
    for kind, item in rec.events():
        if kind == 'odom':
            slam.add_odometry(item.stamp_s, item.pose, item.twist)
            continue
        start = time.perf_counter()
        slam.process_scan(item.stamp_s, item.ranges_m, item.angles_rad, rec.laser_mount)
        times.append((time.perf_counter() - start) * 1e3)
    return np.asarray(times)


def _scan_msg(scan, stamp):
    msg = LaserScan()
    msg.header.frame_id = 'base_link'
    msg.header.stamp = conversions.time_msg(stamp)
    msg.angle_min, msg.angle_increment = scan.angle_min_rad, scan.angle_increment_rad
    msg.angle_max = scan.angle_min_rad + scan.angle_increment_rad * (len(scan.ranges_m) - 1)
    msg.range_min, msg.range_max = scan.range_min_m, scan.range_max_m
    msg.ranges = scan.ranges_m.astype(np.float32).tolist()
    return msg


def _odom_msg(sample, stamp):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    msg.header.stamp = conversions.time_msg(stamp)
    x, y, yaw = sample.pose
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = se2.yaw_to_quaternion(yaw)[2:]
    vx, vy, wz = sample.twist
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = vx, vy, wz
    return msg


@contextlib.contextmanager
def busy_loops(count):
    """Run count CPU-bound processes (a loaded machine) while the block runs."""
    procs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
             for _ in range(count)]
    try:
        yield
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def live(rec, rate_hz, log_dir):
    """Publish the recording to a fresh slam node in real time; return the measured row."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('slam_latency_bench', context=context)
    scan_pub = node.create_publisher(LaserScan, '/scan', SENSOR_QOS)
    odom_pub = node.create_publisher(Odometry, '/odom', 50)
    published, received = {}, {}       # stamp ns → monotonic s

    def on_pose(msg):
        received[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = time.monotonic()

    pose_sub = node.create_subscription(PoseWithCovarianceStamped, '/slam/pose', on_pose, 100)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    slam = NodeProcess('aslam_slam', 'slam', {'initial_pose': list(_start_pose(rec))},
                       log_dir=log_dir)
    try:
        spinner.start()
        assert wait_for(lambda: scan_pub.get_subscription_count() > 0
                        and odom_pub.get_subscription_count() > 0
                        and pose_sub.get_publisher_count() > 0, 30.0), slam.output()
        time.sleep(0.5)
        t_wall, t_mono = time.time(), time.monotonic()
        rec_t0 = rec.scans[0].stamp_s
        for kind, item in rec.events():
            dt = item.stamp_s - rec_t0
            delay = t_mono + dt - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            stamp = t_wall + dt
            if kind == 'odom':
                odom_pub.publish(_odom_msg(item, stamp))
                continue
            msg = _scan_msg(item, stamp)
            key = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            published[key] = time.monotonic()
            scan_pub.publish(msg)
        wait_for(lambda: len(received) >= len(published), 5.0)
        time.sleep(0.3)
    finally:
        code = slam.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    log = slam.output()
    busy = re.findall(r"'dropped_busy': (\d+)", log)
    latency = np.array([(received[k] - t) * 1e3 for k, t in published.items() if k in received])
    return {'rate_hz': rate_hz, 'scans': len(published), 'poses': len(latency),
            'dropped': len(published) - len(latency),
            'dropped_busy_node': int(busy[-1]) if busy else None,
            'latency_ms_p50': float(np.percentile(latency, 50)) if latency.size else None,
            'latency_ms_p99': float(np.percentile(latency, 99)) if latency.size else None,
            'latency_ms_max': float(latency.max()) if latency.size else None,
            'node_exit_code': code}


def _fmt(value, spec='.1f'):
    return '-' if value is None else format(value, spec)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=12.0,
                        help='seconds of scans per rate (default 12)')
    parser.add_argument('--hogs', type=int, default=2,
                        help='also run each rate with this many busy-loop processes beside the '
                             'node, as on a loaded 2-core machine (default 2; 0 = quiet only)')
    args = parser.parse_args(argv)
    load_start = results.machine()
    rows, offline = [], {}
    with tempfile.TemporaryDirectory(prefix='bench_slam_latency_') as tmp:
        for rate, rec in recordings(args.seconds).items():
            offline[rate] = offline_ms(rec)
            for hogs in sorted({0, args.hogs}):
                with busy_loops(hogs):
                    row = live(rec, rate, tmp)
                rows.append({'rate_hz': row.pop('rate_hz'), 'hogs': hogs, **row})
    base = np.concatenate(list(offline.values()))
    baseline = {'what': 'Slam.process_scan alone, offline, same scans',
                'scans': int(base.size),
                'per_scan_ms_p50': float(np.percentile(base, 50)),
                'per_scan_ms_p99': float(np.percentile(base, 99)),
                'per_scan_ms_max': float(base.max())}
    for row in rows:
        ms = offline[row['rate_hz']]
        row['offline_ms_p50'] = float(np.percentile(ms, 50))
        row['offline_ms_p99'] = float(np.percentile(ms, 99))
    print(f'slam scan-to-pose latency over DDS ({args.seconds:g} s of 720-beam scans per rate; '
          f'load {load_start["load_average_1min"]:.1f} on {load_start["cores"]} cores)')
    print('| rate | busy loops | scans | poses | dropped (node busy) | latency p50 / p99 / max ms '
          '| offline per-scan p50 / p99 ms |')
    print('|---|---|---|---|---|---|---|')
    for r in rows:
        print(f'| {r["rate_hz"]:g} Hz | {r["hogs"]} | {r["scans"]} | {r["poses"]} '
              f'| {r["dropped"]} '
              f'({_fmt(r["dropped_busy_node"], "d")}) | {_fmt(r["latency_ms_p50"])} / '
              f'{_fmt(r["latency_ms_p99"])} / {_fmt(r["latency_ms_max"])} | '
              f'{r["offline_ms_p50"]:.1f} / {r["offline_ms_p99"]:.1f} |')
    print(f'baseline (core alone, offline, {baseline["scans"]} scans): per scan p50 '
          f'{baseline["per_scan_ms_p50"]:.1f} ms, p99 {baseline["per_scan_ms_p99"]:.1f} ms')
    results.write('bench_slam_latency', rows, baseline, notes=(
        f'{args.seconds:g} s of 720-beam scans per rate along a simulated paper_corridor drive '
        f'({SPEED_MPS} m/s), published to a real slam node over DDS; latency = scan publish to '
        'the /slam/pose of that stamp; the baseline is the SLAM core alone on the same scans.'))
    return 0 if all(r['poses'] for r in rows) else 1


if __name__ == '__main__':
    raise SystemExit(main())

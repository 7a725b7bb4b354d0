"""Benchmark the LD-OEM 1000 driver: decode rate, publish latency, reconnect time, fuzzing.

    source scripts/activate.sh && python bench/bench_lidar.py

Prints one table. Decode: full-resolution range+echo profiles (2881 points, format 0x3DFF)
through the stream decoder and profile parser, against a naive baseline (byte-wise header
search and XOR, one struct.unpack per word) measured in the same run. Latency: from the
emulator's last written byte of a profile to the LaserScan, in process (core path) and through
the ld_oem_driver node and DDS. Reconnect: from a dropped link, and from the device coming
back after a power-off, to the next scan. Fuzz: mutated and random streams
(aslam_testing/usp_streams.py) through decoder, parsers and scan conversion; anything but
UspError counts.
Targets (issue 3): >= 2000 profiles/s, p99 <= 2 ms, reconnect <= 2 s, 1e5 fuzz cases, 0 errors.
"""

import bisect
import multiprocessing
import os
import pathlib
import statistics
import struct
import subprocess
import sys
import threading
import time

import numpy as np

from aslam_lidar_driver.core.config import DriverConfig
from aslam_lidar_driver.core.driver_loop import DriverLoop
from aslam_lidar_driver.core.scan import profile_to_scan
from aslam_sim.ld_oem.device import LdOemDevice
from aslam_sim.ld_oem_emulator import LdOemEmulator, WallClock
from aslam_testing.usp_streams import StreamFuzzer, parse_reply
from aslam_usp.codec import StreamDecoder, encode_telegram
from aslam_usp.profile import Profile, Sector, build_profile, parse_profile
from aslam_usp.replies import plausible_reply

ROOT = pathlib.Path(__file__).resolve().parent.parent

FULL_POINTS = 2881
FUZZ_CASES = 100_000
FUZZ_BUDGET_S = 28.0
ROWS = []


def row(metric, value, unit, target=''):
    ROWS.append((metric, value, unit, target))


def full_profile_frame():
    """Return one USP telegram holding a 0..360 deg sector at 0.125 deg with echo."""
    rng = np.random.default_rng(0)
    sector = Sector(0, 2, FULL_POINTS, 1000, 0,
                    rng.integers(256, 60000, FULL_POINTS).astype(np.uint16), None,
                    rng.integers(0, 4000, FULL_POINTS).astype(np.uint16), 1199, 5760 % 5760)
    return encode_telegram(build_profile(Profile(0x3DFF, [sector], 1, 1, 0, bytes(4))))


def naive_decode(stream):
    """Baseline: byte-wise header search and XOR, one struct.unpack per word."""
    out = []
    i = 0
    while i + 8 <= len(stream):
        if stream[i:i + 4] != b'\x02USP':
            i += 1
            continue
        (length,) = struct.unpack('>I', stream[i + 4:i + 8])
        payload = stream[i + 8:i + 8 + length]
        check = 0
        for byte in payload:
            check ^= byte
        if check != stream[i + 8 + length]:
            i += 1
            continue
        (n,) = struct.unpack('>H', payload[16:18])  # POINTNUM of sector 0
        pos = 22  # after the profile words and SECTORNUM .. STARTDIR
        ranges, echoes = [], []
        for _ in range(n):
            (r,) = struct.unpack('>H', payload[pos:pos + 2])
            (e,) = struct.unpack('>H', payload[pos + 2:pos + 4])
            ranges.append(r / 256.0)
            echoes.append(e)
            pos += 4
        out.append((ranges, echoes))
        i += 9 + length
    return out


def rate(fn, budget_s=1.5):
    """Return calls per second of fn over about budget_s."""
    fn()
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < budget_s:
        fn()
        count += 1
    return count / (time.perf_counter() - start)


def bench_decode():
    frame = full_profile_frame()
    decoder = StreamDecoder(validator=plausible_reply)

    def ours():
        (payload,) = decoder.feed(frame)
        return parse_profile(payload)

    profile = ours()
    assert np.array_equal(profile.sectors[0].distance_raw / 256.0,
                          np.array(naive_decode(frame)[0][0]))
    row('decode 2881-point range+echo profile (ours)', f'{rate(ours):.0f}', 'profiles/s',
        '>= 2000')
    converted = rate(lambda: profile_to_scan(ours(), 2, 5, 250.0))
    row('  + conversion to LaserScan fields', f'{converted:.0f}', 'profiles/s')
    row('decode baseline (naive struct.unpack per point)',
        f'{rate(lambda: naive_decode(frame), 1.0):.0f}', 'profiles/s')


def _percentiles(samples_s):
    ms = np.asarray(samples_s) * 1000.0
    return np.percentile(ms, 50), np.percentile(ms, 99), len(ms)


def _latencies(sent_times, received_times):
    """Match each receipt to the last profile sent before it."""
    sent = sorted(sent_times)
    out = []
    for r in received_times:
        k = bisect.bisect_right(sent, r) - 1
        if k >= 0:
            out.append(r - sent[k])
    return out


def _serve(speed, to_parent, stop):
    emu = LdOemEmulator(ranges_fn=lambda a: 2.0 + np.cos(a), clock=WallClock(speed=speed))
    emu.start()
    to_parent.put(emu.port)
    stop.wait(60.0)
    emu.stop()
    to_parent.put(list(emu.profile_times))


class EmulatorProcess:
    """The emulator in a child process, so it does not share the GIL with what it measures."""

    def __init__(self, speed):
        ctx = multiprocessing.get_context('fork')
        self._queue, self._stop = ctx.Queue(), ctx.Event()
        self._proc = ctx.Process(target=_serve, args=(speed, self._queue, self._stop))
        self._proc.start()
        self.port = self._queue.get(timeout=20.0)

    def finish(self):
        """Stop the emulator; return the monotonic times at which profiles were sent."""
        self._stop.set()
        times = self._queue.get(timeout=20.0)
        self._proc.join(10.0)
        return times


def bench_latency_in_process():
    emu = EmulatorProcess(speed=10)
    cfg = DriverConfig(host='127.0.0.1', port=emu.port, echo=True)
    received = []
    loop = DriverLoop(cfg, lambda fields, stamp: received.append(time.monotonic()), time.time)
    loop.start()
    time.sleep(3.0)
    loop.stop()
    p50, p99, n = _percentiles(_latencies(emu.finish(), received[5:]))
    row(f'latency last byte -> scan fields, core path (n={n})', f'{p50:.2f} / {p99:.2f}',
        'ms p50 / p99')


def bench_latency_node():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import LaserScan

    emu = EmulatorProcess(speed=5)
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    exe = ROOT / 'install' / 'aslam_lidar_driver' / 'lib' / 'aslam_lidar_driver' / 'ld_oem_driver'
    proc = subprocess.Popen([sys.executable, str(exe), '--ros-args', '-p', 'host:=127.0.0.1',
                             '-p', f'port:={emu.port}', '-p', 'echo:=true'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    os.environ.update(ROS_DOMAIN_ID=env['ROS_DOMAIN_ID'],
                      ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    rclpy.init()
    node = rclpy.create_node('bench_lidar')
    received = []
    node.create_subscription(LaserScan, 'scan', lambda m: received.append(time.monotonic()),
                             qos_profile_sensor_data)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        deadline = time.monotonic() + 20.0
        while len(received) < 20 and time.monotonic() < deadline:
            time.sleep(0.1)
        first = len(received)
        time.sleep(5.0)
        last = len(received)
    finally:
        proc.send_signal(2)
        proc.wait(10)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        sent = emu.finish()
    p50, p99, n = _percentiles(_latencies(sent, received[first:last]))
    row(f'latency last byte -> LaserScan via node + DDS (n={n})', f'{p50:.2f} / {p99:.2f}',
        'ms p50 / p99', 'p99 <= 2')


def bench_reconnect():
    emu = LdOemEmulator(ranges_fn=lambda a: 2.0 + np.cos(a)).start()
    cfg = DriverConfig(host='127.0.0.1', port=emu.port)
    received = []
    loop = DriverLoop(cfg, lambda fields, stamp: received.append(time.monotonic()), time.time)
    loop.start()

    def next_scan_after(t, timeout_s=10.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if received and received[-1] > t:
                return received[-1] - t
            time.sleep(0.005)
        return float('nan')

    next_scan_after(0.0)
    drops = []
    for _ in range(5):
        t = time.monotonic()
        emu.drop_connection()
        drops.append(next_scan_after(t))
    comebacks = []
    for _ in range(2):
        emu.set_online(False)
        time.sleep(2.0)  # long enough for the backoff to reach its maximum
        t = time.monotonic()
        emu.set_online(True)
        comebacks.append(next_scan_after(t))
    loop.stop()
    emu.stop()
    row('reconnect after a dropped link (5 trials)',
        f'{statistics.median(drops):.2f} / {max(drops):.2f}', 's median / max', '<= 2')
    row('reconnect after device power-on (2 trials)',
        f'{statistics.median(comebacks):.2f} / {max(comebacks):.2f}', 's median / max', '<= 2')


def _driver_consume(payload):
    """Parse a payload as the driver does, converting profiles to scan fields."""
    parsed = parse_reply(payload)
    if isinstance(parsed, Profile):
        profile_to_scan(parsed, 8, 10, 250.0, echo=True)


def _fuzz_worker(args):
    seed, cases, budget_s = args
    import random

    fuzzer = StreamFuzzer(LdOemDevice, _driver_consume)
    rng = random.Random(seed)
    pool = fuzzer.pool(seed)
    unexpected, largest, done = 0, 0, 0
    deadline = time.monotonic() + budget_s
    while done < cases and time.monotonic() < deadline:
        errors, buffered = fuzzer.run_case(fuzzer.make_case(rng, pool), rng)
        unexpected += len(errors)
        largest = max(largest, buffered)
        done += 1
    return done, unexpected, largest


def bench_fuzz():
    workers = 2
    jobs = [(seed, FUZZ_CASES // workers, FUZZ_BUDGET_S) for seed in range(workers)]
    with multiprocessing.get_context('fork').Pool(workers) as pool:
        results = pool.map(_fuzz_worker, jobs)
    done = sum(r[0] for r in results)
    unexpected = sum(r[1] for r in results)
    largest = max(r[2] for r in results)
    row(f'fuzzed streams ({workers} processes, {FUZZ_BUDGET_S:.0f} s cap)', f'{done}',
        'cases', '1e5')
    row('  unexpected exceptions (not UspError)', f'{unexpected}', 'count', '0')
    row('  largest decoder buffer', f'{largest}', 'bytes', '<= 20009')


def main():
    start = time.monotonic()
    bench_decode()
    bench_latency_in_process()
    bench_latency_node()
    bench_reconnect()
    bench_fuzz()
    width = max(len(r[0]) for r in ROWS)
    print(f'{"metric":<{width}}  {"value":>15}  {"unit":<15}  target')
    print('-' * (width + 46))
    for metric, value, unit, target in ROWS:
        print(f'{metric:<{width}}  {value:>15}  {unit:<15}  {target}')
    load = ', '.join(f'{v:.1f}' for v in os.getloadavg())
    print(f'(bench_lidar finished in {time.monotonic() - start:.0f} s; load average {load} '
          f'on {os.cpu_count()} cores)')
    from results import write as write_results
    write_results('bench_lidar', [dict(zip(('metric', 'value', 'unit', 'target'), r))
                                  for r in ROWS],
                  baseline={'decode': 'naive decoder (struct.unpack per point), same run'},
                  notes='Full-resolution range+echo profiles (2881 points); latency from the '
                        "emulator's last written byte; targets from the driver's issue.")


if __name__ == '__main__':
    main()

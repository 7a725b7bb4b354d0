"""Run the SLAM core over a Recording as fast as possible and gather the figures.

The offline tool, the tests and the benchmark all go through ``run``, so what they measure
is what the node runs (the same Slam object, fed in time order).
"""

from dataclasses import dataclass, replace
import json
import os
import pathlib
import time

import numpy as np

from aslam_common import map_io
from aslam_slam import evaluation
from aslam_slam.core.slam import Slam


@dataclass
class RunResult:
    """The SLAM state after a run, plus timings."""

    slam: Slam
    wall_s: float
    timing_ms: dict          # stage → (N,) per-scan milliseconds
    scans: int
    skipped_scans: int
    duration_s: float        # recording time span
    cpu_s: float = 0.0       # process CPU time of the run (robust on a shared machine)
    finalize: dict = None    # statistics of Slam.finalize (None: it did not run)
    finalize_s: float = 0.0  # its wall time, not in wall_s (the node never runs it)
    finalize_cpu_s: float = 0.0

    @property
    def total_s(self):
        """Wall time of the whole offline run: every scan, then the global pass."""
        return self.wall_s + self.finalize_s

    @property
    def real_time_factor(self):
        """Recording time / wall time of the whole run, global pass included."""
        return self.duration_s / self.total_s if self.total_s > 0 else float('inf')

    @property
    def real_time_factor_scans(self):
        """Recording time / wall time of the per-scan part alone (what the node runs)."""
        return self.duration_s / self.wall_s if self.wall_s > 0 else float('inf')

    @property
    def real_time_factor_cpu(self):
        """As real_time_factor, from process CPU time (robust on a shared machine)."""
        cpu = self.cpu_s + self.finalize_cpu_s
        return self.duration_s / cpu if cpu > 0 else float('inf')


def run(recording, config, use_odometry=True, initial_pose=None, finalize=True,
        progress=None, after_scans=None):
    """Feed every odometry sample and scan of the recording, in time order, to a new Slam.

    With finalize, Slam.finalize (the global pass, scans alone) runs after the last scan;
    its time is kept apart (finalize_s) and counted in the real-time factor
    (real_time_factor_scans leaves it out: what the node, which never runs it, achieves).
    progress: a callable taking a line of text, called every 10 % of the scans and around
    the global pass (offline_slam prints them on stderr). after_scans(slam), if given, is
    called after the last scan and before the global pass (the benchmark measures the
    trajectory there), outside the timings.
    """
    say = progress or (lambda _line: None)
    total = len(recording.scans)
    step = max(total // 10, 1)
    seen = 0
    if initial_pose is None and recording.reference is not None and len(recording.reference):
        initial_pose = tuple(recording.reference[0, 1:])
    config = replace(config, use_odometry=use_odometry and bool(recording.odometry),
                     initial_pose=tuple(initial_pose) if initial_pose is not None
                     else config.initial_pose)
    slam = Slam(config)
    timings = {}
    skipped = 0
    start = time.perf_counter()
    cpu_start = time.process_time()
    for kind, item in recording.events():
        if kind == 'odom':
            if config.use_odometry:
                slam.add_odometry(item.stamp_s, item.pose, item.twist)
            continue
        result = slam.process_scan(item.stamp_s, item.ranges_m, item.angles_rad,
                                   recording.laser_mount)
        seen += 1
        if seen % step == 0:
            say(f'{seen} / {total} scans, {slam.keyframes} keyframes, '
                f'{slam.loop_closures} loop closures')
        if result is None:
            skipped += 1
            continue
        for stage, ms in result.timing_ms.items():
            timings.setdefault(stage, []).append(ms)
        if result.keyframe:                      # grid updates happen on keyframes only
            timings.setdefault('map_keyframes', []).append(result.timing_ms['map'])
    stats = None
    cpu_pass = 0.0
    pass_due = finalize and slam.global_pass_due()
    if not pass_due:             # (the pass rebuilds the grid itself, at the poses it leaves)
        slam.grid()              # a final rebuild after the last loop closures counts too
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    if after_scans is not None:
        after_scans(slam)
    if pass_due:
        say(f'global pass over {slam.keyframes} keyframes (scans alone only) ...')
        cpu_start = time.process_time()
        stats = slam.finalize()
        cpu_pass = time.process_time() - cpu_start
        say(f'global pass: {stats}')
    elif finalize:
        say('global pass: not needed (odometry, or loop closure off)')
    return RunResult(slam, wall, {k: np.asarray(v) for k, v in timings.items()},
                     len(recording.scans), skipped, recording.duration_s, cpu, stats,
                     stats['seconds'] if stats is not None else 0.0, cpu_pass)


def percentiles(values_ms):
    """Return median / p90 / p99 / max of per-scan times (ms)."""
    v = np.asarray(values_ms, dtype=float)
    if v.size == 0:
        return {}
    return {'median': float(np.median(v)), 'p90': float(np.percentile(v, 90)),
            'p99': float(np.percentile(v, 99)), 'max': float(v.max())}


def report(result, recording, extra=None):
    """Return the report dict (what report.json holds)."""
    slam = result.slam
    traj = slam.trajectory()
    out = {
        'recording': recording.name,
        'format': recording.notes.get('format'),
        'scans': result.scans,
        'scans_processed': slam.scans_processed,
        'scans_skipped': result.skipped_scans,
        'keyframes': slam.keyframes,
        'loop_closures': slam.loop_closures,
        'global_pass': result.finalize,
        'global_pass_s': result.finalize_s,
        'used_odometry': slam.config.use_odometry,
        'processing_s': result.total_s,          # every scan, then the global pass
        'scans_s': result.wall_s,                 # the per-scan part alone
        'recording_s': result.duration_s,
        'real_time_factor': result.real_time_factor,               # global pass included
        'real_time_factor_scans': result.real_time_factor_scans,   # without it
        'processing_cpu_s': result.cpu_s + result.finalize_cpu_s,
        'real_time_factor_cpu': result.real_time_factor_cpu,
        'per_scan_ms': {stage: percentiles(v) for stage, v in result.timing_ms.items()},
        'path_length_m': evaluation.path_length(traj[:, 1:3]),
        # localisation trust (core/health.py): lost = some part of the trajectory is not
        # trusted (scans in LOST: tracked by odometry, kept out of the map)
        'lost': slam.health.lost_scans > 0,
        'lost_scans': slam.health.lost_scans,
        'degraded_scans': slam.health.degraded_scans,
        'localisation': slam.health.summary(),
        'grid': {'width': slam.grid().width, 'height': slam.grid().height,
                 'resolution': slam.grid().resolution},
    }
    if recording.reference is not None and len(recording.reference):
        try:
            ate = evaluation.ate(traj, recording.reference)
            ate.pop('alignment')
            out['vs_recording_poses'] = ate
        except ValueError:
            pass
    out.update(extra or {})
    return out


def write_outputs(out_dir, result, recording, extra=None):
    """Write trajectory.tum, map.pgm + map.yaml and report.json into out_dir."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    evaluation.write_tum(out / 'trajectory.tum', result.slam.trajectory())
    grid = result.slam.grid()
    map_io.save_map(out / 'map', grid.to_ros_values(trinary=False), grid.resolution,
                    grid.origin_xy)
    data = report(result, recording, extra)
    tmp = out / '.report.json.tmp'
    tmp.write_text(json.dumps(data, indent=2, default=float) + '\n')
    os.replace(tmp, out / 'report.json')
    return data

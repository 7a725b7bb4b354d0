"""SLAM benchmark: full real logs and the simulated corridor, one table with baselines.

Rows (all measured in this run; the accuracy jobs share two worker processes, then the two
Intel runs that give the real-time factor run one at a time, alone, in this process):
- Intel (910 scans, GMapping-corrected poses as reference): ATE RMSE from scans alone, with
  loop closure, and over the first 760 scans (before the robot enters the unmapped centre,
  where single scans cannot fix the pose); baseline: the previous design (no ambiguity
  handling, local map never rebuilt, no keyframe search: coarse_ambiguity_gap 0,
  local_map_keyframes 0, s2s_keyframes 0);
  published for Intel (Kümmerle et al. 2009, mean relative error): scan matching 0.22 m,
  GMapping 0.070 m, graph mapping 0.031 m. Then the global pass (Slam.finalize: wide loop
  search, robust optimisation) on the same run: ATE before and after it, and its seconds.
  ``--gaps`` adds a table of both at coarse_ambiguity_gap 0.02, 0.025, ..., 0.06 (the front end
  is chaotic across these), with the front end's worst heading error after scan 760 (the
  once-visited centre, entered at 1 m and 3–4 s per scan), which decides whether the pass can
  repair the run: its candidates are the keyframes within 10 m of the estimate.
- Intel with a drifted copy of its odometry (2 % scale, 0.01 rad/m yaw bias, noise); baselines:
  that odometry alone, and scans alone.
- MIT CSAIL (1988 scans, raw odometry): revisit consistency (median distance between scans of
  the same place and heading taken ≥ 30 keyframes apart; a broken loop doubles walls) and path
  length; baseline: the raw odometry. Peak RSS at half and at the end shows memory is bounded.
  ``--thresholds`` adds it at KISS-ICP initial thresholds 0.9 … 1.2 m (the default is 1.0),
  where loops break or hold by chance.
- BreezySLAM exp1 with its wheel ticks: path length ratio and revisit consistency.
- A featureless 40 m × 2 m corridor, 12 m range (the issue's KISS-ICP measurement: 30 m seen
  as 9–12 m): distance travelled as estimated; baseline plain KISS-ICP.
- aslam_sim paper_corridor, 30 m with wheel slip, LoRa-rate (2 Hz) odometry: final and RMS error
  vs ground truth; baselines: wheel odometry alone, and plain KISS-ICP (its KissICP class,
  constant-velocity prediction, deskew off) on the same scans.
- Per-scan times: registration (720-beam sim scans), grid update per integrated scan, and the
  offline real-time factor on Intel (wall and CPU): scans alone with the global pass
  (recording time / (per-scan part + pass), what offline_slam's report.json gives), baseline
  the per-scan part alone.

    python bench/bench_slam.py
"""

import argparse
import concurrent.futures as cf
import dataclasses
import multiprocessing
import os
import pathlib
import resource
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
LOGS = ROOT.parent / 'shared' / 'data' / 'logs'


INTEL_HEAD = 760     # Intel scans before the first single-scan-unresolvable place


def _rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def job_intel(mode, gap=None):
    from aslam_slam import evaluation, pipeline
    from aslam_slam.core.slam import SlamConfig
    from aslam_slam.datasets import carmen
    from aslam_slam.datasets.recording import OdometrySample
    rec = carmen.read(LOGS / 'intel-corrected.log.gz')
    ref = rec.reference
    out = {}
    if mode == 'odom':
        drift = evaluation.drifted_odometry(ref[:, 1:], seed=1)
        rec = dataclasses.replace(rec, odometry=[OdometrySample(t, tuple(p))
                                                 for t, p in zip(ref[:, 0], drift)])
        out['baseline'] = evaluation.ate(np.column_stack((ref[:, 0], drift)), ref)['rmse_m']
    config = SlamConfig(coarse_ambiguity_gap=0.0, local_map_keyframes=0, s2s_keyframes=0) \
        if mode == 'scans_old' else SlamConfig()
    if gap is not None:
        config = dataclasses.replace(config, coarse_ambiguity_gap=gap)
    before = {}

    def measure(slam):
        # Scans alone break down where the robot enters the unmapped centre (scan ~761,
        # little overlap) and goes down its 1 m corridor (~823): the figure before that, apart.
        traj = slam.trajectory()
        head = evaluation.ate(traj[:INTEL_HEAD], ref[:INTEL_HEAD])
        before.update(ate_head=head['rmse_m'], ate=evaluation.ate(traj, ref)['rmse_m'],
                      tail_yaw_deg=_tail_heading_deg(traj, ref, head['alignment']))

    # as offline_slam runs it: every scan, then (scans alone) the global pass
    run = pipeline.run(rec, config, use_odometry=mode == 'odom', finalize=mode == 'scans',
                       after_scans=measure)
    out.update(before, loops=run.slam.loop_closures, rtf=run.real_time_factor_scans,
               rtf_cpu=run.cpu_s and run.duration_s / run.cpu_s, wall=run.wall_s)
    if mode == 'scans':
        stats = run.finalize
        traj = run.slam.trajectory()
        out.update(pass_s=run.finalize_s, pass_closures=run.slam.global_closures,
                   rtf_total=run.real_time_factor, rtf_total_cpu=run.real_time_factor_cpu,
                   pass_cpu=run.finalize_cpu_s,
                   pass_ate=evaluation.ate(traj, ref)['rmse_m'],
                   pass_head=evaluation.ate(traj[:INTEL_HEAD], ref[:INTEL_HEAD])['rmse_m'],
                   pass_ran=stats is not None,
                   pass_isolated=len(stats['isolated']) if stats else 0)
    return mode if gap is None else f'gap {gap}', out


def _tail_heading_deg(traj, ref, alignment, window=20):
    """Worst |median heading error| (degrees) over windows of scans after INTEL_HEAD.

    The trajectory is put on the reference by the alignment of its first INTEL_HEAD scans.
    """
    from aslam_common import se2
    from aslam_slam import evaluation
    i, j = evaluation.associate(traj[:, 0], ref[:, 0], 0.05)
    keep = i >= INTEL_HEAD
    err = se2.wrap_angle(traj[i[keep], 3] + alignment[2] - ref[j[keep], 3])
    med = [abs(float(np.median(err[k:k + window]))) for k in range(0, len(err), window)]
    return float(np.degrees(max(med))) if med else 0.0


def _odometry_at(rec, stamps):
    t = np.array([o.stamp_s for o in rec.odometry])
    poses = np.array([o.pose for o in rec.odometry])
    return poses[np.clip(np.searchsorted(t, stamps), 0, len(t) - 1)]


def job_csail(threshold=None):
    from aslam_slam import evaluation
    from aslam_slam.core.slam import Slam, SlamConfig
    from aslam_slam.datasets import carmen
    rec = carmen.read(LOGS / 'mit-csail.clf')
    config = SlamConfig(initial_pose=tuple(rec.reference[0, 1:]))
    if threshold is not None:
        config = dataclasses.replace(config, registration=dataclasses.replace(
            config.registration, initial_threshold_m=threshold))
    slam = Slam(config)
    rss_half = None
    t0 = time.perf_counter()
    for kind, item in rec.events():
        if kind == 'odom':
            slam.add_odometry(item.stamp_s, item.pose, item.twist)
        else:
            slam.process_scan(item.stamp_s, item.ranges_m, item.angles_rad, rec.laser_mount)
            if slam.scans_processed == len(rec.scans) // 2:
                slam.grid()
                rss_half = _rss_mb()
    slam.grid()
    wall = time.perf_counter() - t0
    points = slam.keyframe_points()
    kw = {'min_gap_scans': 30, 'radius_m': 2.0}
    mine = evaluation.revisit_consistency(slam.keyframe_poses(), points, **kw)
    raw = evaluation.revisit_consistency(_odometry_at(rec, slam.keyframe_stamps()), points, **kw)
    odo = np.array([o.pose for o in rec.odometry])
    return 'csail' if threshold is None else f'csail {threshold}', {
        'revisit': mine['median_m'], 'revisit_inliers': mine['inlier_fraction'],
        'pairs': mine['pairs'],
        'baseline': raw['median_m'], 'baseline_inliers': raw['inlier_fraction'],
        'length': evaluation.path_length(slam.trajectory()[:, 1:3]),
        'odo_length': evaluation.path_length(odo[:, :2]), 'loops': slam.loop_closures,
        'rss_half': rss_half, 'rss_end': _rss_mb(), 'wall': wall, 'rtf': rec.duration_s / wall,
        'grid': slam.grid().shape}


def job_breezy(_):
    from aslam_slam import evaluation, pipeline
    from aslam_slam.core.slam import SlamConfig
    from aslam_slam.datasets import breezy
    rec = breezy.read(LOGS / 'exp1.dat')
    run = pipeline.run(rec, SlamConfig(range_max_m=6.0, no_return_clear_m=0.0))
    odo = np.array([o.pose for o in rec.odometry])
    own = evaluation.revisit_consistency(run.slam.keyframe_poses(), run.slam.keyframe_points(),
                                         min_gap_scans=20)
    raw = evaluation.revisit_consistency(_odometry_at(rec, run.slam.keyframe_stamps()),
                                         run.slam.keyframe_points(), min_gap_scans=20)
    return 'breezy', {'ratio': evaluation.path_length(run.slam.trajectory()[:, 1:3])
                          / evaluation.path_length(odo[:, :2]),
                          'revisit': own['median_m'], 'baseline': raw['median_m'],
                          'loops': run.slam.loop_closures, 'rtf': run.real_time_factor}


def job_sim(_):
    from aslam_sim.slam_recording import odometry_in_world, simulate
    from aslam_slam import evaluation, pipeline
    from aslam_slam.core.slam import SlamConfig
    rec = simulate('paper_corridor')
    truth = rec.reference
    run = pipeline.run(rec, SlamConfig(initial_pose=rec.notes['start_pose']))
    err = np.hypot(*(run.slam.trajectory()[:, 1:3] - truth[:, 1:3]).T)
    odo = odometry_in_world(rec)
    i, j = evaluation.associate(truth[:, 0], odo[:, 0], 0.005)
    odo_err = np.hypot(*(odo[j, 1:3] - truth[i, 1:3]).T)
    # Plain KISS-ICP on the same scans (what the issue measured in a corridor).
    kiss, kiss_times = evaluation.plain_kiss_icp(rec, 30.0)
    kiss_err = np.hypot(*(kiss[:, :2] - truth[:, 1:3]).T)
    return 'sim', {
        'final': err[-1], 'rms': float(np.sqrt(np.mean(err ** 2))), 'odo_final': odo_err[-1],
        'odo_rms': float(np.sqrt(np.mean(odo_err ** 2))), 'kiss_final': kiss_err[-1],
        'kiss_rms': float(np.sqrt(np.mean(kiss_err ** 2))), 'distance': rec.notes['distance_m'],
        'reg_ms': float(np.median(run.timing_ms['registration'])),
        'reg_p90': float(np.percentile(run.timing_ms['registration'], 90)),
        'kiss_ms': float(np.median(kiss_times)),
        'map_ms': float(np.median(run.timing_ms['map_keyframes'])),
        'map_p90': float(np.percentile(run.timing_ms['map_keyframes'], 90)),
        'total_ms': float(np.median(run.timing_ms['total']))}


def job_featureless(_):

    from aslam_sim.slam_recording import (
        STRAIGHT_ROUTE,
        featureless_corridor,
        odometry_in_world,
        simulate,
    )
    from aslam_slam import evaluation, pipeline
    from aslam_slam.core.slam import SlamConfig
    rec = simulate(featureless_corridor(), STRAIGHT_ROUTE, range_max_m=12.0)
    truth = rec.reference
    run = pipeline.run(rec, SlamConfig(range_max_m=12.0))
    final = float(np.hypot(*(run.slam.trajectory()[-1, 1:3] - truth[-1, 1:3])))
    odo = odometry_in_world(rec)
    kiss, _ = evaluation.plain_kiss_icp(rec, 12.0)
    return 'featureless', {'final': final, 'travel': truth[-1, 1] - truth[0, 1],
                           'odo_final': float(np.hypot(*(odo[-1, 1:3] - truth[-1, 1:3]))),
                           'kiss_x': float(kiss[-1, 0]),
                           'ours_x': float(run.slam.trajectory()[-1, 1])}


JOBS = ((job_csail, None), (job_intel, 'scans_old'), (job_sim, None), (job_featureless, None),
        (job_breezy, None))
ALONE = ((job_intel, 'scans'), (job_intel, 'odom'))     # timed with nothing else of ours running
GAPS = tuple(round(0.02 + 0.005 * k, 3) for k in range(9))   # 0.02 … 0.06
THRESHOLDS = (0.9, 0.95, 0.99, 1.0, 1.01, 1.05, 1.1, 1.2)     # KISS-ICP initial threshold, m


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--gaps', action='store_true',
                   help='also Intel scans alone at coarse_ambiguity_gap 0.02, 0.025, ..., 0.06')
    p.add_argument('--thresholds', action='store_true',
                   help='also MIT CSAIL at KISS-ICP initial thresholds 0.9 ... 1.2 m')
    args, _ = p.parse_known_args(argv)
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    ctx = multiprocessing.get_context('spawn')
    extra = tuple((job_intel, 'scans', g) for g in GAPS) if args.gaps else ()
    extra += tuple((job_csail, t) for t in THRESHOLDS if t != 1.0) if args.thresholds else ()
    with cf.ProcessPoolExecutor(args.workers, mp_context=ctx, max_tasks_per_child=1) as pool:
        results = dict(f.result() for f in [pool.submit(fn, *a) for fn, *a in (*JOBS, *extra)])
    with cf.ProcessPoolExecutor(1, mp_context=ctx, max_tasks_per_child=1) as alone:
        for fn, a in ALONE:                 # one at a time: the RTF without contention
            results.update([alone.submit(fn, a).result()])
    r = results
    rows = [
        ('Intel, scans alone', 'ATE RMSE m', r['scans']['ate'],
         f'{r["scans_old"]["ate"]:.3f} previous design; published: scan matching 0.22,',
         f'≤ 0.10; GMapping 0.070, graph 0.031; first {INTEL_HEAD} scans '
         f'{r["scans"]["ate_head"]:.3f} (previous design {r["scans_old"]["ate_head"]:.3f})'),
        ('Intel, scans alone, global pass', 'ATE RMSE m', r['scans']['pass_ate'],
         f'{r["scans"]["ate"]:.3f} before the pass (same run)',
         f'pass {r["scans"]["pass_s"]:.1f} s, {r["scans"]["pass_closures"]} closures, '
         f'{r["scans"]["pass_isolated"]} keyframes re-placed; first '
         f'{INTEL_HEAD} scans {r["scans"]["pass_head"]:.3f} (was {r["scans"]["ate_head"]:.3f})'),
        ('Intel, drifted odometry', 'ATE RMSE m', r['odom']['ate'],
         f'{r["odom"]["baseline"]:.3f} odometry, {r["scans"]["ate"]:.3f} scans alone', ''),
        ('MIT CSAIL, raw odometry', 'revisit median m', r['csail']['revisit'],
         f'{r["csail"]["baseline"]:.3f} (odometry)',
         f'{r["csail"]["pairs"]} revisits, inliers {r["csail"]["revisit_inliers"]:.2f} vs '
         f'{r["csail"]["baseline_inliers"]:.2f}'),
        ('MIT CSAIL', 'path length m', r['csail']['length'],
         f'{r["csail"]["odo_length"]:.1f} (odometry)', f'{r["csail"]["loops"]} loop closures'),
        ('MIT CSAIL', 'peak RSS MB (half / end)', r['csail']['rss_end'],
         f'{r["csail"]["rss_half"]:.0f} at 994 scans', f'grid {r["csail"]["grid"]}'),
        ('BreezySLAM exp1, wheel ticks', 'revisit median m', r['breezy']['revisit'],
         f'{r["breezy"]["baseline"]:.3f} (odometry)',
         f'path / odometry path {r["breezy"]["ratio"]:.2f}'),
        ('sim corridor, slip', f'final error m ({r["sim"]["distance"]:.1f} m)',
         r['sim']['final'], f'{r["sim"]["odo_final"]:.3f} odometry, '
         f'{r["sim"]["kiss_final"]:.2f} KISS-ICP alone', '≤ 0.10'),
        ('sim corridor, slip', 'RMS error m', r['sim']['rms'],
         f'{r["sim"]["odo_rms"]:.3f} odometry, {r["sim"]["kiss_rms"]:.2f} KISS-ICP alone', ''),
        ('featureless corridor, 12 m', f'travel seen m (true {r["featureless"]["travel"]:.1f})',
         r['featureless']['ours_x'], f'{r["featureless"]["kiss_x"]:.1f} KISS-ICP alone',
         f'final error {r["featureless"]["final"]:.3f} m, odometry '
         f'{r["featureless"]["odo_final"]:.3f} m'),
        ('registration, 720 beams', 'median ms', r['sim']['reg_ms'],
         f'{r["sim"]["kiss_ms"]:.2f} (KissICP.register_frame)',
         f'≤ 5; p90 {r["sim"]["reg_p90"]:.2f}'),
        ('grid update, 720 beams', 'median ms per scan', r['sim']['map_ms'], '',
         f'≤ 10; p90 {r["sim"]["map_p90"]:.2f}'),
        ('offline, Intel scans alone + pass', 'real-time factor', r['scans']['rtf_total'],
         f'{r["scans"]["rtf"]:.0f}× per-scan part alone ({r["scans"]["wall"]:.1f} s)',
         f'≥ 100, run alone; CPU {r["scans"]["rtf_total_cpu"]:.0f}×; pass '
         f'{r["scans"]["pass_s"]:.1f} s wall, {r["scans"]["pass_cpu"]:.1f} s CPU'),
        ('offline, Intel scans alone', 'real-time factor', r['scans']['rtf'],
         f'CPU {r["scans"]["rtf_cpu"]:.0f}×; previous design {r["scans_old"]["rtf_cpu"]:.0f}× '
         'CPU (in the pool)', 'per-scan part (what the node runs)'),
        ('offline, Intel with odometry', 'real-time factor', r['odom']['rtf'],
         f'CPU {r["odom"]["rtf_cpu"]:.0f}×', '≥ 100, run alone'),
    ]
    head = ('case', 'metric', 'aslam_slam', 'baseline (same run)', 'target / note')
    table = [head] + [(a, b, f'{c:.3f}' if isinstance(c, float) and c < 100 else f'{c:.0f}',
                       d, e) for a, b, c, d, e in rows]
    widths = [max(len(str(row[k])) for row in table) for k in range(len(head))]
    for n, row in enumerate(table):
        print(' | '.join(str(v).ljust(w) for v, w in zip(row, widths)))
        if n == 0:
            print('-+-'.join('-' * w for w in widths))
    if args.gaps:
        print('\nIntel scans alone | ATE before pass | after | first 760 before | after | '
              'worst heading after 760, before the pass | pass s')
        for g in GAPS:
            v = r[f'gap {g}']
            print(f'gap {g:<5}          | {v["ate"]:.3f}           | {v["pass_ate"]:.3f} | '
                  f'{v["ate_head"]:.3f}            | {v["pass_head"]:.3f} | '
                  f'{v["tail_yaw_deg"]:5.1f}°{"":34}| {v["pass_s"]:.1f}')
        after = np.array([r[f'gap {g}']['pass_ate'] for g in GAPS])
        print(f'after the pass: {int((after <= 0.10).sum())} of {len(GAPS)} ≤ 0.10 m, '
              f'{int((after <= 0.15).sum())} ≤ 0.15 m, {int((after > 0.5).sum())} > 0.5 m; '
              f'median {np.median(after):.3f} m')
    if args.thresholds:
        print('\nMIT CSAIL, raw odometry | revisit median m | inliers | revisits | loop closures')
        csail = {t: r['csail' if t == 1.0 else f'csail {t}'] for t in THRESHOLDS}
        for t, v in csail.items():
            print(f'initial threshold {t:<5} | {v["revisit"]:.3f}            | '
                  f'{v["revisit_inliers"]:.2f}    | {v["pairs"]:<8} | {v["loops"]}')
        good = [t for t, v in csail.items() if v['revisit'] < 0.3]
        print(f'revisit median under 0.3 m at {len(good)} of {len(THRESHOLDS)}: {good} '
              f'(odometry {r["csail"]["baseline"]:.3f})')
    from results import write as write_results
    write_results('bench_slam', [dict(zip(head, row)) for row in table[1:]],
                  baseline={'baseline (same run)': 'per row: the previous design, the '
                            'odometry alone or plain KISS-ICP on the same data'},
                  notes='Real logs from ../shared/data/logs (Intel, MIT CSAIL, BreezySLAM '
                        'exp1) and aslam_sim corridors; the Intel real-time factors are '
                        'timed one job at a time after the others.')
    loops = {k: v.get('loops') for k, v in r.items() if 'loops' in v}
    print(f'\nloop closures: {loops}; bench wall time {time.perf_counter() - t0:.0f} s; '
          f'load average {load0[0]:.1f} at start, {os.getloadavg()[0]:.1f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())

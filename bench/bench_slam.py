"""SLAM benchmark: every real log × every input, one table with baselines from the same run.

Rows (all measured in this run; the jobs share two worker processes, then Intel scans alone and
Intel with drifted odometry (seed 1), which give the real-time factors, run one at a time):
- Every log in ../shared/data/logs (Intel with its GMapping-corrected reference poses, MIT
  CSAIL and BreezySLAM exp1 with raw odometry) × {scans alone, drifted odometry (the issue's
  model, aslam_slam.datasets.drift, seeds 1–3; logs with reference poses only), raw odometry
  (where the log has it)}, run as offline_slam runs them (every scan, then the global pass
  where it runs: scans alone). Metric: ATE RMSE against the reference where there is one, else
  revisit consistency (median distance between scans of the same place and heading taken far
  apart in time; a broken loop doubles walls), baseline the odometry alone on the same
  keyframes. Each row gives the report's ``lost`` flag and ``lost_scans`` (– when the report
  has none), the time per scan (all per-scan work: median, p90; wall, the scan's CPU time
  beside it) and the real-time factor
  (recording time / processing time, the global pass included; CPU time beside it).
- Intel scans alone, previous design (coarse_ambiguity_gap 0, local_map_keyframes 0,
  s2s_keyframes 0) as its baseline; published for Intel (Kümmerle et al. 2009, mean relative
  error): scan matching 0.22 m, GMapping 0.070 m, graph mapping 0.031 m.
- MIT CSAIL peak RSS at half and at the end (memory bounded).
- A featureless 40 m × 2 m corridor, 12 m range: distance travelled as estimated; baseline
  plain KISS-ICP. aslam_sim paper_corridor, 30 m with wheel slip, LoRa-rate odometry: final and
  RMS error; baselines wheel odometry alone and plain KISS-ICP.
- Per-scan times on 720-beam sim scans (registration, grid update) and the Intel real-time
  factors of the per-scan part (what the node runs).
The per-scan speed against another commit's aslam_slam, side by side: bench/bench_slam_speed.py
(``--baseline-ref REF``). ``--gaps`` adds the 9-setting robustness rows: Intel scans alone at
coarse_ambiguity_gap 0.02, 0.025, …, 0.06, before and after the pass, with the front end's
worst heading error after scan 760 (the once-visited centre). ``--thresholds`` adds MIT CSAIL
at KISS-ICP initial thresholds 0.9 … 1.2 m. ``--raw FILE`` keeps every job's figures;
``--replay FILE`` prints the table from them without running.

    python bench/bench_slam.py [--gaps] [--thresholds]
"""

import argparse
import concurrent.futures as cf
import dataclasses
import json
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


LOG_FILES = {'intel': 'intel-corrected.log.gz', 'csail': 'mit-csail.clf', 'exp1': 'exp1.dat'}
LOG_NAMES = {'intel': 'Intel', 'csail': 'MIT CSAIL', 'exp1': 'BreezySLAM exp1'}
INPUTS = {'scans': 'scans alone', 'scans_old': 'scans alone, previous design',
          'drift': 'drifted odometry', 'odom': 'raw odometry'}
REVISIT = {'csail': {'min_gap_scans': 30, 'radius_m': 2.0}, 'exp1': {'min_gap_scans': 20}}


def _read(log):
    from aslam_slam.datasets import breezy, carmen
    path = LOGS / LOG_FILES[log]
    return breezy.read(path) if log == 'exp1' else carmen.read(path)


def _config(log, mode, gap=None, threshold=None):
    from aslam_slam.core.slam import SlamConfig
    config = SlamConfig(range_max_m=6.0, no_return_clear_m=0.0) if log == 'exp1' \
        else SlamConfig()
    if mode == 'scans_old':
        config = dataclasses.replace(config, coarse_ambiguity_gap=0.0, local_map_keyframes=0,
                                     s2s_keyframes=0)
    if gap is not None:
        config = dataclasses.replace(config, coarse_ambiguity_gap=gap)
    if threshold is not None:
        config = dataclasses.replace(config, registration=dataclasses.replace(
            config.registration, initial_threshold_m=threshold))
    return config


def job_log(log, mode, seed=None, gap=None, threshold=None):
    """Run one log with one input (scans alone, drifted or raw odometry) as offline_slam does.

    Every scan, then the global pass where it runs (scans alone). Returns (key, figures): ATE
    against the reference where the log has one (Intel), else revisit consistency, with the
    report's lost flags when it has them, the per-scan times and the real-time factor.
    """
    from aslam_slam import evaluation, pipeline
    from aslam_slam.datasets import drift
    rec = _read(log)
    out = {'log': log, 'mode': mode, 'seed': seed}
    if mode == 'drift':
        rec = drift.drifted_recording(rec, seed)
        odo = np.array([(o.stamp_s, *o.pose) for o in rec.odometry])
        out['baseline'] = evaluation.ate(odo, rec.reference)['rmse_m']
    ref = rec.reference if log == 'intel' else None
    before = {}
    calls = []

    def measure(slam):
        # Scans alone break down where the robot enters Intel's unmapped centre (scan ~761,
        # little overlap) and goes down its 1 m corridor (~823): the figure before that, apart.
        traj = slam.trajectory()
        if ref is not None:
            head = evaluation.ate(traj[:INTEL_HEAD], ref[:INTEL_HEAD])
            before.update(ate_head=head['rmse_m'], ate=evaluation.ate(traj, ref)['rmse_m'],
                          tail_yaw_deg=_tail_heading_deg(traj, ref, head['alignment']))
        else:
            before.update(revisit=_revisit(log, rec, slam)['median_m'])

    def progress(_line):
        calls.append(_rss_mb() if len(calls) == 4 else None)    # the 5th: half the scans

    run = pipeline.run(rec, _config(log, mode, gap, threshold), use_odometry=mode in
                       ('drift', 'odom'), finalize=True, after_scans=measure, progress=progress)
    slam = run.slam
    rep = pipeline.report(run, rec)
    total = run.timing_ms.get('total', np.zeros(1))
    stats = run.finalize
    out.update(before={**before}, loops=slam.loop_closures, rtf=run.real_time_factor_scans,
               rtf_cpu=run.cpu_s and run.duration_s / run.cpu_s, wall=run.wall_s,
               rtf_total=run.real_time_factor, rtf_total_cpu=run.real_time_factor_cpu,
               pass_s=run.finalize_s, pass_cpu=run.finalize_cpu_s, pass_ran=stats is not None,
               pass_closures=slam.global_closures,
               pass_isolated=len(stats['isolated']) if stats else 0,
               ms_median=float(np.median(total)), ms_p90=float(np.percentile(total, 90)),
               lost=rep.get('lost'), lost_scans=rep.get('lost_scans'),
               scans=len(rec.scans), duration=rec.duration_s,
               rss_half=next((c for c in calls if c is not None), None), rss_end=_rss_mb(),
               grid=slam.grid().shape)
    if 'cpu' in run.timing_ms:             # the scans' CPU time: wall time also counts waits
        cpu = run.timing_ms['cpu']
        out.update(cpu_median=float(np.median(cpu)), cpu_p90=float(np.percentile(cpu, 90)))
    traj = slam.trajectory()
    if ref is not None:
        out['value'] = evaluation.ate(traj, ref)['rmse_m']
        out['head'] = evaluation.ate(traj[:INTEL_HEAD], ref[:INTEL_HEAD])['rmse_m']
    else:
        own = _revisit(log, rec, slam)
        raw = evaluation.revisit_consistency(_odometry_at(rec, slam.keyframe_stamps()),
                                             slam.keyframe_points(), **REVISIT[log])
        odo = np.array([o.pose for o in rec.odometry])
        out.update(value=own['median_m'], inliers=own['inlier_fraction'], pairs=own['pairs'],
                   baseline=raw['median_m'], baseline_inliers=raw['inlier_fraction'],
                   length=evaluation.path_length(traj[:, 1:3]),
                   odo_length=evaluation.path_length(odo[:, :2]))
    key = f'{log} {mode}' + (f' {seed}' if seed is not None else '') \
        + (f' gap {gap}' if gap is not None else '') \
        + (f' threshold {threshold}' if threshold is not None else '')
    return key, out


def _revisit(log, rec, slam):
    from aslam_slam import evaluation
    return evaluation.revisit_consistency(slam.keyframe_poses(), slam.keyframe_points(),
                                          **REVISIT[log])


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


JOBS = ((job_log, 'csail', 'odom'), (job_log, 'csail', 'scans'), (job_log, 'intel', 'scans_old'),
        (job_log, 'intel', 'drift', 2), (job_log, 'intel', 'drift', 3),
        (job_log, 'exp1', 'odom'), (job_log, 'exp1', 'scans'), (job_sim, None),
        (job_featureless, None))
# timed with nothing else of ours running: the real-time factors of the table
ALONE = ((job_log, 'intel', 'scans'), (job_log, 'intel', 'drift', 1))
GAPS = tuple(round(0.02 + 0.005 * k, 3) for k in range(9))   # 0.02 … 0.06
THRESHOLDS = (0.9, 0.95, 0.99, 1.0, 1.01, 1.05, 1.1, 1.2)     # KISS-ICP initial threshold, m
DASH = '–'


def _flag(v):
    if v.get('lost') is None:
        return DASH
    return f'{"yes" if v["lost"] else "no"} ({v.get("lost_scans", DASH)})'


def _log_row(v, metric, value, baseline, note, case=None):
    """Return a row of the table for one run of job_log."""
    what = INPUTS[v['mode']] + (f', seed {v["seed"]}' if v['seed'] is not None else '')
    return (case or LOG_NAMES[v['log']], what, metric, value, baseline, _flag(v),
            _ms(v, 'median'), _ms(v, 'p90'),
            f'{v["rtf_total"]:.0f}× (CPU {v["rtf_total_cpu"]:.0f}×)', note)


def _ms(v, stat):
    """Return a per-scan time cell: wall ms (the scan's CPU ms beside it, when measured).

    On a shared machine the wall time also counts waiting for a core; the CPU time does not.
    """
    wall = f'{v[f"ms_{stat}"]:.2f}'
    return wall if f'cpu_{stat}' not in v else f'{wall} (CPU {v[f"cpu_{stat}"]:.2f})'


def _cell(c):
    if isinstance(c, float):
        return f'{c:.3f}' if c < 100 else f'{c:.0f}'
    return str(c)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--gaps', action='store_true',
                   help='also Intel scans alone at coarse_ambiguity_gap 0.02, 0.025, ..., 0.06 '
                        '(the 9-setting robustness rows; ~5 more minutes on 2 cores)')
    p.add_argument('--thresholds', action='store_true',
                   help='also MIT CSAIL at KISS-ICP initial thresholds 0.9 ... 1.2 m')
    p.add_argument('--raw', type=pathlib.Path,
                   help="also write every job's figures to this JSON file")
    p.add_argument('--replay', type=pathlib.Path,
                   help='print the table from a --raw file instead of running')
    args, _ = p.parse_known_args(argv)
    t0 = time.perf_counter()
    if args.replay is not None:
        return report(json.loads(args.replay.read_text()), args, t0, os.getloadavg())
    load0 = os.getloadavg()
    ctx = multiprocessing.get_context('spawn')
    extra = tuple((job_log, 'intel', 'scans', None, g) for g in GAPS) if args.gaps else ()
    extra += tuple((job_log, 'csail', 'odom', None, None, t) for t in THRESHOLDS
                   if t != 1.0) if args.thresholds else ()
    jobs = (*JOBS, *extra)
    results = {}
    with cf.ProcessPoolExecutor(args.workers, mp_context=ctx, max_tasks_per_child=1) as pool:
        futures = [pool.submit(fn, *a) for fn, *a in jobs]
        for n, f in enumerate(cf.as_completed(futures), 1):
            key, value = f.result()
            results[key] = value
            print(f'[{n}/{len(jobs)}] {key} done, {time.perf_counter() - t0:.0f} s',
                  file=sys.stderr, flush=True)
    with cf.ProcessPoolExecutor(1, mp_context=ctx, max_tasks_per_child=1) as alone:
        for fn, *a in ALONE:                # one at a time: the RTF without contention
            key, value = alone.submit(fn, *a).result()
            results[key] = value
            print(f'[alone] {key} done, {time.perf_counter() - t0:.0f} s', file=sys.stderr,
                  flush=True)
    if args.raw is not None:
        args.raw.write_text(json.dumps(results, default=_jsonable))
    return report(json.loads(json.dumps(results, default=_jsonable)), args, t0, load0)


def _jsonable(v):
    return v.item() if isinstance(v, np.generic) else list(v)


def report(r, args, t0, load0):
    """Print the table from every job's figures and write bench/results/bench_slam.json."""
    sc, old = r['intel scans'], r['intel scans_old']
    drifts = [r[f'intel drift {s}'] for s in (1, 2, 3)]
    rows = [
        _log_row(sc, 'ATE RMSE m, after the global pass', sc['value'],
                 f'{sc["before"]["ate"]:.3f} before the pass (same run)',
                 f'≤ 0.10; pass {sc["pass_s"]:.1f} s, {sc["pass_closures"]} closures, '
                 f'{sc["pass_isolated"]} keyframes re-placed; first {INTEL_HEAD} scans '
                 f'{sc["head"]:.3f} (was {sc["before"]["ate_head"]:.3f}); published: scan '
                 'matching 0.22, GMapping 0.070, graph 0.031'),
        _log_row(old, 'ATE RMSE m, after the global pass', old['value'],
                 f'{old["before"]["ate"]:.3f} before the pass',
                 'baseline design: coarse_ambiguity_gap 0, local_map_keyframes 0, '
                 's2s_keyframes 0 (in the pool)'),
    ]
    rows += [_log_row(v, 'ATE RMSE m', v['value'], f'{v["baseline"]:.3f} that odometry alone',
                      "≤ 0.10; the issue's drift model (datasets/drift.py)") for v in drifts]
    for log in ('csail', 'exp1'):
        for mode in ('scans', 'odom'):
            v = r[f'{log} {mode}']
            rows.append(_log_row(
                v, 'revisit median m', v['value'], f'{v["baseline"]:.3f} raw odometry',
                f'{v["pairs"]} revisits, inliers {v["inliers"]:.2f} vs '
                f'{v["baseline_inliers"]:.2f}; path {v["length"]:.1f} m (odometry '
                f'{v["odo_length"]:.1f}); {v["loops"]} loop closures'
                + (f', pass {v["pass_s"]:.1f} s' if v['pass_ran'] else '')
                + ('; target ≤ 0.10' if (log, mode) == ('csail', 'odom') else '')))
    cs = r['csail odom']
    rows += [
        ('MIT CSAIL', 'raw odometry', 'peak RSS MB (end)', cs['rss_end'],
         f'{cs["rss_half"] or 0:.0f} at half the scans', DASH, DASH, DASH, DASH,
         f'grid {cs["grid"]}; memory bounded'),
        ('sim corridor, slip', 'LoRa-rate odometry',
         f'final error m ({r["sim"]["distance"]:.1f} m)', r['sim']['final'],
         f'{r["sim"]["odo_final"]:.3f} odometry, {r["sim"]["kiss_final"]:.2f} KISS-ICP alone',
         DASH, f'{r["sim"]["total_ms"]:.2f}', DASH, DASH, '≤ 0.10'),
        ('sim corridor, slip', 'LoRa-rate odometry', 'RMS error m', r['sim']['rms'],
         f'{r["sim"]["odo_rms"]:.3f} odometry, {r["sim"]["kiss_rms"]:.2f} KISS-ICP alone',
         DASH, DASH, DASH, DASH, ''),
        ('featureless corridor, 12 m', 'odometry',
         f'travel seen m (true {r["featureless"]["travel"]:.1f})', r['featureless']['ours_x'],
         f'{r["featureless"]["kiss_x"]:.1f} KISS-ICP alone', DASH, DASH, DASH, DASH,
         f'final error {r["featureless"]["final"]:.3f} m, odometry '
         f'{r["featureless"]["odo_final"]:.3f} m'),
        ('registration, 720 beams', 'sim', 'median ms', r['sim']['reg_ms'],
         f'{r["sim"]["kiss_ms"]:.2f} (KissICP.register_frame)', DASH,
         f'{r["sim"]["reg_ms"]:.2f}', f'{r["sim"]["reg_p90"]:.2f}', DASH, '≤ 5'),
        ('grid update, 720 beams', 'sim', 'median ms per scan', r['sim']['map_ms'], '', DASH,
         f'{r["sim"]["map_ms"]:.2f}', f'{r["sim"]["map_p90"]:.2f}', DASH, '≤ 10'),
        ('offline, Intel scans alone', 'scans alone', 'real-time factor, per-scan part',
         sc['rtf'], f'CPU {sc["rtf_cpu"]:.0f}×; previous design {old["rtf_cpu"]:.0f}× CPU '
         '(in the pool)', DASH, DASH, DASH, DASH,
         f'what the node runs ({sc["wall"]:.1f} s); with the pass {sc["rtf_total"]:.0f}×, '
         f'target ≥ 100 run alone'),
        ('offline, Intel with odometry', 'drifted odometry, seed 1', 'real-time factor',
         drifts[0]['rtf'], f'CPU {drifts[0]["rtf_cpu"]:.0f}×', DASH, DASH, DASH, DASH,
         '≥ 100, run alone'),
    ]
    if args.gaps:
        after = np.array([r[f'intel scans gap {g}']['value'] for g in GAPS])
        for g in GAPS:
            v = r[f'intel scans gap {g}']
            rows.append(_log_row(
                v, f'ATE RMSE m, after the pass (gap {g})', v['value'],
                f'{v["before"]["ate"]:.3f} before the pass',
                f'first {INTEL_HEAD} {v["head"]:.3f} (was {v["before"]["ate_head"]:.3f}); worst '
                f'heading after {INTEL_HEAD} before the pass {v["before"]["tail_yaw_deg"]:.1f}°; '
                f'pass {v["pass_s"]:.1f} s', case=f'Intel, coarse_ambiguity_gap {g}'))
        rows.append(('Intel, 9 settings of coarse_ambiguity_gap', 'scans alone',
                     'median ATE m after the pass', float(np.median(after)), '', DASH, DASH,
                     DASH, DASH, f'{int((after <= 0.10).sum())} of {len(GAPS)} ≤ 0.10 m, '
                     f'{int((after <= 0.15).sum())} ≤ 0.15 m, {int((after > 0.5).sum())} > 0.5 m'
                     ' (target: ≥ 8 of 9 ≤ 0.15, none > 0.5 unless lost)'))
    if args.thresholds:
        for t in THRESHOLDS:
            v = r['csail odom' if t == 1.0 else f'csail odom threshold {t}']
            rows.append(_log_row(v, 'revisit median m', v['value'],
                                 f'{v["baseline"]:.3f} raw odometry',
                                 f'{v["loops"]} loop closures, inliers {v["inliers"]:.2f}',
                                 case=f'MIT CSAIL, KISS-ICP initial threshold {t}'))
    head = ('case', 'input', 'metric', 'aslam_slam', 'baseline (same run)', 'lost (scans)',
            'ms/scan median', 'ms/scan p90', 'real-time factor', 'target / note')
    table = [head] + [tuple(_cell(c) for c in row) for row in rows]
    widths = [max(len(str(row[k])) for row in table) for k in range(len(head))]
    for n, row in enumerate(table):
        print(' | '.join(str(v).ljust(w) for v, w in zip(row, widths)))
        if n == 0:
            print('-+-'.join('-' * w for w in widths))
    from results import write as write_results
    write_results('bench_slam', [dict(zip(head, row)) for row in table[1:]],
                  baseline={'baseline (same run)': 'per row: the previous design, the '
                            'odometry alone or plain KISS-ICP on the same data'},
                  notes='Every log in ../shared/data/logs (Intel with its reference poses, MIT '
                        'CSAIL and BreezySLAM exp1 with raw odometry) × {scans alone, drifted '
                        'odometry (seeds 1-3, logs with reference poses), raw odometry}, run '
                        'as offline_slam runs them (global pass where scans alone); ms/scan '
                        'is all per-scan work; the real-time factor includes the pass. Intel '
                        'scans alone and drift seed 1 are timed one job at a time after the '
                        "others (the rest share two workers). lost: the report's lost flag "
                        'and lost_scans, – where the report has none.')
    loops = {k: v.get('loops') for k, v in r.items() if 'loops' in v}
    print(f'\nloop closures: {loops}; bench wall time {time.perf_counter() - t0:.0f} s; '
          f'load average {load0[0]:.1f} at start, {os.getloadavg()[0]:.1f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())

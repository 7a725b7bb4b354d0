"""Run report: report.json and report.png from what one exploration run left in its directory.

A run directory (written by ``aslam_bringup demo``) holds:

- ``run.json``: what only the run itself knows — world, strategy, seed, status, message,
  iterations, scans_integrated, sim/wall durations, collisions, aoi, start_pose, goals
  (``[{iteration, x, y, weight, reached}]``), ``coverage_timeline`` (``[[sim_t_s, pct]]``,
  the explorer's own map-based view) and, from the demo, ``truth_coverage_timeline``
  (``[[sim_t_s, AOI %, true path length so far m, reachable %]]``, rows of
  aslam_sim.metrics.timeline_row);
- ``map.yaml`` + ``map.pgm``: the map the stack built (nav2 map_server format);
- ``trajectory.tum`` (SLAM's corrected pose) and ``ground_truth.tum`` (the simulator's).

``build_report`` turns those into the report dict with the metrics of aslam_sim.metrics (one
definition for the demo, explore_batch and the benches): AOI coverage (``coverage_pct``) and
reachable coverage against the simulator's ground truth, map accuracy, path length of the true
trajectory, path until 95 % / 99 % reachable coverage, exploration path, finished at home, ATE
of the SLAM trajectory in the world frame (no alignment: SLAM starts at the true start pose).
``write_report`` writes report.json and report.png. The ``report`` CLI and bag sources build
a RunData of their own and call the same two functions.
"""

from dataclasses import dataclass, field
import json
import math
import pathlib

import numpy as np

from aslam_sim.metrics import path_length_m, path_to_coverage, trajectory_error

__all__ = ['REPORT_KEYS', 'RunData', 'build_report', 'load_run_dir', 'path_length_m',
           'path_to_coverage', 'plot_report', 'report_run_dir', 'trajectory_error',
           'write_report']

REPORT_KEYS = ('world', 'strategy', 'seed', 'status', 'coverage_pct', 'aoi_cells',
               'unknown_cells', 'reachable_coverage_pct', 'iterations', 'scans_integrated',
               'path_length_m', 'sim_duration_s', 'wall_duration_s', 'collisions', 'ate_rmse_m',
               'goals')


@dataclass
class RunData:
    """Everything a report is computed from; arrays are (N, 4) t, x, y, yaw."""

    meta: dict
    map_data: np.ndarray | None = None      # int8 (H, W), row 0 = bottom, −1 unknown, 0..100
    map_resolution: float = 0.05
    map_origin_xy: tuple = (0.0, 0.0)
    map_yaml_path: str = ''
    trajectory: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    ground_truth: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))


def load_run_dir(run_dir):
    """Read a run directory into RunData; missing map or trajectories stay empty."""
    from aslam_common import map_io
    from aslam_slam import evaluation

    run_dir = pathlib.Path(run_dir)
    data = RunData(meta=json.loads((run_dir / 'run.json').read_text()))
    yaml_path = run_dir / 'map.yaml'
    if yaml_path.is_file():
        m = map_io.load_map(str(yaml_path))
        data.map_data, data.map_resolution = m.data, m.resolution
        data.map_origin_xy, data.map_yaml_path = tuple(m.origin_xy), str(yaml_path)
    for name, attr in (('trajectory.tum', 'trajectory'), ('ground_truth.tum', 'ground_truth')):
        if (run_dir / name).is_file():
            setattr(data, attr, evaluation.read_tum(str(run_dir / name)))
    return data


def _finite(value):
    return None if value is None or not math.isfinite(value) else float(value)


def build_report(data, world=None):
    """Return the report dict (REPORT_KEYS first, then extras) for a RunData.

    world: an aslam_sim World for ground-truth coverage (default: loaded from meta['world']).
    """
    from aslam_sim import metrics
    from aslam_sim.world import World

    meta = data.meta
    if world is None:
        world = World.load(meta.get('world_path') or meta['world'])
    aoi = tuple(meta['aoi']) if meta.get('aoi') else world.aoi
    start = tuple(meta.get('start_pose') or world.start_pose)
    report = {k: meta.get(k) for k in ('world', 'strategy', 'seed', 'status')}
    accuracy = None
    if data.map_data is not None:
        h, w = data.map_data.shape
        args = (world, data.map_data.ravel(), w, h, data.map_resolution, data.map_origin_xy)
        cov = metrics.coverage(*args, aoi=aoi, start_xy=start[:2])
        accuracy = metrics.map_accuracy(*args, start_xy=start[:2])
        report.update(coverage_pct=round(cov.aoi_pct, 3), aoi_cells=cov.aoi_cells,
                      unknown_cells=cov.aoi_unknown_cells,
                      reachable_coverage_pct=round(cov.reachable_pct, 3))
        reachable_cells = cov.reachable_cells
    else:
        report.update(coverage_pct=0.0, aoi_cells=int(world.aoi_mask(aoi).sum()),
                      unknown_cells=None, reachable_coverage_pct=0.0)
        reachable_cells = int(metrics.reachable_free_mask(world, start[:2]).sum())
    ate = trajectory_error(data.trajectory, data.ground_truth)
    report.update(
        iterations=int(meta.get('iterations', 0)),
        scans_integrated=int(meta.get('scans_integrated', 0)),
        path_length_m=round(path_length_m(data.ground_truth), 3),
        sim_duration_s=_finite(meta.get('sim_duration_s')),
        wall_duration_s=_finite(meta.get('wall_duration_s')),
        collisions=meta.get('collisions'),
        ate_rmse_m=None if ate is None else round(ate, 4),
        goals=list(meta.get('goals', [])))
    timeline = meta.get('truth_coverage_timeline')
    exploration = meta.get('exploration_path_m')
    if exploration is None:
        exploration = metrics.exploration_path_m(data.ground_truth, meta.get('goals'),
                                                 meta.get('home_tolerance_m', 0.5))
    report.update(
        message=meta.get('message', ''), aoi=list(aoi), start_pose=list(start),
        reachable_cells=reachable_cells, map_accuracy=accuracy,
        path_length_to_95pct_m=path_to_coverage(timeline, 95.0),
        path_length_to_99pct_m=path_to_coverage(timeline, 99.0),
        exploration_path_m=None if exploration is None else round(float(exploration), 3),
        explorer_coverage_pct=meta.get('explorer_coverage_pct'),
        odometry_distance_m=meta.get('odometry_distance_m'),
        finished_at_home=metrics.finished_at_home(data.ground_truth, start,
                                                  meta.get('home_tolerance_m', 0.5)),
        map_yaml=pathlib.Path(data.map_yaml_path).name if data.map_yaml_path else '',
        trajectory_poses=int(len(data.trajectory)), ground_truth_poses=int(len(data.ground_truth)))
    return report


def write_report(out_dir, data, report=None, world=None):
    """Write out_dir/report.json and out_dir/report.png; return the report dict."""
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    report = report if report is not None else build_report(data, world)
    tmp = out_dir / 'report.json.tmp'
    tmp.write_text(json.dumps(report, indent=2) + '\n')
    tmp.replace(out_dir / 'report.json')
    plot_report(out_dir / 'report.png', data, report)
    return report


def plot_report(png_path, data, report):
    """Draw map, AOI, trajectories, goals (left) and coverage over time (right)."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    from matplotlib.patches import Rectangle

    fig, (ax, ax_cov) = plt.subplots(1, 2, figsize=(13, 5.5),
                                     gridspec_kw={'width_ratios': [2.2, 1]})
    if data.map_data is not None:
        img = np.full(data.map_data.shape, 0.75)            # unknown: light grey
        img[(data.map_data >= 0) & (data.map_data < 50)] = 1.0
        img[data.map_data >= 50] = 0.0
        h, w = data.map_data.shape
        ox, oy = data.map_origin_xy
        r = data.map_resolution
        ax.imshow(img, cmap='gray', vmin=0, vmax=1, origin='lower', interpolation='nearest',
                  extent=(ox, ox + w * r, oy, oy + h * r))
    x0, x1, y0, y1 = report['aoi']
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec='tab:orange', lw=1.5,
                           ls='--', label='area of interest'))
    if len(data.ground_truth):
        ax.plot(data.ground_truth[:, 1], data.ground_truth[:, 2], color='tab:green', lw=1.2,
                label='ground truth')
    if len(data.trajectory):
        ax.plot(data.trajectory[:, 1], data.trajectory[:, 2], color='tab:blue', lw=1.2,
                ls='--', label='SLAM pose')
    for g in report['goals']:
        ax.plot(g['x'], g['y'], 'o', ms=7, mec='tab:red',
                mfc='tab:red' if g.get('reached') else 'none')
        ax.annotate(str(g['iteration']), (g['x'], g['y']), textcoords='offset points',
                    xytext=(4, 4), fontsize=7, color='tab:red')
    sx, sy = report['start_pose'][:2]
    ax.plot(sx, sy, '*', ms=12, color='gold', mec='k', label='start / home')
    xs = [x0, x1, sx] + [g['x'] for g in report['goals']]
    ys = [y0, y1, sy] + [g['y'] for g in report['goals']]
    for traj in (data.ground_truth, data.trajectory):
        if len(traj):
            xs += [traj[:, 1].min(), traj[:, 1].max()]
            ys += [traj[:, 2].min(), traj[:, 2].max()]
    margin = 0.05 * max(max(xs) - min(xs), max(ys) - min(ys)) + 0.5
    ax.set_xlim(min(xs) - margin, max(xs) + margin)
    ax.set_ylim(min(ys) - margin, max(ys) + margin)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.legend(loc='best', fontsize=7)
    ax.set_title(f"{report['world']} · {report['strategy']} · seed {report['seed']} · "
                 f"{report['status']}: {report['coverage_pct']:.2f} % of AOI, "
                 f"{report['iterations']} iterations, {report['path_length_m']:.1f} m",
                 fontsize=9)
    timeline = np.asarray(data.meta.get('coverage_timeline') or [], float).reshape(-1, 2)
    rows = data.meta.get('truth_coverage_timeline') or []
    truth = np.asarray([tuple(r) + (np.nan,) * (4 - len(r)) for r in rows], float).reshape(-1, 4)
    t0 = min([a[0, 0] for a in (timeline, truth) if len(a)], default=0.0)
    if len(timeline):
        ax_cov.plot(timeline[:, 0] - t0, timeline[:, 1], color='tab:blue', lw=1,
                    label="explorer's map (all AOI cells)")
    if len(truth):
        ax_cov.plot(truth[:, 0] - t0, truth[:, 1], color='tab:green',
                    label='vs ground truth (free AOI cells)')
        if np.isfinite(truth[:, 3]).any():
            ax_cov.plot(truth[:, 0] - t0, truth[:, 3], color='tab:purple', lw=1,
                        label='vs ground truth (reachable free space)')
    ax_cov.axhline(report['coverage_pct'], color='tab:green', ls='--',
                   label=f"final vs ground truth {report['coverage_pct']:.2f} %")
    ax_cov.set_ylim(0, 101)
    ax_cov.set_xlabel('sim time [s]')
    ax_cov.set_ylabel('coverage [%]')
    ax_cov.grid(alpha=0.3)
    ax_cov.legend(loc='lower right', fontsize=7)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


def report_run_dir(run_dir):
    """Regenerate report.json and report.png of a run directory in place; return the dict."""
    return write_report(run_dir, load_run_dir(run_dir))

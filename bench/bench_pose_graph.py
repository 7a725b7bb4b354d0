"""Pose-graph back ends: the project's Gauss–Newton / DCS against GTSAM, on the same graphs.

Graphs (each exported as nodes, edges and information; every optimiser starts from the same
poses in the same run):
- Intel, scans alone: the two graphs the global pass optimises, recorded as it builds them:
  the front end's graph (sequential edges, online loop edges) plus the wide search's closures,
  outliers included, from the front end's poses; then that graph plus the closures searched
  again around its result, from that result (all loop edges robust). ATE RMSE of the
  keyframes against the GMapping-corrected reference.
- MIT CSAIL with its raw odometry: the online graph (sequential edges + the loop closures the
  front end kept), started from the sequential edges chained from the first keyframe (the
  loops must pull the drift out). Revisit consistency (median m, no reference).
- Synthetic: a 500-node Manhattan walk (1 m steps, 90° turns, inside a 12 m × 12 m block),
  odometry noise 0.05 m / 0.01 rad, true loop closures at 30 % of the nodes whose path comes
  back within 1 m of an older node (≥ 20 nodes back), then 0 %, 10 % and
  30 % of the loop edges replaced by false closures between random nodes (z uniform within
  ±3 m, ±π); 3 seeds; ATE RMSE against ground truth.
Optimisers: (a) aslam_slam.core.pose_graph.PoseGraph: plain Gauss–Newton (the online front
end's optimiser, without its χ² pruning) and GN with dynamic covariance scaling over the
global pass's Φ schedule 1e4 … 0.1 (global_pass.optimize_robust); (b) GTSAM 4.3
(aslam_slam.core.gtsam_backend): Levenberg–Marquardt with Huber (k 1.345), Cauchy (k 1),
Geman–McClure (k 1), DCS (Φ 1) and DCS over the same schedule, and iSAM2 (incremental, one
update per node) with Huber and DCS. Robust kernels on loop edges only, in both.
Reported per graph and optimiser: the metric, wall and CPU time, and the loop edges the result
rejects (χ² > 16 at the optimised poses) — with the false closures known on the synthetic
graphs, how many of them are rejected and how many true ones are kept.

    python bench/bench_pose_graph.py [--quick]   (--quick: synthetic graphs only, ~1 min)
"""

import argparse
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
LOGS = ROOT.parent / 'shared' / 'data' / 'logs'
REJECT_CHI2 = 16.0              # a loop edge this far off at the result is rejected by it
FALSE_FRACTIONS = (0.0, 0.1, 0.3)
SEEDS = (1, 2, 3)


def _say(text):
    print(text, file=sys.stderr, flush=True)


def methods():
    """Return [(name, optimise(graph, initial) -> poses)]: the optimisers compared."""
    from aslam_slam.core import gtsam_backend as gb
    from aslam_slam.core.global_pass import GlobalPassConfig, optimize_robust
    phis = GlobalPassConfig().phi_schedule

    def aslam_gn(graph, initial):
        g = _copy(graph, initial)
        g.dcs_phi = 0.0
        g.optimize(30, symmetric=True)
        return g.poses

    def aslam_dcs(graph, initial):
        return optimize_robust(_copy(graph, initial), GlobalPassConfig()).poses

    def lm(kernel, width):
        return lambda graph, initial: gb.optimize_lm(graph, kernel, width, True, initial)

    def isam(kernel, width):
        return lambda graph, initial: gb.optimize_isam2(graph, kernel, width, True, initial)

    return [('aslam GN (no kernel)', aslam_gn), ('aslam GN + DCS schedule', aslam_dcs),
            ('GTSAM LM (no kernel)', lm('none', 0.0)),
            ('GTSAM LM Huber 1.345', lm('huber', 1.345)),
            ('GTSAM LM Cauchy 1', lm('cauchy', 1.0)),
            ('GTSAM LM Geman-McClure 1', lm('geman_mcclure', 1.0)),
            ('GTSAM LM DCS 1', lm('dcs', 1.0)),
            ('GTSAM LM DCS schedule',
             lambda graph, initial: gb.optimize_lm_schedule(graph, phis, True, initial)),
            ('GTSAM iSAM2 Huber 1.345', isam('huber', 1.345)),
            ('GTSAM iSAM2 DCS 1', isam('dcs', 1.0))]


def _copy(graph, initial):
    """Return a PoseGraph with graph's edges (loops robust) at the initial poses."""
    from aslam_slam.core.pose_graph import PoseGraph
    g = PoseGraph()
    for p in initial:
        g.add_node(p)
    for e in graph.edges:
        g.add_edge(e.i, e.j, e.z, e.information, e.loop, robust=e.loop or e.robust)
    return g


def _chain(graph):
    """Return the sequential edges (k − 1, k) chained from node 0 (where there is one)."""
    seq = {e.j: e for e in graph.edges if not e.loop and e.j == e.i + 1}
    from aslam_common import se2
    out = [tuple(graph.poses[0])]
    for k in range(1, len(graph)):
        out.append(se2.compose(out[-1], seq[k].z) if k in seq else tuple(graph.poses[k]))
    return np.array(out)


def loop_chi2(graph, poses):
    """Return the χ² of every loop edge at these poses, and the loop edges' indices."""
    g = _copy(graph, poses)
    chi2 = g.edge_chi2()
    loops = np.array([k for k, e in enumerate(graph.edges) if e.loop], dtype=int)
    return chi2[loops] if len(loops) else np.zeros(0), loops


def export(graph, initial):
    """Return the graph as plain data: nodes (initial poses), edges (i, j, z, information)."""
    return {'nodes': np.asarray(initial).round(6).tolist(),
            'edges': [{'i': e.i, 'j': e.j, 'z': [round(v, 6) for v in e.z],
                       'information': np.asarray(e.information).round(6).tolist(),
                       'loop': bool(e.loop)} for e in graph.edges]}


# --- the graphs ---------------------------------------------------------------------------

def intel_graphs():
    """Return the global pass's two graphs on Intel scans alone, as it optimised them.

    The pass optimises twice (global_pass.optimize_robust): the front end's graph plus the
    wide search's closures, from the front end's poses; then that graph plus the closures
    searched around its result, from that result. Both are recorded as the pass builds them
    and returned as (name, graph, start poses, metric(poses), notes).
    """
    from aslam_slam import evaluation, pipeline
    from aslam_slam.core import global_pass
    from aslam_slam.core.slam import SlamConfig
    from aslam_slam.datasets import carmen
    rec = carmen.read(LOGS / 'intel-corrected.log.gz')
    calls = []
    original = global_pass.optimize_robust

    def recording(graph, config):
        calls.append((_copy(graph, graph.poses.copy()), graph.poses.copy()))
        return original(graph, config)
    global_pass.optimize_robust = recording
    try:
        run = pipeline.run(rec, SlamConfig(), use_odometry=False, finalize=True)
    finally:
        global_pass.optimize_robust = original
    slam = run.slam
    stamps = slam.keyframe_stamps()

    def metric(poses):
        return evaluation.ate(np.column_stack((stamps, poses)), rec.reference)['rmse_m']
    notes = {'pass_ate_keyframes': metric(slam.keyframe_poses()), 'pass_s': run.finalize_s,
             'pass_optimisations': len(calls), 'metric': 'ATE RMSE m (keyframes)'}
    names = ('Intel, pass 1st optimisation', 'Intel, pass last optimisation')
    return [(name, graph, start, metric, notes)
            for name, (graph, start) in zip(names, (calls[0], calls[-1]))]


def csail_graph():
    """Return (online graph with odometry, chained sequential edges, metric(poses), notes)."""
    from aslam_slam import evaluation, pipeline
    from aslam_slam.core.slam import SlamConfig
    from aslam_slam.datasets import carmen
    rec = carmen.read(LOGS / 'mit-csail.clf')
    run = pipeline.run(rec, SlamConfig(), use_odometry=True, finalize=False)
    slam = run.slam
    points = slam.keyframe_points()

    def metric(poses):
        return evaluation.revisit_consistency(poses, points, min_gap_scans=30,
                                              radius_m=2.0)['median_m']
    return slam.graph, _chain(slam.graph), metric, {
        'online_revisit': metric(slam.keyframe_poses()), 'metric': 'revisit median m'}


def synthetic_graph(false_fraction, seed, nodes=500):
    """Return (graph, odometry poses, metric(poses), notes) with known false closures."""
    from aslam_common import se2
    from aslam_slam import evaluation
    from aslam_slam.core.pose_graph import PoseGraph
    rng = np.random.default_rng(seed)
    truth = [(0.0, 0.0, 0.0)]
    for _ in range(nodes - 1):          # a walk on a 1 m grid inside a 12 m × 12 m block
        steps = [se2.compose(se2.compose(truth[-1], (0.0, 0.0, t)), (1.0, 0.0, 0.0))
                 for t in rng.permutation((0.0, 0.0, 0.0, np.pi / 2, -np.pi / 2, np.pi))]
        truth.append(next(q for q in steps if max(abs(q[0]), abs(q[1])) <= 6.0))
    truth = np.array(truth)
    sig = np.array([0.05, 0.05, 0.01])
    odo_info = np.diag(1.0 / sig ** 2)
    loop_info = np.diag(1.0 / np.array([0.05, 0.05, 0.02]) ** 2)
    g = PoseGraph()
    odo = [tuple(truth[0])]
    edges = []
    for k in range(1, nodes):
        z = np.array(se2.relative(tuple(truth[k - 1]), tuple(truth[k]))) + rng.normal(0, sig)
        odo.append(se2.compose(odo[-1], tuple(z)))
        edges.append((k - 1, k, z, odo_info, False))
    true_loops = []
    for j in range(nodes):
        near = np.flatnonzero(np.hypot(*(truth[:max(j - 20, 0), :2] - truth[j, :2]).T) < 1.0)
        if len(near) and rng.random() < 0.3:
            i = int(rng.choice(near))
            z = np.array(se2.relative(tuple(truth[i]), tuple(truth[j])))
            true_loops.append((i, j, z + rng.normal(0, [0.05, 0.05, 0.02]), loop_info, True))
    n_false = int(round(false_fraction * len(true_loops) / (1.0 - false_fraction)))
    false_loops = []
    for _ in range(n_false):
        i, j = sorted(rng.choice(nodes, 2, replace=False))
        z = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi))
        false_loops.append((int(i), int(j), np.array(z), loop_info, True))
    for p in odo:
        g.add_node(p)
    for i, j, z, info, loop in edges + true_loops + false_loops:
        g.add_edge(i, j, z, info, loop=loop, robust=loop)
    stamps = np.arange(nodes, dtype=float)
    ref = np.column_stack((stamps, truth))
    false_mask = np.array([False] * len(true_loops) + [True] * len(false_loops))

    def metric(poses):
        return evaluation.ate(np.column_stack((stamps, poses)), ref)['rmse_m']
    return g, np.array(odo), metric, {'true_loops': len(true_loops),
                                      'false_loops': len(false_loops), 'false_mask': false_mask,
                                      'metric': 'ATE RMSE m'}


# --- the comparison -----------------------------------------------------------------------

def compare(name, graph, initial, metric, notes, opts):
    """Run every optimiser on one graph; return rows."""
    rows = []
    start = metric(initial)
    false_mask = notes.get('false_mask')
    for method, fn in opts:
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            poses = fn(graph, initial)
            err = None
        except RuntimeError as exc:            # GTSAM: indeterminant system and the like
            poses, err = None, str(exc).splitlines()[0][:60]
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        row = {'graph': name, 'nodes': len(graph), 'edges': len(graph.edges),
               'loops': graph.loop_count, 'method': method, 'metric': notes['metric'],
               'start': start, 'value': None, 'seconds': dt, 'cpu': cpu, 'rejected': None,
               'false_rejected': None, 'true_kept': None, 'error': err}
        if poses is not None and np.all(np.isfinite(poses)):
            row['value'] = metric(poses)
            chi2, _ = loop_chi2(graph, poses)
            rejected = chi2 > REJECT_CHI2
            row['rejected'] = int(rejected.sum())
            if false_mask is not None:
                row['false_rejected'] = int(rejected[false_mask].sum())
                row['true_kept'] = int((~rejected[~false_mask]).sum())
        rows.append(row)
        _say(f'{name:24} {method:26} {row["value"]} {dt:.2f} s')
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true', help='synthetic graphs only')
    p.add_argument('--export', type=pathlib.Path,
                   help='also write every graph (nodes, edges, information) to this JSON file')
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    opts = methods()
    graphs = []
    if not args.quick:
        _say('Intel scans alone, with the global pass ...')
        graphs += intel_graphs()
        _say('MIT CSAIL with raw odometry ...')
        graphs.append(('MIT CSAIL, raw odometry', *csail_graph()))
    for f in FALSE_FRACTIONS:
        for s in SEEDS:
            graphs.append((f'synthetic {f:.0%} false, seed {s}', *synthetic_graph(f, s)))
    rows, exported = [], {}
    for name, graph, initial, metric, notes in graphs:
        rows += compare(name, graph, initial, metric, notes, opts)
        exported[name] = export(graph, initial)
    summary = _summary(rows, graphs)
    _print(summary)
    if args.export is not None:
        import json
        args.export.write_text(json.dumps(exported))
    extra = {n: {k: v for k, v in notes.items() if k != 'false_mask'}
             for n, _, _, _, notes in graphs}
    from results import write
    write('bench_pose_graph', summary,
          baseline={'aslam GN + DCS schedule': 'the project back end (global pass); the other '
                    'rows are measured against it on the same graphs in the same run'},
          notes=f'Graph notes: {extra}. rejected: loop edges with χ² > {REJECT_CHI2:.0f} at the '
                'result. Synthetic rows: mean over seeds 1-3 (false rejected / true kept '
                f'summed). Bench wall time {time.perf_counter() - t0:.0f} s.')
    return 0


def _summary(rows, graphs):
    """Return the table rows: real graphs as they are, synthetic ones averaged over seeds."""
    out = []
    order = []
    for r in rows:
        key = r['graph'].split(', seed')[0]
        if key not in order:
            order.append(key)
    for key in order:
        for method in dict.fromkeys(r['method'] for r in rows):
            sel = [r for r in rows if r['graph'].split(', seed')[0] == key
                   and r['method'] == method]
            vals = [r['value'] for r in sel]
            ok = all(v is not None for v in vals)
            first = sel[0]

            def total(field, sel=sel):
                v = [r[field] for r in sel]
                return int(sum(v)) if all(x is not None for x in v) else None
            false_n = sum(int(n.get('false_loops', 0)) for g, _, _, _, n in graphs
                          if g.split(', seed')[0] == key)
            out.append({
                'graph': key, 'nodes / edges / loops': f'{first["nodes"]} / {first["edges"]} / '
                f'{first["loops"]}' + (' (per seed)' if len(sel) > 1 else ''),
                'method': method, 'metric': first['metric'],
                'start': float(np.mean([r['start'] for r in sel])),
                'result': float(np.mean(vals)) if ok else None,
                'worst seed': float(np.max(vals)) if ok and len(sel) > 1 else None,
                'wall s': float(np.mean([r['seconds'] for r in sel])),
                'CPU s': float(np.mean([r['cpu'] for r in sel])),
                'loops rejected': total('rejected'),
                'false rejected': (f'{total("false_rejected")} of {false_n}'
                                   if first['false_rejected'] is not None else None),
                'true kept': total('true_kept'),
                'error': next((r['error'] for r in sel if r['error']), None)})
    return out


def _print(summary):
    head = list(summary[0])
    table = [head] + [[_fmt(r[h]) for h in head] for r in summary]
    widths = [max(len(row[k]) for row in table) for k in range(len(head))]
    for n, row in enumerate(table):
        print(' | '.join(v.ljust(w) for v, w in zip(row, widths)))
        if n == 0:
            print('-+-'.join('-' * w for w in widths))


def _fmt(v):
    if v is None:
        return '–'
    if isinstance(v, float):
        return f'{v:.3f}'
    return str(v)


if __name__ == '__main__':
    sys.exit(main())

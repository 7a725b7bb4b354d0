"""The project's SE(2) pose graph optimised by GTSAM (Dellaert et al.; PyPI ``gtsam``).

An optional back end, to compare with pose_graph.PoseGraph's Gauss–Newton / DCS (see
docs/notes/pose-graph-gtsam.md): each edge becomes a Pose2 BetweenFactor with its information
(GTSAM's Pose2 tangent is (x, y, θ), as the project's), the robust edges (``Edge.robust``, or
every loop edge with ``robust_loops``) get a robust noise model, node ``fixed`` a tight prior.
Batch: Levenberg–Marquardt; incremental: iSAM2, the nodes added in order with the edges that
end at them, one update per node. gtsam is imported on first use: pip-only, not a rosdep key.
"""

import numpy as np

KERNELS = ('none', 'huber', 'cauchy', 'geman_mcclure', 'dcs')
PRIOR_SIGMA = 1e-6                 # the fixed node (the project fixes it by a 1e9 diagonal)


def _gtsam():
    import gtsam
    return gtsam


def robust_model(information, kernel, width):
    """Return a GTSAM noise model: Gaussian of this information, robust with kernel(width)."""
    gtsam = _gtsam()
    gauss = gtsam.noiseModel.Gaussian.Information(np.asarray(information, float))
    if kernel == 'none':
        return gauss
    est = gtsam.noiseModel.mEstimator
    make = {'huber': est.Huber, 'cauchy': est.Cauchy, 'geman_mcclure': est.GemanMcClure,
            'dcs': est.DCS}
    if kernel not in make:
        raise ValueError(f'unknown kernel {kernel!r}: one of {", ".join(KERNELS)}')
    return gtsam.noiseModel.Robust.Create(make[kernel].Create(float(width)), gauss)


def _factor(gtsam, edge, kernel, width, robust_loops):
    robust = edge.robust or (robust_loops and edge.loop)
    model = robust_model(edge.information, kernel if robust else 'none', width)
    return gtsam.BetweenFactorPose2(int(edge.i), int(edge.j), gtsam.Pose2(*edge.z), model)


def _prior(gtsam, pose):
    return gtsam.PriorFactorPose2(0, gtsam.Pose2(*pose),
                                  gtsam.noiseModel.Isotropic.Sigma(3, PRIOR_SIGMA))


def _poses(gtsam, values, n):
    out = np.empty((n, 3))
    for k in range(n):
        p = values.atPose2(k)
        out[k] = (p.x(), p.y(), p.theta())
    return out


def optimize_lm(graph, kernel='dcs', width=1.0, robust_loops=False, initial=None,
                iterations=100, tolerance=1e-6):
    """Return the (N, 3) poses Levenberg–Marquardt gives for a PoseGraph (node 0 fixed).

    initial: (N, 3) start poses (default the graph's); the graph itself is not changed.
    """
    gtsam = _gtsam()
    n = len(graph)
    start = graph.poses if initial is None else np.asarray(initial, float)
    factors = gtsam.NonlinearFactorGraph()
    factors.add(_prior(gtsam, start[0]))
    for e in graph.edges:
        factors.add(_factor(gtsam, e, kernel, width, robust_loops))
    values = gtsam.Values()
    for k in range(n):
        values.insert(k, gtsam.Pose2(*start[k]))
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(iterations)
    params.setRelativeErrorTol(tolerance)
    params.setAbsoluteErrorTol(tolerance)
    return _poses(gtsam, gtsam.LevenbergMarquardtOptimizer(factors, values, params).optimize(), n)


def optimize_lm_schedule(graph, phis, robust_loops=False, initial=None, iterations=30):
    """As PoseGraph's DCS schedule (global_pass.optimize_robust): LM at each Φ, warm-started."""
    poses = graph.poses if initial is None else np.asarray(initial, float)
    for phi in phis:
        poses = optimize_lm(graph, 'dcs', phi, robust_loops, poses, iterations)
    return poses


def optimize_isam2(graph, kernel='dcs', width=1.0, robust_loops=False, initial=None,
                   relinearize_threshold=0.01, extra_updates=2):
    """Return the (N, 3) poses iSAM2 gives, adding node k and the edges ending at it each step.

    A new node starts from the estimate of node k − 1 composed with their sequential edge
    (the graph's pose where there is none), as an online back end would predict it;
    extra_updates more updates run after the last node.
    """
    gtsam = _gtsam()
    n = len(graph)
    start = graph.poses if initial is None else np.asarray(initial, float)
    by_end = [[] for _ in range(n)]
    for e in graph.edges:
        by_end[max(e.i, e.j)].append(e)
    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(relinearize_threshold)
    params.relinearizeSkip = 1
    isam = gtsam.ISAM2(params)
    last = None
    for k in range(n):
        factors = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        guess = gtsam.Pose2(*start[k])
        if k == 0:
            factors.add(_prior(gtsam, start[0]))
        for e in by_end[k]:
            factors.add(_factor(gtsam, e, kernel, width, robust_loops))
            if e.i == k - 1 and e.j == k and not e.loop and last is not None:
                guess = last.compose(gtsam.Pose2(*e.z))
        values.insert(k, guess)
        isam.update(factors, values)
        last = isam.calculateEstimatePose2(k)
    for _ in range(extra_updates):
        isam.update()
    return _poses(gtsam, isam.calculateEstimate(), n)

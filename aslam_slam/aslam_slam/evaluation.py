"""Trajectory evaluation: association by time, SE(2) alignment, ATE RMSE, TUM files, drift.

Also ``revisit_consistency``, a map-consistency figure that needs no ground truth: scans
taken at the same place long apart must line up; a broken loop puts their walls apart.
"""

import math

import numpy as np
from scipy.spatial import cKDTree

from aslam_common import se2


def associate(t_est, t_ref, max_dt_s=0.05):
    """Return index pairs (i_est, i_ref) of the nearest reference stamp within max_dt_s."""
    t_est = np.asarray(t_est, dtype=float)
    t_ref = np.asarray(t_ref, dtype=float)
    if len(t_est) == 0 or len(t_ref) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    j = np.clip(np.searchsorted(t_ref, t_est), 1, len(t_ref) - 1) if len(t_ref) > 1 else \
        np.zeros(len(t_est), np.int64)
    if len(t_ref) > 1:
        left_closer = np.abs(t_est - t_ref[j - 1]) <= np.abs(t_est - t_ref[j])
        j = np.where(left_closer, j - 1, j)
    ok = np.abs(t_est - t_ref[j]) <= max_dt_s
    return np.nonzero(ok)[0], j[ok]


def align_se2(est_xy, ref_xy):
    """Return the rigid (x, y, yaw) that best maps est onto ref (least squares, no scale)."""
    a = np.asarray(est_xy, dtype=float)
    b = np.asarray(ref_xy, dtype=float)
    if len(a) == 0:
        return (0.0, 0.0, 0.0)
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    h = (a - ca).T @ (b - cb)
    yaw = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, s = math.cos(yaw), math.sin(yaw)
    t = cb - np.array([[c, -s], [s, c]]) @ ca
    return (float(t[0]), float(t[1]), yaw)


def ate(est, ref, max_dt_s=0.05, align=True):
    """ATE of an estimated (N, 4) t, x, y, yaw trajectory against a reference one.

    Returns a dict: rmse_m, mean_m, max_m, final_m, yaw_rmse_rad, pairs, alignment.
    """
    est = np.asarray(est, dtype=float).reshape(-1, 4)
    ref = np.asarray(ref, dtype=float).reshape(-1, 4)
    i, j = associate(est[:, 0], ref[:, 0], max_dt_s)
    if len(i) == 0:
        raise ValueError('no estimated pose has a reference pose within max_dt_s')
    a, b = est[i], ref[j]
    tf = align_se2(a[:, 1:3], b[:, 1:3]) if align else (0.0, 0.0, 0.0)
    moved = se2.transform_points(tf, a[:, 1:3])
    err = np.hypot(*(moved - b[:, 1:3]).T)
    yaw_err = se2.wrap_angle(a[:, 3] + tf[2] - b[:, 3])
    return {
        'rmse_m': float(np.sqrt(np.mean(err ** 2))),
        'mean_m': float(err.mean()),
        'max_m': float(err.max()),
        'final_m': float(err[-1]),
        'yaw_rmse_rad': float(np.sqrt(np.mean(yaw_err ** 2))),
        'pairs': int(len(i)),
        'alignment': tf,
    }


def path_length(xy):
    """Return the length (m) of a polyline of (N, 2) positions."""
    xy = np.asarray(xy, dtype=float)
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0


def write_tum(path, trajectory):
    """Write (N, 4) t, x, y, yaw as TUM lines ``t x y z qx qy qz qw``."""
    lines = []
    for t, x, y, yaw in np.asarray(trajectory, dtype=float).reshape(-1, 4):
        qx, qy, qz, qw = se2.yaw_to_quaternion(yaw)
        lines.append(f'{t:.6f} {x:.6f} {y:.6f} 0.000000 {qx:.9f} {qy:.9f} {qz:.9f} {qw:.9f}')
    with open(path, 'w') as f:
        f.write('\n'.join(lines) + ('\n' if lines else ''))


def read_tum(path):
    """Read a TUM file back as (N, 4) t, x, y, yaw."""
    rows = []
    with open(path) as f:
        for line in f:
            tok = line.split()
            if len(tok) != 8 or tok[0].startswith('#'):
                continue
            t, x, y, _, qx, qy, qz, qw = (float(v) for v in tok)
            rows.append((t, x, y, se2.quaternion_to_yaw(qx, qy, qz, qw)))
    return np.array(rows, dtype=float).reshape(-1, 4)


def revisit_consistency(poses, scan_points, min_gap_scans=50, radius_m=1.0, max_pairs=200,
                        inlier_m=0.2, max_heading_rad=0.5):
    """How well do scans from the same place, taken long apart, agree? (no ground truth).

    ``poses`` (N, 3) map-frame base poses; ``scan_points`` list of (M_i, 2) base-frame points.
    For pairs of scans within radius_m and max_heading_rad of each other (so they see the
    same walls) but ≥ min_gap_scans apart in time, the later scan's points are put in the
    map and matched to the earlier scan's points.
    Returns a dict: pairs, median_m (median point-to-nearest distance over pairs) and
    inlier_fraction (share of points within inlier_m). A broken loop shows up as doubled
    walls at the revisit: medians of decimetres and a low inlier fraction.
    """
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    tree = cKDTree(poses[:, :2])
    pairs = []
    for j in range(len(poses)):
        for i in sorted(tree.query_ball_point(poses[j, :2], radius_m)):
            if j - i >= min_gap_scans and abs(float(se2.wrap_angle(
                    poses[j, 2] - poses[i, 2]))) <= max_heading_rad:
                pairs.append((i, j))
                break
    if len(pairs) > max_pairs:
        pick = np.linspace(0, len(pairs) - 1, max_pairs).round().astype(int)
        pairs = [pairs[k] for k in pick]
    medians, inliers = [], []
    for i, j in pairs:
        a = se2.transform_points(tuple(poses[i]), scan_points[i])
        b = se2.transform_points(tuple(poses[j]), scan_points[j])
        if len(a) < 10 or len(b) < 10:
            continue
        d, _ = cKDTree(a).query(b, distance_upper_bound=5.0)
        d = np.minimum(d, 5.0)
        medians.append(float(np.median(d)))
        inliers.append(float(np.mean(d <= inlier_m)))
    return {
        'pairs': len(medians),
        'median_m': float(np.median(medians)) if medians else float('nan'),
        'inlier_fraction': float(np.mean(inliers)) if inliers else float('nan'),
    }


def drifted_odometry(poses, scale_error=0.02, yaw_bias_rad_per_m=0.01, noise_xy_m=0.005,
                     noise_yaw_rad=0.002, seed=0):
    """Return a drifted copy of an (N, 3) pose sequence: odometry with scale, bias and noise.

    Each increment is scaled by (1 + scale_error), rotated by yaw_bias × its length and
    perturbed by Gaussian noise, then the increments are chained again from the first pose.
    """
    rng = np.random.default_rng(seed)
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    out = [tuple(poses[0])]
    for k in range(1, len(poses)):
        dx, dy, dth = se2.relative(tuple(poses[k - 1]), tuple(poses[k]))
        dist = math.hypot(dx, dy)
        dx = dx * (1.0 + scale_error) + rng.normal(0.0, noise_xy_m)
        dy = dy * (1.0 + scale_error) + rng.normal(0.0, noise_xy_m)
        dth = dth + yaw_bias_rad_per_m * dist + rng.normal(0.0, noise_yaw_rad)
        out.append(se2.compose(out[-1], (dx, dy, dth)))
    return np.array(out)


def plain_kiss_icp(recording, range_max_m, range_min_m=0.1, voxel_size_m=0.15):
    """Run plain KISS-ICP (its KissICP class, deskew off) over a recording's scans.

    The baseline the issue measured: constant-velocity prediction, no odometry, no loop
    closure. Returns (poses (N, 3) x, y, yaw in its own frame, per-scan register times ms).
    """
    import time

    from kiss_icp.config import KISSConfig
    from kiss_icp.kiss_icp import KissICP

    from aslam_slam.core.scan_points import scan_to_points, to_xyz
    cfg = KISSConfig()
    cfg.data.max_range, cfg.data.min_range, cfg.data.deskew = range_max_m, range_min_m, False
    cfg.mapping.voxel_size = voxel_size_m
    kiss = KissICP(cfg)
    poses, times_ms = [], []
    for s in recording.scans:
        points = to_xyz(scan_to_points(s.ranges_m, s.angles_rad, range_min_m, range_max_m))
        t0 = time.perf_counter()
        kiss.register_frame(points, np.empty(0))
        times_ms.append((time.perf_counter() - t0) * 1e3)
        poses.append(se2.from_matrix4(kiss.last_pose))
    return np.asarray(poses, dtype=float).reshape(-1, 3), np.asarray(times_ms)

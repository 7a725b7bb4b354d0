"""Global back-end pass over a finished run: dense loop search and robust optimisation.

Scans alone, the front end makes a few large local errors (a pose 1 m short in a corridor, a
wrong turn into an unmapped room); every keyframe after such a wrong sequential edge is off
by metres, and its own loop closures, searched around that wrong estimate in a narrow
window, tie it to its own wrong neighbours. Offline, after the last scan, this pass searches
from every ``every``-th keyframe the older keyframes near it in the estimate, nearest first,
in a window as wide as the run's error may be (correlative at a coarse resolution, then ICP),
keeps the matches whose scan fits the candidate's submap tightly, and optimises all edges
with dynamic covariance scaling (Agarwal et al. 2013) on the loop edges, relaxed from almost
least squares to a tight kernel (graduated non-convexity): the many mutually consistent true
closures then outvote the wrong sequential edges and the closures made around them. Then
the keyframes that optimisation moved over research_moved_m are searched again as widely
around the corrected estimate (their first candidates were picked around a wrong one), and a
narrow round around it adds the closures it could not see; both join the last optimisation.
Where the pass broke the sequential edges on both sides of a short run of keyframes and no
closure of them fits, the run is put between its neighbours (place_isolated), and the scans
inside a broken edge are put in time between its keyframes (interpolate_broken_intervals).
Measured on Intel scans alone (910 scans): ATE 1.08 → 0.097 m in ~11 s (0.117 m with the
scans blended and no keyframe re-placed, before the second wide search); most of it is the
~2000 wide correlative searches (branch and bound, block_search.BlockQueue), then ~1500 ICPs
and the 7-stage optimisation.
"""

from collections import OrderedDict
import dataclasses
from dataclasses import dataclass
import math

from kiss_icp.pybind import kiss_icp_pybind as kiss
import numpy as np

from aslam_common import se2
from aslam_slam.core.correlative import LikelihoodField, match
from aslam_slam.core.loop_closure import SubmapIndex, information_matrix, nearest_spread
from aslam_slam.core.pose_graph import PoseGraph
from aslam_slam.core.scan_points import to_xyz

BROKEN_SCANS = ('interpolate', 'blend')
PADDED_KEPT = 16     # submaps that keep their padded search levels (~3 MB each)


@dataclass(frozen=True)
class GlobalPassConfig:
    """Settings of the global pass (run by Slam.finalize)."""

    enabled: bool = True
    scans_alone_only: bool = True      # skip when most scans had an odometry prior
    every: int = 3                     # search from every n-th keyframe
    search_radius_m: float = 10.0      # candidates this close in the run's estimate ...
    window_xy_m: float = 7.0           # ... searched this far around it (first round)
    window_yaw_rad: float = 0.4
    research_moved_m: float = 1.0      # keyframes the first optimisation moved this far are
    # searched again (every ``every``-th of them), as widely, around the corrected estimate;
    # 0 = off
    refine_radius_m: float = 4.0       # second round, around the corrected estimate
    refine_window_xy_m: float = 1.0
    refine_window_yaw_rad: float = 0.2
    min_travel_m: float = 10.0         # a closure spans at least this much path
    submap_keyframes: int = 5          # neighbours on each side of the candidate
    max_candidates: int = 12           # per searching keyframe, spread along the path ...
    closures_per_keyframe: int = 4     # ... tried nearest first until this many verify
    coarse_resolution_m: float = 0.1   # wide search grid; ICP refines the peak
    coarse_sigma_m: float = 0.1
    max_points: int = 60               # scan points scored per pose in the wide search
    min_score: float = 0.45            # coarse score worth an ICP: 80 % of the points
    # within 0.1 m score ≥ 0.8·e^−½ ≈ 0.49 (σ 0.1 m); weaker peaks are not searched
    alternative_m: float = 0.0         # > 0: also ICP the best peak this far from the winner
    inlier_distance_m: float = 0.10
    min_inlier_fraction: float = 0.8   # share of scan points on the submap after ICP
    min_points: int = 40
    sigma_xy_m: float = 0.05           # information of a found closure
    sigma_yaw_rad: float = 0.02
    phi_schedule: tuple = (1e4, 1e3, 1e2, 1e1, 1.0, 0.3, 0.1)   # DCS Φ, loosest first
    # ... when most scans had an odometry prior: the sequential edges are then sound, and
    # below Φ = 1 (DCS's usual value) the kernel voted down true closures with them
    odometry_phi_schedule: tuple = (1e4, 1e3, 1e2, 1e1, 1.0)
    broken_xy_m: float = 0.3           # a sequential edge the pass moved this far (or ...
    broken_yaw_rad: float = 0.1        # ... turned this far) is broken: re-place its scans
    broken_scans: str = 'interpolate'  # ... in time between its keyframes, or 'blend'
    isolated_support_chi2: float = 16.0   # a loop edge this consistent supports its keyframe
    isolated_max_keyframes: int = 5    # longest unsupported run re-placed between neighbours
    place_isolated: bool = True        # re-place unsupported keyframes between broken edges
    iterations: int = 30               # Gauss–Newton steps per Φ

    def validate(self):
        checks = {
            'every': self.every >= 1,
            'search_radius_m': self.search_radius_m > 0.0,
            'window_xy_m': self.window_xy_m > 0.0,
            'window_yaw_rad': self.window_yaw_rad > 0.0,
            'research_moved_m': self.research_moved_m >= 0.0,
            'refine_radius_m': self.refine_radius_m >= 0.0,
            'refine_window_xy_m': self.refine_window_xy_m > 0.0,
            'refine_window_yaw_rad': self.refine_window_yaw_rad > 0.0,
            'min_travel_m': self.min_travel_m >= 0.0,
            'submap_keyframes': self.submap_keyframes >= 0,
            'max_candidates': self.max_candidates >= 1,
            'closures_per_keyframe': self.closures_per_keyframe >= 1,
            'coarse_resolution_m': self.coarse_resolution_m > 0.0,
            'coarse_sigma_m': self.coarse_sigma_m > 0.0,
            'max_points': self.max_points >= 10,
            'min_inlier_fraction': 0.0 < self.min_inlier_fraction <= 1.0,
            'sigma_xy_m': self.sigma_xy_m > 0.0,
            'sigma_yaw_rad': self.sigma_yaw_rad > 0.0,
            'phi_schedule': len(self.phi_schedule) > 0 and all(p > 0 for p in self.phi_schedule),
            'odometry_phi_schedule': len(self.odometry_phi_schedule) > 0
            and all(p > 0 for p in self.odometry_phi_schedule),
            'iterations': self.iterations >= 1,
            'broken_xy_m': self.broken_xy_m > 0.0,
            'broken_yaw_rad': self.broken_yaw_rad > 0.0,
            'broken_scans': self.broken_scans in BROKEN_SCANS,
            'isolated_support_chi2': self.isolated_support_chi2 >= 0.0,
            'isolated_max_keyframes': self.isolated_max_keyframes >= 1,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f'invalid global pass setting(s): {", ".join(bad)}')

    @property
    def information(self):
        return information_matrix(self.sigma_xy_m, self.sigma_yaw_rad)

    def for_run(self, with_odometry):
        """Return the settings for a run with (most scans had) an odometry prior or without."""
        if not with_odometry:
            return self
        return dataclasses.replace(self, phi_schedule=self.odometry_phi_schedule)


@dataclass(frozen=True)
class Closure:
    """A verified closure: pose of keyframe j in keyframe i's frame."""

    i: int
    j: int
    z: tuple
    inlier_fraction: float


def candidate_pairs(poses, travel_m, radius_m, config, searching=None):
    """Return (i, j) pairs: j every config.every keyframes, i up to max_candidates per j.

    i is an older keyframe within radius_m of j in the estimate whose whole submap was
    passed at least min_travel_m of path before j; picks are spread along the path.
    searching (ascending keyframe indices) replaces the every-th keyframes as the j.
    """
    poses = np.asarray(poses)
    travel = np.asarray(travel_m)
    n = len(poses)
    hi = np.minimum(np.arange(n) + config.submap_keyframes, n - 1)
    span_end = travel[hi]                 # path at the last keyframe of i's submap
    pairs = []
    for j in (range(0, n, config.every) if searching is None else searching):
        old = np.nonzero(travel[j] - span_end[:j] >= config.min_travel_m)[0]
        picked = nearest_spread(poses, travel, j, old, radius_m, config.min_travel_m,
                                config.max_candidates)
        pairs.extend((i, j) for i in picked)
    return pairs


class _Submap(SubmapIndex):
    """Keyframe i and its neighbours in i's frame: coarse field, ICP voxel map, k-d tree.

    Most candidates never get past the correlative search: the voxel map and the tree are
    built only for those that do (SubmapIndex).
    """

    def __init__(self, poses, points, i, config, margin_m):
        lo = max(0, i - config.submap_keyframes)
        hi = min(len(points), i + config.submap_keyframes + 1)
        inv = se2.inverse(tuple(poses[i]))
        super().__init__(np.concatenate([
            se2.transform_points(se2.compose(inv, tuple(poses[k])), points[k])
            for k in range(lo, hi)]))
        self.field = LikelihoodField(self.points, config.coarse_resolution_m,
                                     config.coarse_sigma_m, margin_m=margin_m)


def verify(submap, scan_points, guess, window_xy_m, window_yaw_rad, config):
    """Match body-frame scan points to a submap around guess; return (pose, inliers) or None."""
    if len(submap.points) < config.min_points or len(scan_points) < config.min_points:
        return None
    coarse = match(submap.field, scan_points, guess, window_xy_m, window_yaw_rad,
                   max_points=config.max_points, rank_all=False,
                   alternative_m=config.alternative_m, min_score=config.min_score)
    best = None
    for start, score in ((coarse.pose, coarse.score),
                         (coarse.alternative, coarse.alternative_score)):
        if start is None or score < config.min_score:
            continue
        icp = kiss._Registration(50, 1e-4, 1)
        refined = icp._align_points_to_map(kiss._Vector3dVector(to_xyz(scan_points)),
                                           submap.voxels, se2.to_matrix4(start), 0.3, 0.1)
        pose = se2.from_matrix4(refined)
        if math.hypot(pose[0] - start[0], pose[1] - start[1]) > 0.3:
            continue                        # ICP ran away from the correlative peak
        d, _ = submap.tree.query(se2.transform_points(pose, scan_points))
        inliers = float(np.mean(d <= config.inlier_distance_m))
        if inliers >= config.min_inlier_fraction and (best is None or inliers > best[1]):
            best = (pose, inliers)
    return best


def search(poses, points, travel_m, config, radius_m, window_xy_m, window_yaw_rad,
           known=(), searching=None):
    """Return the Closures verified between candidate pairs (skipping known (i, j) pairs).

    searching: the keyframes to search from (candidate_pairs), instead of every every-th.

    Candidates of each searching keyframe are tried nearest first until closures_per_keyframe
    verify: where the estimate is metres off, the true place is often not among the nearest
    few. Submaps are cached while their candidate keeps coming up.
    """
    known = set(known)
    by_j = {}
    for i, j in candidate_pairs(poses, travel_m, radius_m, config, searching):
        if (i, j) not in known:
            by_j.setdefault(j, []).append(i)
    found = []
    cache = {}
    recent = OrderedDict()       # submaps whose field keeps its padded search levels
    for j, cands in sorted(by_j.items()):
        hits = 0
        for i in cands:
            if i not in cache:
                if len(cache) >= 64:
                    del cache[next(iter(cache))]          # the oldest entry
                cache[i] = _Submap(poses, points, i, config, window_xy_m + 0.5)
            recent[i] = cache[i]
            recent.move_to_end(i)
            if len(recent) > PADDED_KEPT:
                recent.popitem(last=False)[1].field.release()
            guess = se2.relative(tuple(poses[i]), tuple(poses[j]))
            hit = verify(cache[i], points[j], guess, window_xy_m, window_yaw_rad, config)
            if hit is not None:
                found.append(Closure(i, j, hit[0], hit[1]))
                hits += 1
                if hits >= config.closures_per_keyframe:
                    break
    return found


def optimize_robust(graph, config):
    """Optimise graph in place with DCS on its robust edges, Φ from loosest to tightest."""
    for phi in config.phi_schedule:
        graph.dcs_phi = phi
        graph.optimize(config.iterations, symmetric=True)
    return graph


def robust_graph(graph, closures, config):
    """Return a new PoseGraph: graph's nodes and edges (loops robust) plus the closures."""
    out = PoseGraph()
    for p in graph.poses:
        out.add_node(p)
    for e in graph.edges:
        out.add_edge(e.i, e.j, e.z, e.information, e.loop, robust=e.loop or e.robust)
    for c in closures:
        out.add_edge(c.i, c.j, c.z, config.information, loop=True, robust=True)
    return out


def moved_keyframes(before, after, config):
    """Return every every-th keyframe (ascending) that moved over research_moved_m."""
    if config.research_moved_m <= 0.0:
        return []
    moved = np.hypot(*(np.asarray(after)[:, :2] - np.asarray(before)[:, :2]).T)
    return np.nonzero(moved > config.research_moved_m)[0][::config.every].tolist()


def run_global_pass(graph, points, travel_m, config):
    """Run the global pass on a finished run's pose graph; return (new graph, statistics).

    After the first optimisation, the keyframes it moved over research_moved_m had their
    candidates picked, and their guesses made, around an estimate that far off: they are
    searched again as widely around the corrected one (Intel scans alone: the front end's
    heading came out 27-30 degrees wrong in the once-visited centre at two of nine
    coarse_ambiguity_gap values, and the rooms after it were first searched 7-9 m from where
    they are). These closures join the narrow round's in the last optimisation.
    """
    wide = search(graph.poses, points, travel_m, config, config.search_radius_m,
                  config.window_xy_m, config.window_yaw_rad)
    out = optimize_robust(robust_graph(graph, wide, config), config)
    again = []
    moved = moved_keyframes(graph.poses, out.poses, config)
    if moved:
        again = search(out.poses, points, travel_m, config, config.search_radius_m,
                       config.window_xy_m, config.window_yaw_rad,
                       known={(c.i, c.j) for c in wide}, searching=moved)
    narrow = []
    if config.refine_radius_m > 0.0:
        narrow = search(out.poses, points, travel_m, config, config.refine_radius_m,
                        config.refine_window_xy_m, config.refine_window_yaw_rad,
                        known={(c.i, c.j) for c in wide + again})
    if again or config.refine_radius_m > 0.0:
        for c in again + narrow:
            out.add_edge(c.i, c.j, c.z, config.information, loop=True, robust=True)
        optimize_robust(out, config)
    return out, {'wide_closures': len(wide), 'moved_keyframes': len(moved),
                 'moved_closures': len(again), 'narrow_closures': len(narrow)}


def broken_edge(kf_reg_poses, kf_poses, k, config):
    """Return True if the optimised keyframes k, k + 1 disagree with the registration.

    Disagreeing by more than broken_xy_m or broken_yaw_rad means the registration went wrong
    somewhere between them: the sequential edge is broken.
    """
    measured = se2.relative(tuple(kf_reg_poses[k]), tuple(kf_reg_poses[k + 1]))
    moved = se2.relative(se2.relative(tuple(kf_poses[k]), tuple(kf_poses[k + 1])), measured)
    return math.hypot(moved[0], moved[1]) > config.broken_xy_m \
        or abs(moved[2]) > config.broken_yaw_rad


def _between(a, b, w):
    """Return the pose a fraction w of the way from pose a to pose b (along a's frame)."""
    d = se2.relative(tuple(a), tuple(b))
    return se2.compose(tuple(a), (w * d[0], w * d[1], w * d[2]))


def place_isolated(graph, kf_reg_poses, stamps, config):
    """Re-place keyframes the pass left with no measurement it trusts; return their indices.

    A short run of keyframes (at most isolated_max_keyframes) with a broken sequential edge
    on both sides (the registration jumped into it and out of it again) and none of whose
    loop edges fits the optimised graph (χ² within isolated_support_chi2) rests on nothing
    but the wrong closures the robust kernel voted down: its pose is a leftover of the
    loosest stage of the optimisation. Such runs (merged where they touch) are put in time
    between the supported keyframes on either side, in place. Measured on Intel scans alone:
    the keyframes of the worst scans (0.66 and 0.83 m off).
    """
    poses = graph.poses
    n = len(poses)
    if n < 3:
        return []
    supported = set()
    for e, c in zip(graph.edges, graph.edge_chi2()):
        if e.loop and c <= config.isolated_support_chi2:
            supported.update((e.i, e.j))
    cuts = [k for k in range(n - 1) if broken_edge(kf_reg_poses, poses, k, config)]
    runs = []
    for c0, c1 in zip(cuts, cuts[1:]):      # keyframes c0 + 1 .. c1 between broken edges
        if c1 - c0 > config.isolated_max_keyframes \
                or any(k in supported for k in range(c0 + 1, c1 + 1)):
            continue
        if runs and runs[-1][1] == c0:
            runs[-1][1] = c1
        else:
            runs.append([c0 + 1, c1])
    stamps = np.asarray(stamps, dtype=float)
    moved = []
    for first, last in runs:
        a, b = first - 1, last + 1
        ta, tb = stamps[a], stamps[b]
        for k in range(first, last + 1):
            w = (stamps[k] - ta) / (tb - ta) if tb > ta else (k - a) / (b - a)
            graph.set_pose(k, _between(poses[a], poses[b], w))
            moved.append(k)
    return moved


def _scans_by_keyframe(anchors):
    """Return {keyframe: indices of the scans anchored to it, in order} from the anchors."""
    by_kf = {}
    for n, (_, k, _) in enumerate(anchors):
        by_kf.setdefault(k, []).append(n)
    return by_kf


def interpolate_broken_intervals(trajectory, anchors, kf_reg_poses, kf_poses, config):
    """Re-place the scans between two keyframes whose sequential edge the pass broke.

    As blend_broken_intervals, but the scans are put in time between the optimised keyframes
    k and k + 1, not moved from their registered poses: the registration that broke the edge
    often jumped and came back inside the stretch (Intel scans alone: a 3 m jump), so its
    poses there carry no shape worth keeping. Returns a new array.
    """
    out = np.array(trajectory, dtype=float, copy=True)
    by_kf = _scans_by_keyframe(anchors)
    for k, scans in by_kf.items():
        inner = scans[1:]                   # the first is the keyframe's own scan
        if not inner or k + 1 not in by_kf or not broken_edge(kf_reg_poses, kf_poses, k, config):
            continue
        t0, t1 = anchors[scans[0]][0], anchors[by_kf[k + 1][0]][0]
        for q, n in enumerate(inner):
            w = (anchors[n][0] - t0) / (t1 - t0) if t1 > t0 else (q + 1) / (len(inner) + 1)
            out[n, 1:] = _between(kf_poses[k], kf_poses[k + 1], w)
    return out


def blend_broken_intervals(trajectory, anchors, kf_reg_poses, kf_poses, config):
    """Re-place the scans between two keyframes whose sequential edge the pass broke.

    trajectory is the (N, 4) t, x, y, yaw of every scan, each scan placed from the keyframe it
    is anchored to (anchors: (stamp, keyframe, pose relative to it in the registration
    frame)). Where the optimised keyframes k, k + 1 disagree with the registration by more
    than broken_xy_m / broken_yaw_rad, the registration went wrong somewhere in between,
    and the scans there are moved in place (in time order) from their pose seen from k
    towards their pose seen from k + 1. Returns a new array.
    """
    out = np.array(trajectory, dtype=float, copy=True)
    by_kf = _scans_by_keyframe(anchors)
    for k, scans in by_kf.items():
        inner = scans[1:]                   # the first is the keyframe's own scan
        if not inner or k + 1 >= len(kf_poses):
            continue
        if not broken_edge(kf_reg_poses, kf_poses, k, config):
            continue
        back = se2.inverse(tuple(kf_reg_poses[k + 1]))
        for q, n in enumerate(inner):
            reg = se2.compose(tuple(kf_reg_poses[k]), anchors[n][2])
            ahead = se2.compose(tuple(kf_poses[k + 1]), se2.compose(back, reg))
            out[n, 1:] = _between(out[n, 1:], ahead, (q + 1) / (len(inner) + 1))
    return out

"""Loop closure: find an old keyframe near the current one and verify a match to it.

Candidates are keyframes within ``search_radius_m`` of the current estimate that were
passed at least ``min_travel_m`` of path earlier. A submap of the candidate and its
neighbours (in the candidate's frame) is searched with the correlative matcher around the
relative pose the graph predicts, refined by KISS-ICP point-to-point ICP, and accepted only
if enough points land near the submap (inlier fraction) — wrong closures bend the map for
good, so the test is strict.
"""

from dataclasses import dataclass

from kiss_icp.pybind import kiss_icp_pybind as kiss
import numpy as np
from scipy.spatial import cKDTree

from aslam_common import se2
from aslam_common.params import check_fields, param
from aslam_slam.core.correlative import LikelihoodField, match
from aslam_slam.core.scan_points import to_xyz


@dataclass(frozen=True)
class LoopClosureConfig:
    """Loop search and verification settings."""

    enabled: bool = param(True, 'detect loops and optimise the pose graph')
    search_radius_m: float = param(4.0, 'look for loop candidates this close', unit='m', gt=0.0)
    min_travel_m: float = param(10.0, 'candidates were passed at least this path ago',
                                unit='m', low=0.0)
    submap_keyframes: int = 5          # neighbours on each side of the candidate
    window_xy_m: float = 0.3            # search window right after a closure, growing by
    window_xy_per_m: float = 0.05       # this per metre travelled since the last closure
    max_window_xy_m: float = 2.0
    window_yaw_rad: float = 0.1
    window_yaw_per_m: float = 0.01
    max_window_yaw_rad: float = 0.5
    field_resolution_m: float = 0.05
    field_sigma_m: float = 0.06
    min_score: float = 0.45            # correlative score (mean likelihood) to try ICP
    inlier_distance_m: float = 0.10
    min_inlier_fraction: float = param(0.65, 'share of scan points a closure must fit',
                                       low=0.0, high=1.0, gt=0.0)
    min_points: int = 40
    max_candidates: int = 2
    attempt_every: int = 1             # try closures on every n-th keyframe
    sigma_xy_m: float = 0.05           # information of an accepted loop edge
    sigma_yaw_rad: float = 0.02
    ambiguity_m: float = 0.4           # > 0: a closure whose correlative runner-up at least
    ambiguity_gap: float = 0.04        # this far off scores within this gap fits two places
    # (a corridor's repeated doors): its edge is loosened by their distance along the line
    # between them (it still fixes the other direction and the heading)

    def validate(self):
        """Raise ValueError (ParameterError for a parameter) naming the bad settings."""
        check_fields(self)
        checks = {
            'submap_keyframes': self.submap_keyframes >= 0,
            'window_xy_m': 0.0 < self.window_xy_m <= self.max_window_xy_m,
            'window_yaw_rad': 0.0 < self.window_yaw_rad <= self.max_window_yaw_rad,
            'window_xy_per_m': self.window_xy_per_m >= 0.0,
            'window_yaw_per_m': self.window_yaw_per_m >= 0.0,
            'field_resolution_m': self.field_resolution_m > 0.0,
            'field_sigma_m': self.field_sigma_m > 0.0,
            'attempt_every': self.attempt_every >= 1,
            'max_candidates': self.max_candidates >= 1,
            'ambiguity_m': self.ambiguity_m >= 0.0,
            'ambiguity_gap': self.ambiguity_gap >= 0.0,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f'invalid loop closure setting(s): {", ".join(bad)}')

    def windows(self, travel_since_closure_m, extra_xy_m=0.0):
        """Return the (xy, yaw) search half-widths after travelling that far unclosed.

        extra_xy_m widens the translation window by what registration could not decide
        since the last closure (e.g. the spread of ambiguous corridor matches).
        """
        d = max(travel_since_closure_m, 0.0)
        return (min(self.window_xy_m + self.window_xy_per_m * d + max(extra_xy_m, 0.0),
                    self.max_window_xy_m),
                min(self.window_yaw_rad + self.window_yaw_per_m * d, self.max_window_yaw_rad))

    @property
    def information(self):
        return information_matrix(self.sigma_xy_m, self.sigma_yaw_rad)


def information_matrix(sigma_xy_m, sigma_yaw_rad):
    """Return the (3, 3) information of an (x, y, yaw) edge with these standard deviations."""
    return np.diag([1.0 / sigma_xy_m ** 2, 1.0 / sigma_xy_m ** 2, 1.0 / sigma_yaw_rad ** 2])


@dataclass(frozen=True)
class LoopClosure:
    """A verified loop: pose of keyframe j in keyframe i's frame."""

    i: int
    j: int
    z: tuple
    score: float
    inlier_fraction: float
    ambiguity: tuple = None     # (m, unit direction in j's frame) to a runner-up place

    def information(self, config):
        """Return the edge's information: config's, loosened along an ambiguity."""
        if self.ambiguity is None:
            return config.information
        dist, (ux, uy) = self.ambiguity
        u = np.array([ux, uy])
        cov = config.sigma_xy_m ** 2 * np.eye(2) + dist ** 2 * np.outer(u, u)
        info = np.zeros((3, 3))
        info[:2, :2] = np.linalg.inv(cov)
        info[2, 2] = 1.0 / config.sigma_yaw_rad ** 2
        return info


def candidates(poses, travel_m, j, config):
    """Return up to max_candidates keyframe indices to test against keyframe j, nearest first."""
    travel = np.asarray(travel_m)
    old = np.nonzero(travel[j] - travel[:j] >= config.min_travel_m)[0]
    return nearest_spread(poses, travel, j, old, config.search_radius_m, config.min_travel_m,
                          config.max_candidates)


def nearest_spread(poses, travel, j, old, radius_m, min_travel_m, max_candidates):
    """Return keyframes of ``old`` within radius_m of keyframe j, nearest first, spread out.

    A pick is skipped when an already picked one lies less than min_travel_m / 2 of path
    from it, so the picks cover different passes through the place, not one pass.
    """
    if len(old) == 0:
        return []
    poses = np.asarray(poses)
    d = np.hypot(*(poses[old, :2] - poses[j, :2]).T)
    near = old[d <= radius_m][np.argsort(d[d <= radius_m])]
    # plain floats: the loop runs over hundreds of nearby keyframes, most of them skipped
    half = min_travel_m / 2
    picked, picked_travel = [], []
    for i, t in zip(near.tolist(), np.asarray(travel, dtype=float)[near].tolist()):
        if all(abs(t - p) > half for p in picked_travel):
            picked.append(i)
            picked_travel.append(t)
        if len(picked) >= max_candidates:
            break
    return picked


def submap_points(poses, points, i, travel_m, j, config):
    """Return the points of keyframe i and its neighbours, in keyframe i's frame."""
    lo = max(0, i - config.submap_keyframes)
    hi = min(len(points), i + config.submap_keyframes + 1)
    inv = se2.inverse(tuple(poses[i]))
    out = []
    for k in range(lo, hi):
        if travel_m[j] - travel_m[k] < config.min_travel_m:
            continue                       # part of the current trajectory segment
        out.append(se2.transform_points(se2.compose(inv, tuple(poses[k])), points[k]))
    return np.concatenate(out) if out else np.zeros((0, 2))


class FieldCache:
    """Likelihood fields of recent candidate submaps, reused while they are fresh.

    A submap lives in its candidate's frame, so its field hardly changes when the graph is
    re-optimised; successive keyframes often test the same candidate.
    """

    def __init__(self, size=8, max_age=30):
        self.size, self.max_age = size, max_age
        self._entries = {}       # candidate → (keyframe index when built, submap, field, index)

    def get(self, i, j, build):
        hit = self._entries.get(i)
        if hit is not None and j - hit[0] <= self.max_age:
            return hit[1], hit[2]
        submap, field = build()
        self._entries[i] = (j, submap, field, SubmapIndex(submap))
        if len(self._entries) > self.size:
            oldest = min(self._entries, key=lambda k: self._entries[k][0])
            del self._entries[oldest]
        return submap, field

    def index(self, i):
        """Return the SubmapIndex of candidate i's cached submap (None if not cached)."""
        hit = self._entries.get(i)
        return hit[3] if hit is not None else None


class SubmapIndex:
    """KISS-ICP voxel map and k-d tree of a submap, built when a verification first needs them.

    A cached submap is verified against several keyframes in a row; the same points give
    the same voxel map and tree, so they are built once.
    """

    def __init__(self, points):
        self.points = points
        self._voxels = self._tree = None

    @property
    def voxels(self):
        if self._voxels is None:
            self._voxels = kiss._VoxelHashMap(0.1, 1e3, 20)
            self._voxels._add_points(kiss._Vector3dVector(to_xyz(self.points)))
        return self._voxels

    @property
    def tree(self):
        if self._tree is None:
            # queried a few times only: the quicker build (~45 %) beats the slightly slower
            # queries; nearest distances are exact either way
            self._tree = cKDTree(self.points, balanced_tree=False, compact_nodes=False)
        return self._tree


def verify(submap, field, scan_points, guess, window_xy_m, window_yaw_rad, config, index=None,
           ambiguity=None):
    """Match scan_points (body frame) to submap around guess; return (pose, score, inliers).

    index: the submap's SubmapIndex if one is kept (else one is built for this call).
    ambiguity: a list that gets (m, unit direction in the scan's frame) to a runner-up place
    fitting about as well (ambiguity_m, ambiguity_gap), or None, when a pose is returned;
    without it no runner-up is searched for.
    """
    if len(submap) < config.min_points or len(scan_points) < config.min_points:
        return None, 0.0, 0.0
    # every block scored and sorted: the block search may break exact ties otherwise, and
    # one other closure changes the rest of the run
    coarse = match(field, scan_points, guess, window_xy_m, window_yaw_rad, max_levels=0,
                   alternative_m=config.ambiguity_m if ambiguity is not None else 0.0)
    if coarse.score < config.min_score:
        return None, coarse.score, 0.0
    alias = None
    if coarse.alternative is not None \
            and coarse.score - coarse.alternative_score < config.ambiguity_gap:
        d = se2.relative(coarse.pose, coarse.alternative)     # in the scan's frame
        dist = float(np.hypot(d[0], d[1]))
        alias = (dist, (d[0] / dist, d[1] / dist))
    if index is None:
        index = SubmapIndex(submap)
    icp = kiss._Registration(50, 1e-4, 1)
    refined = icp._align_points_to_map(kiss._Vector3dVector(to_xyz(scan_points)), index.voxels,
                                       se2.to_matrix4(coarse.pose), 0.3, 0.1)
    pose = se2.from_matrix4(refined)
    if np.hypot(pose[0] - coarse.pose[0], pose[1] - coarse.pose[1]) > 0.3:
        return None, coarse.score, 0.0     # ICP ran away from the correlative peak
    d, _ = index.tree.query(se2.transform_points(pose, scan_points))
    inliers = float(np.mean(d <= config.inlier_distance_m))
    if ambiguity is not None:
        ambiguity.append(alias)
    return pose, coarse.score, inliers


def detect(poses, points, travel_m, j, config, travel_since_closure_m=float('inf'),
           cache=None, extra_window_m=0.0, ambiguity=True):
    """Return the LoopClosure list verified for keyframe j (possibly empty).

    ambiguity: look for a runner-up place of each closure (LoopClosure.ambiguity). Scans
    alone (no odometry prior) the slam passes False: there the sequential edges are already
    loose along ambiguous matches, and a closure loose that way too leaves that direction
    to nothing (Intel scans alone: 0.137 -> 0.395 m ATE).
    """
    found = []
    win_xy, win_yaw = config.windows(travel_since_closure_m, extra_window_m)
    for i in candidates(poses, travel_m, j, config):
        def build(i=i):
            submap = submap_points(poses, points, i, travel_m, j, config)
            return submap, LikelihoodField(submap, config.field_resolution_m,
                                           config.field_sigma_m,
                                           margin_m=config.max_window_xy_m + 0.5)
        submap, field = cache.get(i, j, build) if cache is not None else build()
        guess = se2.relative(tuple(poses[i]), tuple(poses[j]))
        index = cache.index(i) if cache is not None else None
        alias = [] if ambiguity else None
        pose, score, inliers = verify(submap, field, points[j], guess, win_xy, win_yaw, config,
                                      index, alias)
        if pose is not None and inliers >= config.min_inlier_fraction:
            found.append(LoopClosure(i, j, pose, score, inliers, alias[0] if alias else None))
    return found

"""KISS-ICP scan-to-local-map registration of 2D scans with a wheel-odometry motion prior.

KISS-ICP (PyPI kiss-icp) is used through its building blocks — voxel hash map, point-to-point
ICP, adaptive threshold — rather than its ``KissICP`` class, because that class always predicts
with a constant-velocity model. Here the prediction is the odometry increment when there is
one. Scans are fed as z = 0 points with deskew off (identical beam stamps abort KISS-ICP).

Degeneracy: the scan's point-to-line information (core/degeneracy.py) says how well
translation is fixed. Along a weak direction (a featureless corridor) the ICP correction is
faded out and the prediction kept, because ICP there drifts back towards old points. Scans
that are only partly constrained (a corridor with doors) are polished by point-to-line ICP
(core/refine.py), which does not share point-to-point ICP's pull back along walls. So is
every scan of the first ``refine_warmup_m`` of travel, if set: while the local map still
holds only the first scans' sparse points, the pull is strongest on the far, grazing parts
of walls, unequal on the two walls of a corridor, and turns the pose. With the simulator's
360° scans that left a steady 0.007–0.009 rad yaw error from the first metres on (0.2 m off
after 30 m, walls a cell off in the map); a 3 m warm-up polish takes it to 0.0000 rad /
0.001 m. It is off by default because on the real 180° and 240° logs it made things worse
(MIT CSAIL revisit 0.16 → 1.1 m, exp1 0.04 → 0.12 m); the robot's config (360° LD-OEM)
turns it on.
"""

from dataclasses import dataclass
import math

from kiss_icp.pybind import kiss_icp_pybind as kiss
import numpy as np

from aslam_common import se2
from aslam_common.params import check_fields, param, require
from aslam_slam.core.degeneracy import (
    point_to_line_information,
    scan_normals,
    translation_constraint,
)
from aslam_slam.core.refine import MapIndex, point_to_line
from aslam_slam.core.scan_points import to_xyz


@dataclass(frozen=True)
class RegistrationConfig:
    """KISS-ICP settings for a 2D indoor LiDAR (peer_systems.md §4.3) plus degeneracy limits."""

    max_range_m: float = param(30.0, 'KISS-ICP local map radius', unit='m', gt=0.0)
    voxel_size_m: float = param(0.15, 'KISS-ICP voxel size', unit='m', gt=0.0)
    source_voxel_factor: float = 1.0  # KISS uses 1.5; sparse 2D scans need denser sources
    max_points_per_voxel: int = param(20, 'KISS-ICP points kept per voxel', low=1)
    max_iterations: int = param(100, 'KISS-ICP ICP iteration limit', low=1)
    convergence: float = 1e-4
    threads: int = param(1, 'KISS-ICP threads (0 = all cores)', low=0)
    initial_threshold_m: float = param(1.0, 'KISS-ICP adaptive threshold start value',
                                       unit='m', gt=0.0)
    min_motion_m: float = param(0.05, 'KISS-ICP motion below which the threshold holds',
                                unit='m', low=0.0)
    fixed_threshold_m: float = param(0.0, '> 0: fixed correspondence threshold (no adaptive '
                                     'one)', unit='m', low=0.0)
    degenerate_ratio_low: float = param(
        0.02, 'constraint ratio at or below which the weak direction follows odometry',
        low=0.0, high=1.0)
    degenerate_ratio_high: float = param(
        0.08, 'constraint ratio at or above which ICP is trusted fully (>= '
        'degenerate_ratio_low)', low=0.0, high=1.0)
    line_sigma_m: float = 0.05
    refine_iterations: int = 6        # point-to-line steps after KISS-ICP (0 = off)
    refine_max_distance_m: float = 0.3
    refine_every: int = 1             # rebuild the refinement's map index every n scans
    refine_below_ratio: float = 0.25  # refine only scans constrained less than this ...
    refine_warmup_m: float = param(
        0.0, 'polish every scan of the first metres of travel with point-to-line ICP (removes a '
        'start-up yaw bias with 360° scans; 0 = off)', unit='m', low=0.0)

    def validate(self):
        """Raise ParameterError naming the first setting out of range."""
        check_fields(self)
        require(self.convergence > 0.0, 'convergence', f'must be > 0, got {self.convergence}')
        require(self.source_voxel_factor >= 0.5, 'source_voxel_factor', 'must be >= 0.5')
        require(self.refine_iterations >= 0, 'refine_iterations', 'must be >= 0')
        require(self.refine_every >= 1, 'refine_every', 'must be >= 1')
        require(self.degenerate_ratio_low <= self.degenerate_ratio_high, 'degenerate_ratio_high',
                f'must be >= degenerate_ratio_low {self.degenerate_ratio_low}')


@dataclass(frozen=True)
class RegistrationResult:
    """The outcome of registering one scan (all poses in the registration's own frame)."""

    pose: tuple             # fused (x, y, yaw)
    prediction: tuple       # the motion prior applied to the previous pose
    icp_pose: tuple         # where ICP alone converged
    constraint_ratio: float  # translational information λ_min/λ_max (0 = corridor)
    prior_weight: float     # 0..1: how much of the weak direction came from the prior
    weak_direction: tuple   # unit base-frame direction the scan constrains least
    n_points: int           # ICP source points


def _fade(ratio, low, high):
    """Return 1 at or below low, 0 at or above high, linear between."""
    if high <= low:
        return 1.0 if ratio <= low else 0.0
    return float(min(max((high - ratio) / (high - low), 0.0), 1.0))


class ScanRegistration:
    """Registers every scan against a KISS-ICP local voxel map; keeps its own pose frame."""

    def __init__(self, config=RegistrationConfig(), initial_pose=(0.0, 0.0, 0.0)):
        config.validate()
        self.config = config
        self.pose = tuple(initial_pose)
        self.last_delta = (0.0, 0.0, 0.0)
        self._map = kiss._VoxelHashMap(config.voxel_size_m, config.max_range_m,
                                       config.max_points_per_voxel)
        self._icp = kiss._Registration(config.max_iterations, config.convergence, config.threads)
        self._threshold = kiss._AdaptiveThreshold(config.initial_threshold_m,
                                                  config.min_motion_m, config.max_range_m)
        self.frames = 0
        self.travelled_m = 0.0
        self._index = None
        self._index_age = 0
        self._pending = None          # (scan, start, pose) registered, not yet in the map
        self._previous = self.pose

    def reset(self, pose=(0.0, 0.0, 0.0)):
        """Drop the local map and restart at pose."""
        self.__init__(self.config, pose)

    def commit(self):
        """Put the last registered scan into the local map (see register)."""
        if self._pending is None:
            return
        downsampled, start, pose = self._pending
        self._pending = None
        self._threshold._update_model_deviation(
            np.linalg.inv(se2.to_matrix4(start)) @ se2.to_matrix4(pose))
        self._map._update(downsampled, se2.to_matrix4(pose))

    def override_pose(self, pose):
        """Replace the last registered pose (e.g. by odometry's); its scan is dropped."""
        self._pending = None
        self.travelled_m -= math.hypot(self.last_delta[0], self.last_delta[1])
        self.pose = tuple(pose)
        self.last_delta = se2.relative(self._previous, self.pose)
        self.travelled_m += math.hypot(self.last_delta[0], self.last_delta[1])

    def local_map_points(self):
        """Return the local map as (M, 2) points (for coarse matching and display)."""
        pts = np.asarray(self._map._point_cloud())
        return pts[:, :2] if pts.size else np.zeros((0, 2))

    def rebuild_map(self, points_xy):
        """Replace the local map by these points (registration frame), e.g. after loop closures.

        The voxels keep the first points they get, so pass the most trusted (recent) first.
        """
        self._map._clear()
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        if len(pts):
            cloud = kiss._voxel_down_sample(kiss._Vector3dVector(to_xyz(pts)),
                                            self.config.voxel_size_m * 0.5)
            self._map._add_points(cloud)
            self._map._remove_far_away_points(np.array([self.pose[0], self.pose[1], 0.0]))
        self._index = None

    def predict(self, motion=None):
        """Return the prior pose: previous pose ⊕ motion (default: constant velocity)."""
        return se2.compose(self.pose, self.last_delta if motion is None else motion)

    def register(self, points_xy, motion=None, guess=None, prior_on_weak=True, commit=True):
        """Register one scan (points in beam order, base frame); return RegistrationResult.

        ``motion`` is the odometry increment since the previous scan (None: constant
        velocity) and gives the prediction; ``guess`` (e.g. a coarse search result) is
        where ICP starts instead. Along a weak direction the result fades to the prediction
        when ``prior_on_weak``, else to the start pose. Without ``commit`` the scan is not
        yet put into the local map: call commit() once it is judged trustworthy, or
        override_pose() to put the robot elsewhere (the scan then never enters the map).
        """
        cfg = self.config
        prediction = self.predict(motion)
        start = prediction if guess is None else tuple(guess)
        weak_anchor = prediction if prior_on_weak else start
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        frame = kiss._Vector3dVector(to_xyz(pts))
        downsampled = kiss._voxel_down_sample(frame, cfg.voxel_size_m * 0.5)
        source = kiss._voxel_down_sample(downsampled, cfg.voxel_size_m * cfg.source_voxel_factor)
        n_source = len(source)
        if self._map._empty() or n_source < 3:
            icp_pose = start
        else:
            sigma = (cfg.fixed_threshold_m if cfg.fixed_threshold_m > 0.0
                     else self._threshold._compute_threshold())
            result = self._icp._align_points_to_map(source, self._map, se2.to_matrix4(start),
                                                    3.0 * sigma, sigma)
            icp_pose = se2.from_matrix4(result)
        idx, normals = scan_normals(pts)
        constraint = translation_constraint(
            point_to_line_information(pts[idx], normals, cfg.line_sigma_m))
        # Corridor-like scans, and the first metres, with an independent prior: polish along
        # the walls, where point-to-point ICP pulls back. (Without a prior, e.g. after a
        # coarse search on scans alone, the polish was measured to do more harm than good
        # on Intel.)
        if (cfg.refine_iterations > 0 and prior_on_weak
                and (constraint.ratio < cfg.refine_below_ratio
                     or self.travelled_m < cfg.refine_warmup_m)
                and not self._map._empty() and len(idx) >= 20):
            if self._index is None or self._index_age >= cfg.refine_every:
                self._index = MapIndex(self.local_map_points())
                self._index_age = 0
            self._index_age += 1
            refined = point_to_line(self._index, pts[idx], normals, icp_pose,
                                    cfg.refine_iterations, cfg.refine_max_distance_m)
            if refined.inlier_fraction >= 0.3:
                icp_pose = refined.pose
        weight = _fade(constraint.ratio, cfg.degenerate_ratio_low, cfg.degenerate_ratio_high)
        delta = se2.relative(weak_anchor, icp_pose)
        v = constraint.weak_direction
        along = delta[0] * v[0] + delta[1] * v[1]
        delta = (delta[0] - weight * along * v[0], delta[1] - weight * along * v[1], delta[2])
        pose = se2.compose(weak_anchor, delta)
        if not all(math.isfinite(c) for c in pose):
            pose = start
        self._pending = (downsampled, start, pose)
        if commit:
            self.commit()
        self._previous = self.pose
        self.last_delta = se2.relative(self.pose, pose)
        self.travelled_m += math.hypot(self.last_delta[0], self.last_delta[1])
        self.pose = pose
        self.frames += 1
        return RegistrationResult(pose=pose, prediction=weak_anchor, icp_pose=icp_pose,
                                  constraint_ratio=constraint.ratio, prior_weight=weight,
                                  weak_direction=tuple(constraint.weak_direction),
                                  n_points=n_source)

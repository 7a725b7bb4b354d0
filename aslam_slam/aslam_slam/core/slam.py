"""The SLAM pipeline: feed scans and odometry, get corrected poses, map→odom and the grid.

Per scan: odometry at the scan stamp (interpolated or extrapolated) gives the motion prior;
KISS-ICP registration against the local map corrects it (keeping the prior along directions
the scan cannot see); every ``map_update_distance_m`` / ``map_update_angle_rad`` the scan
becomes a keyframe: a pose-graph node, a loop-closure attempt, and an occupancy update; so
does the scan where the robot comes to rest (``rest``, off by default), the view from a goal.

Frames: the registration runs in its own continuous frame; the pose graph's loop closures
give a correction (map ← registration frame) updated at each closure, so the local map the
registration matches against is never disturbed. map→odom = T_map_base · T_odom_base⁻¹.
"""

from collections import deque
from dataclasses import dataclass, field, replace
import math
import time

import numpy as np
from scipy.spatial import cKDTree

from aslam_common import se2
from aslam_common.params import check_fields, param, require
from aslam_slam.core.correlative import FieldArena, LikelihoodField, icp_inliers, match
from aslam_slam.core.global_pass import (
    GlobalPassConfig,
    blend_broken_intervals,
    interpolate_broken_intervals,
    place_isolated,
    run_global_pass,
)
from aslam_slam.core.health import LOST, Health, HealthConfig, KeyframeView, Verdict
from aslam_slam.core.loop_closure import FieldCache, LoopClosureConfig, detect
from aslam_slam.core.occupancy_grid import GridConfig, OccupancyGrid
from aslam_slam.core.odometry import OdometryBuffer
from aslam_slam.core.pose_graph import PoseGraph
from aslam_slam.core.registration import RegistrationConfig, ScanRegistration
from aslam_slam.core.rest import RestConfig, RestDetector
from aslam_slam.core.scan_points import scan_to_rays

COARSE_MODES = ('auto', 'always', 'never')
M2O_PENDING = 100        # scans past the last odometry sample kept for map→odom
# An odometry prior starts where the previous one ended, so that what the registration took
# of an extrapolation's error is taken back; an error larger than this (the previous scan's
# odometry, extrapolated then, bracketed by samples since) is not: see Slam._prior_start.
PRIOR_TAKEBACK_MAX_M = 0.5
KEYFRAME_VIEWS = 2       # a scan is judged against this many last keyframes (health)


@dataclass(frozen=True)
class SlamConfig:
    """Every setting of the pipeline; the defaults are the paper's and slam_toolbox's."""

    initial_pose: tuple = param((0.0, 0.0, 0.0), 'map-frame pose [x, y, yaw] of base_frame at '
                                'the first scan', unit='m, m, rad', length=3)
    range_min_m: float = param(0.1, 'ignore returns closer than this (chassis hits)', unit='m',
                               low=0.0)
    range_max_m: float = param(30.0, 'ignore returns farther than this (treated as no return; '
                               '> range_min_m)', unit='m')
    no_return_clear_m: float = param(4.0, 'no-return beams mark free space up to this range '
                                     '(0 = never)', unit='m', low=0.0)
    map_update_distance_m: float = param(0.5, 'integrate a scan into the grid after this '
                                         'travel (paper: 0.5)', unit='m', low=0.0)
    map_update_angle_rad: float = param(0.5, '... or after this rotation', unit='rad', low=0.0)
    use_odometry: bool = param(True, 'use /odom as the registration motion prior')
    odom_timeout_s: float = param(2.0, 'odometry older than this (vs the scan) is not used, '
                                  '> 0', unit='s', gt=0.0)
    max_extrapolation_s: float = param(1.5, 'longest constant-velocity extrapolation past the '
                                       'latest /odom', unit='s', low=0.0)
    coarse_search: str = param('auto', 'correlative pre-alignment: auto (only without '
                               'odometry), always, never', choices=COARSE_MODES)
    coarse_window_xy_m: float = 1.3
    coarse_window_yaw_rad: float = 0.7
    coarse_max_range_m: float = 10.0
    coarse_window_motion: float = 0.0         # > 0: windows this × the last registered step
    coarse_window_margin_xy_m: float = 0.25   # ... + these (at most the windows above; a
    coarse_window_margin_yaw_rad: float = 0.25  # ... best on its border: the full windows)
    coarse_ambiguity_gap: float = 0.04        # runner-up this close in score: ambiguous match
    coarse_alternative_m: float = 0.4         # ... if at least this far from the winner
    s2s_keyframes: int = 1                    # scans alone, close or weak local-map match: ...
    s2s_gate_gap: float = 0.04                # ... (runner-up this close, or a winner ...
    s2s_gate_score: float = 0.6               # ... scoring below this) also search the last
    s2s_weight_map: float = 2.0               # ... keyframes; pick by ICP fit to them + this·map
    s2s_inlier_m: float = 0.1                 # ... fit: share of points this close after ICP
    s2s_margin: float = 0.05                  # ... overturn the local map's pick only by this
    seq_sigma_xy_m: float = 0.02              # keyframe-to-keyframe edge noise, plus ...
    seq_sigma_xy_per_m: float = 0.03          # ... this per metre travelled
    seq_sigma_yaw_rad: float = 0.01
    seq_sigma_yaw_per_rad: float = 0.03
    seq_weak_sigma_m: float = 0.5             # along a direction neither scans nor odometry fix
    rebuild_shift_m: float = 0.03             # rebuild the grid when a keyframe moved more
    local_map_radius_m: float = 15.0          # after a closure (scans alone) the local map is ...
    local_map_keyframes: int = 60             # ... rebuilt from this many keyframes this close
    local_map_shift_m: float = 0.0            # ... when one of them moved more than this
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    loop: LoopClosureConfig = field(default_factory=LoopClosureConfig)
    rest: RestConfig = field(default_factory=RestConfig)   # a keyframe where the robot stops
    global_pass: GlobalPassConfig = field(default_factory=GlobalPassConfig)  # Slam.finalize
    health: HealthConfig = field(default_factory=HealthConfig)   # OK / DEGRADED / LOST

    def validate(self):
        """Raise ValueError (ParameterError for a parameter) naming the bad setting."""
        check_fields(self)
        require(self.range_max_m > self.range_min_m, 'range_max_m',
                f'must be above range_min_m {self.range_min_m}, got {self.range_max_m}')
        checks = {
            'coarse_window_xy_m': self.coarse_window_xy_m > 0.0,
            'coarse_window_yaw_rad': self.coarse_window_yaw_rad > 0.0,
            'coarse_max_range_m': self.coarse_max_range_m > 0.0,
            'coarse_window_motion': self.coarse_window_motion >= 0.0,
            'coarse_window_margin_xy_m': self.coarse_window_margin_xy_m > 0.0,
            'coarse_window_margin_yaw_rad': self.coarse_window_margin_yaw_rad > 0.0,
            'coarse_ambiguity_gap': self.coarse_ambiguity_gap >= 0.0,
            'coarse_alternative_m': self.coarse_alternative_m >= 0.0,
            's2s_keyframes': self.s2s_keyframes >= 0,
            's2s_gate_gap': self.s2s_gate_gap >= 0.0,
            's2s_gate_score': self.s2s_gate_score >= 0.0,
            's2s_weight_map': self.s2s_weight_map >= 0.0,
            's2s_inlier_m': self.s2s_inlier_m > 0.0,
            's2s_margin': self.s2s_margin >= 0.0,
            'local_map_radius_m': self.local_map_radius_m > 0.0,
            'local_map_keyframes': self.local_map_keyframes >= 0,
            'local_map_shift_m': self.local_map_shift_m >= 0.0,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f'invalid SLAM setting(s): {", ".join(bad)}')
        self.registration.validate()
        self.grid.validate()
        self.loop.validate()
        self.rest.validate()
        self.global_pass.validate()
        self.health.validate()


@dataclass(frozen=True)
class ScanResult:
    """What processing one scan produced."""

    stamp_s: float
    pose: tuple               # corrected base_link pose in map
    map_to_odom: tuple        # None until odometry has been seen
    keyframe: bool            # integrated into the grid
    loop_closures: int        # verified closures added at this scan
    constraint_ratio: float   # 0 = corridor-like, 1 = well constrained
    prior_weight: float       # share of the weak direction taken from the prior
    used_odometry: bool
    covariance: np.ndarray    # 3 × 3 (x, y, yaw), map frame
    timing_ms: dict           # stage → wall ms; 'cpu': the scan's CPU ms (this thread)
    rest_keyframe: bool = False   # the keyframe is the view where the robot came to rest
    state: str = 'OK'             # localisation state after this scan (core/health.py)
    reasons: tuple = ()           # what this scan's checks raised


def _on_border(pose, centre, win_xy, win_yaw):
    """Return True if pose lies in the outer block (0.2 m) or 0.05 rad of match's window."""
    reach = math.ceil(win_xy / 0.2) * 0.2         # match covers whole blocks of 4 × 0.05 m
    return (max(abs(pose[0] - centre[0]), abs(pose[1] - centre[1])) >= reach - 0.2
            or abs(se2.wrap_angle(pose[2] - centre[2])) >= win_yaw - 0.05)


class Slam:
    """One robot's SLAM state: registration, keyframes, pose graph, grid."""

    def __init__(self, config=SlamConfig()):
        config.validate()
        self.config = config
        self.odometry = OdometryBuffer(max_extrapolation_s=config.max_extrapolation_s)
        self.registration = ScanRegistration(config.registration, config.initial_pose)
        self.graph = PoseGraph()
        self._grid = OccupancyGrid(config.grid)
        self.correction = (0.0, 0.0, 0.0)     # map ← registration frame
        self.pose = tuple(config.initial_pose)
        self.map_to_odom = None
        self._m2o_anchor = None               # (stamp, registration pose) map→odom is from
        self._m2o_pending = deque(maxlen=M2O_PENDING)   # such scans past the odometry
        self._last_odom = None                # odom pose at the previous scan
        self._last_stamp = None               # stamp of the previous scan
        self._last_reg_pose = None            # registration pose of the previous scan
        self._rest = RestDetector(config.rest)
        self._first_stamp = None              # stamp of the first scan
        self._kf_reg_poses = []               # registration-frame pose of each keyframe
        self._kf_points = []                  # hit points (base frame, float32)
        self._kf_rays = []                    # (end_xy float32, hit) for the grid
        self._kf_stamps = []
        self._kf_travel = []                  # path length at each keyframe
        self._kf_integrated = np.zeros((0, 3))  # pose each keyframe was put in the grid with
        self._kf_map_poses = np.zeros((0, 3))   # pose its points have in the local map
        self._travel_m = 0.0
        self._scan_anchor = []                # (stamp, keyframe index, pose rel. to it)
        self._pending_blind = (0.0, (1.0, 0.0))   # (share unconstrained, direction)
        self._pending_ambiguity = []          # (m, base-frame unit direction) since keyframe
        self._ambiguity_since_closure_m = 0.0
        self._loop_cache = FieldCache()
        self._coarse_arena = FieldArena()     # the coarse search's field memory, per scan
        self._travel_at_closure = 0.0
        self.scans_processed = 0
        self.ambiguous_matches = 0            # scans-alone matches with a close runner-up
        self.s2s_searches = 0                 # ... also searched against the last keyframes
        self.s2s_swaps = 0                    # ... where that changed the guess
        self.coarse_widened = 0               # coarse searches redone with the full windows
        self.local_map_rebuilds = 0
        self.rest_keyframes = 0               # keyframes taken where the robot came to rest
        self.loop_closures = 0
        self.global_closures = 0              # closures the global pass (finalize) added
        self._finalized = False               # the global pass has run
        self.scans_with_prior = 0             # scans registered with an odometry prior
        self.rejected_scans = 0
        self.stale_odometry = 0
        self.health = Health(config.health)
        self._kf_views = deque(maxlen=KEYFRAME_VIEWS)   # (index, KeyframeView) of the last
        self.relocalise_searches = 0          # wide searches while lost

    # ----------------------------------------------------------------- inputs
    def add_odometry(self, stamp_s, pose, twist=None):
        """Add one wheel-odometry sample (odom frame)."""
        if all(math.isfinite(v) for v in pose):
            self.odometry.add(stamp_s, pose, twist)
            self._settle_map_to_odom()

    def _settle_map_to_odom(self):
        """Place map→odom with the newest scan that odometry now reaches past.

        A scan newer than the last odometry sample only has extrapolated odometry, wrong as
        soon as the robot speeds up, slows or stops (over LoRa the samples are ~1 s apart:
        right after a stop, map→odom was off by the whole overshoot, and so was every path
        sent in odom). Such scans wait here until the next sample brackets them.
        """
        latest = self.odometry.latest_stamp
        reached = None
        while self._m2o_pending and self._m2o_pending[0][0] <= latest:
            reached = self._m2o_pending.popleft()
        if reached is not None:
            self._place_map_to_odom(*reached)

    def _place_map_to_odom(self, stamp_s, reg_pose):
        """Set map→odom from one scan's registration pose and the odometry at its stamp."""
        self._m2o_anchor = (stamp_s, reg_pose)
        odom = self.odometry.pose_at(stamp_s)
        self.map_to_odom = se2.compose(se2.compose(self.correction, reg_pose), se2.inverse(odom))

    def process_scan(self, stamp_s, ranges_m, angles_rad, mount=(0.0, 0.0, 0.0)):
        """Process one scan; return a ScanResult (None if the scan had too few points)."""
        cfg = self.config
        t0, c0 = time.perf_counter(), time.thread_time()
        rays = scan_to_rays(ranges_m, angles_rad, cfg.range_min_m, cfg.range_max_m, mount,
                            cfg.no_return_clear_m)
        points = rays.hit_points
        if len(points) < 5:
            self.rejected_scans += 1
            if cfg.health.enabled and self.scans_processed:
                self.health.featureless()
            return None
        if self._first_stamp is None:
            self._first_stamp = stamp_s
        odom = self._odometry_at(stamp_s)
        motion = None
        # Odometry always places the odom frame (map→odom); it is a prior only if wanted.
        if cfg.use_odometry and odom is not None:
            last = self._prior_start()
            if last is not None:
                motion = se2.relative(last, odom)
        guess = ambiguity = None
        judge = cfg.health.enabled and self.scans_processed > 0
        acting = judge and cfg.health.act_when_lost     # else LOST is reported, not acted on
        lost = acting and self.health.state == LOST
        coarse = cfg.coarse_search == 'always' or (cfg.coarse_search == 'auto' and motion is None)
        t1 = time.perf_counter()
        if lost:
            guess = self._relocalise_guess(points, motion)
        elif coarse and self.scans_processed > 0:
            guess, ambiguity = self._coarse_guess(points, motion)
        t2 = time.perf_counter()
        previous = self.registration.pose
        result = self.registration.register(points, motion, guess=guess,
                                            prior_on_weak=guess is None, commit=not acting)
        verdict = Verdict()
        if judge:
            result, verdict = self._judge(points, result, previous, motion, ambiguity, acting)
        t3 = time.perf_counter()
        pose = se2.compose(self.correction, result.pose)
        step = se2.relative(self.pose, pose) if self.scans_processed else (0.0, 0.0, 0.0)
        self._travel_m += math.hypot(step[0], step[1])
        trusted = not acting or self.health.state != LOST
        keyframe = trusted and (not acting or cfg.health.bad_keyframes or not verdict.bad) \
            and self._is_keyframe(result.pose)
        rest = False
        if self._kf_reg_poses and trusted:
            # the registered step, not odometry: over LoRa /odom comes at ~1 Hz, and its
            # extrapolation keeps a stopped robot moving until the next sample
            moved = se2.relative(self._last_reg_pose or result.pose, result.pose)
            rest = self._rest.update(moved, se2.relative(self._kf_reg_poses[-1], result.pose))
            rest = rest and not keyframe
            keyframe = keyframe or rest
            self.rest_keyframes += rest
        # The weakest scan since the last keyframe decides how loose the next edge is.
        blind = result.prior_weight * (0.0 if motion is not None else 1.0)
        if blind >= self._pending_blind[0]:
            self._pending_blind = (blind, result.weak_direction)
        if ambiguity is not None and trusted:
            self._pending_ambiguity.append(ambiguity)
            self.ambiguous_matches += 1
            self._ambiguity_since_closure_m += ambiguity[0]
        closures = 0
        if keyframe:
            closures = self._add_keyframe(stamp_s, result.pose, rays,
                                          without_prior=motion is None)
            self._pending_blind = (0.0, (1.0, 0.0))
            self._pending_ambiguity = []
            pose = se2.compose(self.correction, result.pose)
        t4 = time.perf_counter()
        if keyframe and self._grid_current():
            self._integrate_pending()
        t5 = time.perf_counter()
        kf = len(self._kf_reg_poses) - 1
        self._scan_anchor.append((stamp_s, kf, se2.relative(self._kf_reg_poses[kf], result.pose)))
        self.pose = pose
        self._last_odom = odom             # None: the next prior must not span this scan
        self._last_stamp = stamp_s
        self._last_reg_pose = result.pose
        if odom is not None:
            if stamp_s <= self.odometry.latest_stamp or self.map_to_odom is None:
                self._place_map_to_odom(stamp_s, result.pose)
                self._m2o_pending.clear()
            else:
                self._m2o_pending.append((stamp_s, result.pose))
        elif len(self.odometry) == 0 and stamp_s - self._first_stamp >= cfg.odom_timeout_s:
            # No odometry at all: the registration's own frame stands in for odom. Not before
            # odom_timeout_s: over LoRa the first /odom often comes after the first scans, and
            # an identity map→odom meanwhile puts the robot at the odom origin in the map.
            self.map_to_odom = self.correction
        self.scans_processed += 1
        self.scans_with_prior += motion is not None
        return ScanResult(
            stamp_s=stamp_s, pose=pose, map_to_odom=self.map_to_odom, keyframe=keyframe,
            loop_closures=closures, constraint_ratio=result.constraint_ratio,
            prior_weight=result.prior_weight, used_odometry=motion is not None,
            covariance=self.health.inflate(self._covariance(pose, result), pose, ambiguity)
            if judge else self._covariance(pose, result),
            timing_ms={'preprocess': (t1 - t0) * 1e3, 'coarse': (t2 - t1) * 1e3,
                       'registration': (t3 - t2) * 1e3, 'loop': (t4 - t3) * 1e3,
                       'map': (t5 - t4) * 1e3, 'total': (t5 - t0) * 1e3,
                       'cpu': (time.thread_time() - c0) * 1e3},   # this thread's CPU time
            rest_keyframe=rest, state=self.health.state, reasons=tuple(verdict.reasons))

    def global_pass_due(self):
        """Return True if finalize would run the global pass (see finalize)."""
        cfg = self.config.global_pass
        return cfg.enabled and self.config.loop.enabled and len(self.graph) >= 2 \
            and not (cfg.scans_alone_only and 2 * self.scans_with_prior > self.scans_processed)

    def finalize(self):
        """After the last scan: the global pass (wide loop search, robust optimisation).

        Runs with loop closure on (with scans_alone_only, only when most scans had no
        odometry prior; with a prior, on the pass's odometry_phi_schedule); re-places the
        keyframes it left unsupported (global_pass.place_isolated), rebuilds the grid and
        re-expresses the trajectory through the optimised keyframes. Returns the pass's
        statistics (None if it did not run; 'isolated' lists the re-placed keyframes).
        """
        if not self.global_pass_due():
            return None
        cfg = self.config.global_pass.for_run(2 * self.scans_with_prior > self.scans_processed)
        t0 = time.perf_counter()
        self.graph, stats = run_global_pass(self.graph, self._kf_points, self._kf_travel, cfg)
        stats['isolated'] = place_isolated(self.graph, self._kf_reg_poses, self._kf_stamps,
                                           cfg) if cfg.place_isolated else []
        self.global_closures = stats['wide_closures'] + stats['moved_closures'] \
            + stats['narrow_closures']
        self._finalized = True
        self.correction = se2.compose(tuple(self.graph.poses[-1]),
                                      se2.inverse(self._kf_reg_poses[-1]))
        self.pose = se2.compose(self.correction, self._last_reg_pose)
        if self._m2o_anchor is not None:
            self._place_map_to_odom(*self._m2o_anchor)     # through the new correction
        elif len(self.odometry) == 0 and self.map_to_odom is not None:
            self.map_to_odom = self.correction
        self.rebuild_grid()
        stats['seconds'] = time.perf_counter() - t0
        return stats

    # ---------------------------------------------------------------- outputs
    @property
    def keyframes(self):
        return len(self._kf_reg_poses)

    def grid(self):
        """Return the occupancy grid, rebuilt first if loop closures moved keyframes."""
        if not self._grid_current():
            self.rebuild_grid()
        return self._grid

    def rebuild_grid(self):
        """Re-integrate every keyframe at its current graph pose."""
        self._grid.clear()
        self._kf_integrated = np.zeros((0, 3))
        self._integrate_pending()

    def keyframe_poses(self):
        """Return the (K, 3) map poses of the keyframes (optimised)."""
        return self.graph.poses.copy()

    def keyframe_stamps(self):
        """Return the scan stamps (s) of the keyframes."""
        return np.asarray(self._kf_stamps, dtype=float)

    def keyframe_points(self):
        """Return the base-frame hit points of every keyframe."""
        return list(self._kf_points)

    def trajectory(self):
        """Return (N, 4) t, x, y, yaw of every processed scan with the final graph poses.

        After the global pass, scans between two keyframes whose edge it broke are put in
        time between them (global_pass.interpolate_broken_intervals, or blended:
        broken_scans).
        """
        poses = self.graph.poses
        out = np.empty((len(self._scan_anchor), 4))
        for n, (stamp, kf, rel) in enumerate(self._scan_anchor):
            out[n] = (stamp, *se2.compose(tuple(poses[kf]), rel))
        if self._finalized:
            cfg = self.config.global_pass
            fix = interpolate_broken_intervals if cfg.broken_scans == 'interpolate' \
                else blend_broken_intervals
            out = fix(out, self._scan_anchor, self._kf_reg_poses, poses, cfg)
        return out

    # ---------------------------------------------------------------- helpers
    def _judge(self, points, result, previous, motion, ambiguity, acting=True):
        """Check the registration (core/health.py), advance the state; commit or drop it.

        Without ``acting`` (health.act_when_lost false, the default) the state and its
        reasons are only reported: the registration stands and is committed as it is.

        Every scan while lost stays out of the local map and the keyframes; a bad one's pose
        is the odometry prediction (without odometry the registration's guess stands:
        nothing better to track with), and the robot is tracked with odometry until a scan
        matches the map well again. The bad scans before LOST (lost_after − 1) are not
        made keyframes (a due keyframe waits for the next scan) but stay in the local map
        and keep their pose: dropping them too changed the real-log results (they are
        chaotic: Intel scans alone 9.7 → 10.4 m, MIT CSAIL revisit 0.16 → 0.70 m).
        """
        cfg = self.config
        views = [(se2.relative(tuple(self._kf_map_poses[k]), result.pose), view)
                 for k, view in self._kf_views]
        degenerate = motion is None \
            and result.constraint_ratio <= cfg.registration.degenerate_ratio_low
        verdict = self.health.check(points, views, ambiguity=ambiguity,
                                    degenerate=degenerate,
                                    step=se2.relative(previous, result.pose),
                                    odom_step=motion)
        was_lost = self.health.state == LOST
        state = self.health.update(verdict, se2.compose(self.correction, result.pose), motion)
        if not acting:
            return result, verdict
        if state == LOST and (verdict.bad or not was_lost) and motion is not None:
            tracked = se2.compose(previous, motion)
            self.registration.override_pose(tracked)
            result = replace(result, pose=tracked, icp_pose=tracked)
        if state != LOST:
            self.registration.commit()
        return result, verdict

    def _relocalise_guess(self, points, motion):
        """While lost: a wide correlative search around the odometry (or last) estimate."""
        cfg, hc = self.config, self.config.health
        pred = self.registration.predict((0.0, 0.0, 0.0) if motion is None else motion)
        near = points[np.hypot(points[:, 0], points[:, 1]) <= cfg.coarse_max_range_m]
        ref = self.registration.local_map_points()
        if len(near) < 10 or len(ref) < 10:
            return None
        self.relocalise_searches += 1
        reach = cfg.coarse_max_range_m + hc.relocalise_window_xy_m + 1.0
        field = LikelihoodField(
            ref, 0.05, 0.08, margin_m=hc.relocalise_window_xy_m + 0.5,
            bounds=((pred[0] - reach, pred[1] - reach), (pred[0] + reach, pred[1] + reach)))
        found = match(field, near, pred, hc.relocalise_window_xy_m,
                      hc.relocalise_window_yaw_rad, max_points=120)
        return found.pose if found.score > 0.3 else None

    def _prior_start(self):
        """Return the odometry pose the next prior starts from (None: no prior).

        The previous scan's odometry as used then: over LoRa that scan was often past the
        newest sample, so it was extrapolated, and the registration took some of that
        error (ICP converges near its prediction); starting here takes it back (measured
        better on paper_corridor than starting from the pose as known now). But an error
        over PRIOR_TAKEBACK_MAX_M is no stop's overshoot (those were ≤ 0.27 m): it is a
        wrong twist, which ICP rejected scan by scan, and taken back it became a jump the
        other way that ICP could not undo (seen: 1.3 m in a room after a twist about 4x
        too high). Then, and when odometry is back after scans without it (stale, a late /odom
        burst), the prior starts from the previous scan's odometry as known now, not from
        the last scan that had odometry, which the registration has already moved on from.
        """
        if self._last_stamp is None or self._last_stamp < self.odometry.earliest_stamp:
            return self._last_odom
        known = self.odometry.pose_at(self._last_stamp)
        used = self._last_odom
        if used is not None and math.hypot(*se2.relative(known, used)[:2]) \
                <= PRIOR_TAKEBACK_MAX_M:
            return used
        return known

    def _odometry_at(self, stamp_s):
        cfg = self.config
        if len(self.odometry) == 0:
            return None
        if stamp_s - self.odometry.latest_stamp > cfg.odom_timeout_s:
            self.stale_odometry += 1
            return None
        return self.odometry.pose_at(stamp_s)

    def _coarse_guess(self, points, motion):
        """Correlative search of the scan against the local map around the prediction.

        Returns (pose or None, ambiguity or None); ambiguity = (m, unit direction) to a
        runner-up pose that fits about as well (repetitive corridor walls). Without odometry
        the window is centred on "no motion" (the robot may have stopped or turned on the
        spot; centring on constant velocity was measured worse on Intel).
        """
        cfg = self.config
        pred = self.registration.predict((0.0, 0.0, 0.0) if motion is None else motion)
        near = points[np.hypot(points[:, 0], points[:, 1]) <= cfg.coarse_max_range_m]
        if len(near) < 10:
            return None, None
        reach = cfg.coarse_max_range_m + cfg.coarse_window_xy_m + 1.0
        field = LikelihoodField(
            self.registration.local_map_points(), 0.05, 0.08,
            margin_m=cfg.coarse_window_xy_m + 0.5,
            bounds=((pred[0] - reach, pred[1] - reach), (pred[0] + reach, pred[1] + reach)),
            arena=self._coarse_arena)
        win_xy, win_yaw = self._coarse_windows(motion)
        found = match(field, near, pred, win_xy, win_yaw, max_points=120,
                      alternative_m=cfg.coarse_alternative_m)
        if (win_xy, win_yaw) != (cfg.coarse_window_xy_m, cfg.coarse_window_yaw_rad) \
                and (found.score <= 0.2 or _on_border(found.pose, pred, win_xy, win_yaw)):
            self.coarse_widened += 1       # the motion may have been larger: search it all
            win_xy, win_yaw = cfg.coarse_window_xy_m, cfg.coarse_window_yaw_rad
            found = match(field, near, pred, win_xy, win_yaw, max_points=120,
                          alternative_m=cfg.coarse_alternative_m)
        if found.score <= 0.2:
            return None, None
        best, best_score = found.pose, found.score
        alt, alt_score = found.alternative, found.alternative_score
        close = alt is not None and best_score - alt_score < cfg.s2s_gate_gap
        if motion is None and cfg.s2s_keyframes > 0 and self._kf_points \
                and (close or best_score < cfg.s2s_gate_score):
            ranked = self._rank_by_keyframes(near, pred, field, found, win_xy, win_yaw)
            if ranked is not None:
                (best, best_score), (alt, alt_score) = ranked
        if alt is None or best_score - alt_score >= cfg.coarse_ambiguity_gap:
            return best, None
        # The scan fits two places about equally: remember how far apart, so the pose graph
        # and the loop search leave room for the other.
        d = se2.relative(best, alt)
        dist = math.hypot(d[0], d[1])
        return best, (dist, (d[0] / dist, d[1] / dist))

    def _coarse_windows(self, motion):
        """Return the coarse search's (xy, yaw) half-windows for this scan.

        Scans alone, the window is centred on no motion, so it has to hold the whole step
        since the previous scan: coarse_window_motion × the last registered step plus the
        margins, at most coarse_window_xy_m / coarse_window_yaw_rad (MIT CSAIL's scans are
        0.2 m and 0.04 rad apart (median), a 0.55 m / 0.31 rad window instead of 1.3 m /
        0.7 rad: ~10 times fewer poses; Intel's ~1 m apart keep the full windows). With
        odometry (coarse_search 'always') the step is the odometry's.
        """
        cfg = self.config
        if cfg.coarse_window_motion <= 0.0:
            return cfg.coarse_window_xy_m, cfg.coarse_window_yaw_rad
        step = motion if motion is not None else self.registration.last_delta
        k = cfg.coarse_window_motion
        return (min(k * math.hypot(step[0], step[1]) + cfg.coarse_window_margin_xy_m,
                    cfg.coarse_window_xy_m),
                min(k * abs(step[2]) + cfg.coarse_window_margin_yaw_rad,
                    cfg.coarse_window_yaw_rad))

    def _rank_by_keyframes(self, near, pred, field, found, win_xy=None, win_yaw=None):
        """Search the scan against the last keyframes too; rank all candidates by both fits.

        A close call against the local map (a corridor's repeated walls, a first look into
        an unmapped room) is often clear against the previous scans alone, which saw the
        same walls from nearby: their own correlative search adds candidates the local
        map's missed, and every candidate is scored by the share of the scan ICP from it fits
        to those keyframes + s2s_weight_map · its local-map score. The local map's winner is
        overturned only by more than s2s_margin (smaller margins were measured chaotic on
        Intel: one early wrong swap and the run diverges). Returns ((best, score),
        (runner-up at least coarse_alternative_m away or None, score)) on a 0..1 scale,
        or None without keyframe points. win_xy, win_yaw: the search's half-windows (default
        the full coarse windows).
        """
        cfg = self.config
        win_xy = cfg.coarse_window_xy_m if win_xy is None else win_xy
        win_yaw = cfg.coarse_window_yaw_rad if win_yaw is None else win_yaw
        n = len(self._kf_points)
        ref = np.concatenate([se2.transform_points(tuple(self._kf_map_poses[k]),
                                                   self._kf_points[k])
                              for k in range(max(0, n - cfg.s2s_keyframes), n)])
        if len(ref) < 10:
            return None
        self.s2s_searches += 1
        kf_field = LikelihoodField(ref, 0.05, 0.08, margin_m=cfg.coarse_window_xy_m + 0.5)
        kf = match(kf_field, near, pred, win_xy, win_yaw, max_points=120,
                   alternative_m=cfg.coarse_alternative_m)
        cands = [p for p in (found.pose, found.alternative, kf.pose, kf.alternative)
                 if p is not None]
        tree = cKDTree(ref)
        fit = [icp_inliers(tree, ref, near, pose, cfg.s2s_inlier_m)[0] for pose in cands]
        if cfg.s2s_weight_map > 0.0:
            sub = near[np.linspace(0, len(near) - 1, min(len(near), 240)).round().astype(int)]
            fit = [f + cfg.s2s_weight_map * field.score(se2.transform_points(p, sub))
                   for f, p in zip(fit, cands)]
        order = np.argsort(fit)[::-1]
        if fit[order[0]] - fit[0] <= cfg.s2s_margin:
            order = np.concatenate(([0], order[order != 0]))
        best = cands[order[0]]
        if order[0] != 0:
            self.s2s_swaps += 1
        runner, runner_fit = None, 0.0
        for i in order[1:]:
            d = se2.relative(best, cands[i])
            if math.hypot(d[0], d[1]) >= cfg.coarse_alternative_m:
                runner, runner_fit = cands[i], fit[i]
                break
        scale = 1.0 + cfg.s2s_weight_map   # back on a 0..1 scale for the gap
        return (best, fit[order[0]] / scale), (runner, runner_fit / scale)

    def _is_keyframe(self, reg_pose):
        if not self._kf_reg_poses:
            return True
        d = se2.relative(self._kf_reg_poses[-1], reg_pose)
        return (math.hypot(d[0], d[1]) >= self.config.map_update_distance_m
                or abs(d[2]) >= self.config.map_update_angle_rad)

    def _add_keyframe(self, stamp_s, reg_pose, rays, without_prior):
        cfg = self.config
        map_pose = se2.compose(self.correction, reg_pose)
        j = self.graph.add_node(map_pose)
        if j > 0:
            z = se2.relative(self._kf_reg_poses[-1], reg_pose)
            dist, turn = math.hypot(z[0], z[1]), abs(z[2])
            s_xy = cfg.seq_sigma_xy_m + cfg.seq_sigma_xy_per_m * dist
            s_th = cfg.seq_sigma_yaw_rad + cfg.seq_sigma_yaw_per_rad * turn
            # Without odometry, a corridor leaves the motion along it to guesswork: make
            # the edge loose that way, so loop closures, not the guess, decide it.
            blind, v = self._pending_blind
            s_weak = s_xy + blind * cfg.seq_weak_sigma_m
            v = np.asarray(v, dtype=float)
            cov_xy = s_xy ** 2 * np.eye(2) + (s_weak ** 2 - s_xy ** 2) * np.outer(v, v)
            # An ambiguous match (two places fit about as well) may have picked the wrong
            # one: loose by the gap between them, so a loop closure can move it there.
            for dist_m, u in self._pending_ambiguity:
                cov_xy += dist_m ** 2 * np.outer(u, u)
            info = np.zeros((3, 3))
            info[:2, :2] = np.linalg.inv(cov_xy)
            info[2, 2] = 1.0 / s_th ** 2
            self.graph.add_edge(j - 1, j, z, info)
        self._kf_reg_poses.append(reg_pose)
        self._kf_map_poses = np.vstack((self._kf_map_poses, np.asarray(reg_pose)[None]))
        self._kf_points.append(rays.hit_points.astype(np.float32))
        self._kf_rays.append((rays.origin_xy, rays.end_xy.astype(np.float32), rays.hit.copy()))
        self._kf_stamps.append(stamp_s)
        self._kf_travel.append(self._travel_m)
        if cfg.health.enabled and not self.health.last_verdict.bad:
            # (a bad scan made a keyframe, health.bad_keyframes, is no reference to judge by)
            self._kf_views.append((j, KeyframeView(rays.origin_xy, rays.end_xy, rays.hit)))
        if not cfg.loop.enabled or j % cfg.loop.attempt_every:
            return 0
        found = detect(self.graph.poses, self._kf_points, self._kf_travel, j, cfg.loop,
                       self._travel_m - self._travel_at_closure, self._loop_cache,
                       self._ambiguity_since_closure_m, ambiguity=not without_prior)
        for lc in found:
            self.graph.add_edge(lc.i, lc.j, lc.z, lc.information(cfg.loop), loop=True)
        if found:
            self.graph.optimize(iterations=10)
            removed = self.graph.prune_loops(max_chi2=50.0)
            self.loop_closures += len(found) - len(removed)
            if len(found) > len(removed):
                self._travel_at_closure = self._travel_m
                self._ambiguity_since_closure_m = 0.0
            last = tuple(self.graph.poses[-1])
            self.correction = se2.compose(last, se2.inverse(reg_pose))
            if len(found) > len(removed) and cfg.local_map_keyframes > 0 \
                    and without_prior:
                self._rebuild_local_map()
        return len(found)

    def _rebuild_local_map(self):
        """Rebuild the registration's local map from nearby keyframes at their graph poses.

        Without this the local map keeps the drifted points of earlier passes; matching a
        revisit against them is what spoils registrations after a loop. Only for scans
        without an odometry prior: with odometry (MIT CSAIL) the rebuilt, smaller map was
        measured worse (revisit median 0.16 → 0.78 m), and the odometry keeps the old map
        usable.
        """
        cfg = self.config
        poses = self.graph.poses
        d = np.hypot(*(poses[:, :2] - poses[-1, :2]).T)
        near = np.nonzero(d <= cfg.local_map_radius_m)[0][::-1][:cfg.local_map_keyframes]
        # Registration-frame poses the graph now gives these keyframes.
        cx, cy, cth = se2.inverse(self.correction)
        c, s = math.cos(cth), math.sin(cth)
        p = poses[near]
        reg = np.column_stack((cx + c * p[:, 0] - s * p[:, 1], cy + s * p[:, 0] + c * p[:, 1],
                               se2.wrap_angle(p[:, 2] + cth)))
        moved = reg - self._kf_map_poses[near]
        if (np.hypot(moved[:, 0], moved[:, 1]).max() <= cfg.local_map_shift_m
                and np.abs(se2.wrap_angle(moved[:, 2])).max() <= 0.01):
            return                          # the local map still agrees with the graph
        self._kf_map_poses[near] = reg
        self.local_map_rebuilds += 1
        clouds = [se2.transform_points(tuple(r), self._kf_points[k]) for r, k in zip(reg, near)]
        self.registration.rebuild_map(np.concatenate(clouds))

    def _grid_current(self):
        """Return True when no keyframe moved more than rebuild_shift_m since integration."""
        n = len(self._kf_integrated)
        if n == 0:
            return True
        moved = self.graph.poses[:n] - self._kf_integrated
        shift = np.hypot(moved[:, 0], moved[:, 1]).max()
        turn = np.abs(se2.wrap_angle(moved[:, 2])).max()
        return shift <= self.config.rebuild_shift_m and turn <= 0.01

    def _integrate_pending(self):
        """Put every keyframe not yet in the grid into it, at its current graph pose."""
        for k in range(len(self._kf_integrated), len(self._kf_rays)):
            pose = tuple(self.graph.poses[k])
            origin_xy, end_xy, hit = self._kf_rays[k]
            laser = se2.transform_points(pose, np.asarray([origin_xy]))[0]
            self._grid.integrate(laser, se2.transform_points(pose, end_xy), hit)
            self._kf_integrated = np.vstack((self._kf_integrated, np.asarray(pose)[None]))

    def _covariance(self, pose, result):
        """Return a 3 × 3 map-frame covariance, loose along a weak direction the prior carried."""
        s, s_weak = 0.03, 0.03 + 0.5 * result.prior_weight
        v = np.asarray(result.weak_direction, dtype=float)
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        v = np.array([c * v[0] - sn * v[1], sn * v[0] + c * v[1]])
        cov = np.zeros((3, 3))
        cov[:2, :2] = s * s * np.eye(2) + (s_weak ** 2 - s * s) * np.outer(v, v)
        cov[2, 2] = 0.02 ** 2
        return cov

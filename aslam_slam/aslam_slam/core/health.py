"""Is this scan's registration trustworthy? Per-scan checks and the localisation state.

Checks (each scan, after registration, before anything goes into the maps):

- **consistency** (free-space test against the last keyframe): the scan's hit points, put in
  the last keyframe's laser frame, are compared with the range that keyframe measured at
  that bearing. A point well short of it lies where the keyframe saw through: a
  contradiction; a point at about that range supports the pose; a point beyond it, or at a
  bearing the keyframe has no beam for, says nothing (new space, occlusion). The share of
  contradictions among the points that say something is the inconsistency; a new room or a
  turn does not count against the scan, a wrong pose or a garbage scan does.
- **ambiguous**: the coarse correlative search found a runner-up about as good
  (``coarse_ambiguity_gap``) some distance away.
- **degenerate**: without odometry, the scan does not constrain one direction (a corridor).
- **odometry**: the registered step disagrees with the odometry step by more than the drift
  a slipping base has (a jump when far beyond it).
- **jump**: without odometry, a registered step longer than a scan can plausibly move.
- **featureless**: too few returns to register (Slam rejects the scan).

States: OK; DEGRADED (a doubtful scan: ambiguous, degenerate, odometry, or one bad scan);
LOST after ``lost_after`` bad scans in a row (inconsistent, jump, featureless). While lost
the pipeline tracks with odometry, keeps the maps unchanged and tries to re-localise; after
``recover_after`` scans in a row that the keyframes back (enough evidence, not bad) it is OK
(or DEGRADED, if the last one was doubtful) again.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from aslam_common import se2
from aslam_common.params import check_fields, param, require

OK, DEGRADED, LOST = 'OK', 'DEGRADED', 'LOST'
STATES = (OK, DEGRADED, LOST)
BAD_REASONS = ('inconsistent', 'jump', 'featureless')
MAX_TEST_POINTS = 180    # scan points per free-space test (thinned evenly beyond)


@dataclass(frozen=True)
class HealthConfig:
    """Thresholds of the per-scan trust checks (not tuned to one log: see the README)."""

    enabled: bool = param(True, 'judge every registration: OK / DEGRADED / LOST on '
                          '/slam/status, /diagnostics and the covariance')
    act_when_lost: bool = param(
        False, 'while LOST also keep scans out of the map and the keyframes, track with '
        'odometry and search wide to re-localise (measured worse on real logs: Intel scans '
        'alone 0.137 -> 2.17 m, MIT CSAIL revisit 0.161 -> 0.345 m; see slam-real-logs.md)')
    support_m: float = param(0.15, 'a scan point this close to the range the last keyframe '
                             'measured at its bearing supports the pose (plus support_frac '
                             'of the range)', unit='m', gt=0.0)
    support_frac: float = 0.03
    max_range_m: float = param(10.0, 'only scan points this close take part in the free-space '
                               'test (far ones hinge on tiny angle errors)', unit='m', gt=0.0)
    min_evidence: int = param(20, 'points that must say something (support or contradict) '
                              'before a scan is judged on consistency', low=1)
    inconsistent_share: float = param(0.5, 'share of contradicting points that makes a scan '
                                      'bad (inconsistent)', low=0.0, high=1.0)
    doubtful_share: float = param(0.25, 'share that makes it doubtful (DEGRADED)', low=0.0,
                                  high=1.0)
    odom_tol_m: float = param(0.15, 'registered vs odometry step: allowed disagreement, plus '
                              'odom_tol_per_m per metre of the step', unit='m', gt=0.0)
    odom_tol_per_m: float = 0.1
    odom_tol_rad: float = 0.1
    odom_jump_factor: float = 4.0      # disagreement this many tolerances: a jump (bad)
    max_step_m: float = param(2.5, 'without odometry, a registered step longer than this is a '
                              'jump', unit='m', gt=0.0)
    lost_after: int = param(4, 'bad scans in a row before LOST (/slam/status)', low=1)
    recover_after: int = param(2, 'good scans in a row (re-localised) before OK again', low=1)
    bad_keyframes: bool = True          # a bad scan before LOST may become a keyframe (False
                                        # changed MIT CSAIL's revisit 0.16 -> 0.60 m)
    relocalise_window_xy_m: float = param(3.0, 'while lost: half-width of the correlative '
                                          're-localisation search around the odometry '
                                          'estimate', unit='m', gt=0.0)
    relocalise_window_yaw_rad: float = 1.2
    odom_sigma_per_m: float = 0.1       # while not trusted: position noise per metre tracked
    odom_sigma_rad_per_rad: float = 0.1
    untracked_sigma_m: float = 0.2      # ... per scan without odometry to track with
    inflation: float = 4.0              # covariance × (1 + inflation · inconsistency) ...

    def validate(self):
        """Raise ParameterError naming the first setting out of range."""
        check_fields(self)
        require(self.doubtful_share <= self.inconsistent_share, 'doubtful_share',
                f'must be <= inconsistent_share {self.inconsistent_share}')


@dataclass
class Verdict:
    """One scan's trust checks."""

    reasons: list = field(default_factory=list)   # e.g. ['ambiguous', 'odometry']
    inconsistency: float = 0.0        # share of contradicting points (0 when unknown)
    evidence: int = 0                 # points that supported or contradicted

    @property
    def bad(self):
        return any(r in BAD_REASONS for r in self.reasons)

    @property
    def good(self):
        return not self.reasons


class KeyframeView:
    """What one keyframe saw: measured range by bearing around its laser origin."""

    BINS = 720
    WIDTHS = np.array((1, 2, 4, 8, 16, 32))   # half-widths (bins) of the free-range minima

    def __init__(self, origin_xy, end_xy, hit):
        o = np.asarray(origin_xy, dtype=float)
        d = np.asarray(end_xy, dtype=float) - o
        r = np.hypot(d[:, 0], d[:, 1])
        b = self._bins(np.arctan2(d[:, 1], d[:, 0]))
        # A bin's free range: the shortest beam in it; a point contradicts only if every beam
        # within support_m sideways of it went further (a wall seen at a grazing angle from
        # the keyframe lies beside beams that went on down the corridor: no contradiction).
        free = np.full(self.BINS, np.inf)
        np.minimum.at(free, b, r)
        m = np.minimum(free, np.minimum(np.roll(free, 1), np.roll(free, -1)))
        rows = [m]
        for w in self.WIDTHS[1:]:            # doubling: half-width w from w / 2
            h = w // 2
            m = np.minimum(m, np.minimum(np.roll(m, h), np.roll(m, -h)))
            rows.append(m)
        rows.append(np.zeros(self.BINS))      # right at the laser: says nothing
        self.free = np.vstack(rows)
        self.free[~np.isfinite(self.free)] = 0.0   # no beam there: says nothing
        self.origin = o
        surf = np.full(self.BINS, np.nan)
        hr, hb = r[hit], b[hit]
        order = np.argsort(hr)
        surf[hb[order]] = hr[order]                # the longest hit per bin
        self.surf = (surf, np.roll(surf, 1), np.roll(surf, -1))

    def _bins(self, angle):
        return ((np.asarray(angle) + math.pi) / (2 * math.pi) * self.BINS).astype(
            np.int64) % self.BINS

    def test(self, points_kf, support_m, support_frac):
        """Return (supporting, contradicting) counts of points in the keyframe's base frame."""
        d = np.asarray(points_kf, dtype=float) - self.origin
        r = np.hypot(d[:, 0], d[:, 1])
        b = self._bins(np.arctan2(d[:, 1], d[:, 0]))
        tol = support_m + support_frac * r
        support = np.zeros(len(r), bool)
        for ranges in self.surf:
            support |= np.abs(ranges[b] - r) <= tol
        # sideways reach of support_m at the point's range, in bins
        reach = np.arctan2(support_m, np.maximum(r, 1e-3)) * self.BINS / (2 * math.pi)
        free = self.free[np.searchsorted(self.WIDTHS, reach), b]
        contra = ~support & (r < free - tol)
        return int(support.sum()), int(contra.sum())


class Health:
    """The localisation state over the scans: OK / DEGRADED / LOST, reason, counts."""

    def __init__(self, config=HealthConfig()):
        config.validate()
        self.config = config
        self.state = OK
        self.reason = ''
        self.since_scans = 0          # scans in the current state
        self.bad_run = 0
        self.good_run = 0
        self.lost_scans = 0           # totals over the run
        self.degraded_scans = 0
        self.lost_events = 0
        self.counts = {}              # reason → scans it was raised on
        self.last_verdict = Verdict()
        self.untrusted_cov = np.zeros((3, 3))   # grown by odometry while not trusted
        self.last_good_pose = None    # map pose of the last trusted scan

    @property
    def trusted(self):
        return self.state != LOST

    def check(self, points_base, views, *, ambiguity=None, degenerate=False,
              step=None, odom_step=None):
        """Judge one registered scan; return a Verdict (does not change the state).

        points_base: hit points (base frame); views: (scan pose relative to a keyframe's,
        that keyframe's KeyframeView) for the last keyframes, judged by the one that
        agrees best (an occlusion or a person in one view does not condemn a scan); step: the
        registered step since the previous scan; odom_step: odometry's (None: none). A scan
        the last keyframe confirms is not called a jump for disagreeing with odometry (the
        odometry slipped: 'odometry'). While lost, steps are not compared (the previous
        pose was only tracked), and a scan needs the keyframe's confirmation to count good.
        """
        cfg = self.config
        v = Verdict()
        lost = self.state == LOST
        best = None
        pts = np.asarray(points_base, dtype=float)
        pts = pts[np.hypot(pts[:, 0], pts[:, 1]) <= cfg.max_range_m]
        pts = pts[::max(1, len(pts) // MAX_TEST_POINTS)]     # evenly thinned, for speed
        for rel, view in views:
            sup, con = view.test(se2.transform_points(rel, pts), cfg.support_m,
                                 cfg.support_frac)
            if sup + con >= cfg.min_evidence and (best is None or con / (sup + con) < best[0]):
                best = (con / (sup + con), sup + con)
        if best is not None:
            v.inconsistency, v.evidence = best
            if v.inconsistency >= cfg.inconsistent_share:
                v.reasons.append('inconsistent')
            elif v.inconsistency >= cfg.doubtful_share:
                v.reasons.append('doubtful fit')
        confirmed = v.evidence >= cfg.min_evidence and v.inconsistency < cfg.doubtful_share
        if lost:
            if v.evidence < cfg.min_evidence:
                v.reasons.append('unconfirmed')
            step = odom_step = None
        if ambiguity is not None:
            v.reasons.append('ambiguous')
        if degenerate:
            v.reasons.append('degenerate')
        if step is not None and odom_step is not None:
            d = se2.relative(odom_step, step)
            length = math.hypot(odom_step[0], odom_step[1])
            tol = cfg.odom_tol_m + cfg.odom_tol_per_m * length
            tol_yaw = cfg.odom_tol_rad + 0.1 * abs(odom_step[2])
            off = max(math.hypot(d[0], d[1]) / tol, abs(d[2]) / tol_yaw)
            if off >= cfg.odom_jump_factor and not confirmed:
                v.reasons.append('jump')
            elif off >= 1.0:
                v.reasons.append('odometry')
        elif step is not None and math.hypot(step[0], step[1]) > cfg.max_step_m \
                and not confirmed:
            v.reasons.append('jump')
        return v

    def featureless(self):
        """Record a scan with too few returns to register."""
        v = Verdict(reasons=['featureless'])
        self.update(v)
        return v

    def update(self, verdict, pose=None, odom_step=None):
        """Advance the state with one scan's verdict; return the state."""
        cfg = self.config
        self.last_verdict = verdict
        for r in verdict.reasons:
            self.counts[r] = self.counts.get(r, 0) + 1
        before = self.state
        if verdict.bad:
            self.bad_run += 1
            self.good_run = 0
        elif verdict.good:
            self.good_run += 1
            self.bad_run = 0
        else:
            # doubtful but not bad: while lost, a match the keyframes back counts to recover
            self.bad_run = 0
            confirmed = 'unconfirmed' not in verdict.reasons
            self.good_run = self.good_run + 1 if confirmed and self.state == LOST else 0
        if self.state == LOST:
            if self.good_run >= cfg.recover_after:
                self.state = OK if verdict.good else DEGRADED
        elif self.bad_run >= cfg.lost_after:
            self.state = LOST
            self.lost_events += 1
        else:
            self.state = OK if verdict.good else DEGRADED
        if self.state != LOST and not verdict.reasons:
            self.reason = ''
        elif verdict.reasons:
            self.reason = ', '.join(verdict.reasons)
        self.since_scans = self.since_scans + 1 if self.state == before else 1
        self.lost_scans += self.state == LOST
        self.degraded_scans += self.state == DEGRADED
        if self.state == OK:
            self.untrusted_cov = np.zeros((3, 3))
            if pose is not None:
                self.last_good_pose = tuple(pose)
        else:
            self._grow(pose, odom_step)
        return self.state

    def _grow(self, pose, odom_step):
        """Accumulate odometry noise while the scans are not trusted."""
        cfg = self.config
        if odom_step is None:
            s_xy, s_th = cfg.untracked_sigma_m, cfg.untracked_sigma_m
        else:
            s_xy = 0.01 + cfg.odom_sigma_per_m * math.hypot(odom_step[0], odom_step[1])
            s_th = 0.005 + cfg.odom_sigma_rad_per_rad * abs(odom_step[2]) \
                + 0.02 * math.hypot(odom_step[0], odom_step[1])
        if self.state == DEGRADED and odom_step is not None:
            s_xy, s_th = 0.5 * s_xy, 0.5 * s_th
        self.untrusted_cov[:2, :2] += s_xy ** 2 * np.eye(2)
        self.untrusted_cov[2, 2] += s_th ** 2

    def inflate(self, cov, pose, ambiguity=None):
        """Return the pose covariance grown by this scan's doubts and the untrusted drift."""
        out = np.array(cov, dtype=float) * (1.0 + self.config.inflation
                                            * self.last_verdict.inconsistency)
        if ambiguity is not None:
            dist, u = ambiguity
            c, s = math.cos(pose[2]), math.sin(pose[2])
            w = np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])
            out[:2, :2] += (0.5 * dist) ** 2 * np.outer(w, w)
        return out + self.untrusted_cov

    def summary(self):
        """Return a dict for reports and status messages."""
        return {'state': self.state, 'reason': self.reason, 'since_scans': self.since_scans,
                'lost': self.lost_scans > 0, 'lost_scans': self.lost_scans,
                'degraded_scans': self.degraded_scans, 'lost_events': self.lost_events,
                'inconsistency': round(self.last_verdict.inconsistency, 3),
                'reasons': dict(self.counts)}

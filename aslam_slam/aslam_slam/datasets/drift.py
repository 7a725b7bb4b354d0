"""Drift model: realistic odometry made from a log's reference poses (issue 21).

Per scan step, in the body frame of the step's start, with d the step length:
forward × (1 + N(0, 0.02)), lateral × (1 + N(0, 0.02)) + N(0, 0.01)·d,
yaw + N(0, 0.5°) + 0.1°/m · d; the drifted steps are chained again from the first pose.
On Intel the odometry alone is then metres off, as on a slipping mecanum base. Benches and
tests use seeds 1–3.
"""

import dataclasses
import math

import numpy as np

from aslam_common import se2
from aslam_slam.datasets.recording import OdometrySample

SEEDS = (1, 2, 3)


@dataclasses.dataclass(frozen=True)
class DriftModel:
    """Parameters of the drift model (the defaults are the issue's)."""

    forward_scale_sigma: float = 0.02       # forward × (1 + N(0, σ))
    lateral_scale_sigma: float = 0.02       # lateral × (1 + N(0, σ)) ...
    lateral_slip_sigma: float = 0.01        # ... + N(0, σ)·d (metres per metre)
    yaw_sigma_rad: float = math.radians(0.5)             # yaw + N(0, σ) per step ...
    yaw_bias_rad_per_m: float = math.radians(0.1)        # ... + bias · d

    def apply(self, poses, seed):
        """Return the drifted copy (N, 3) of an (N, 3) x, y, yaw pose sequence."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        if len(poses) == 0:
            return poses.copy()
        rng = np.random.default_rng(seed)
        n = len(poses) - 1
        # all draws up front, in a fixed order: the same seed gives the same odometry
        fwd = rng.normal(0.0, 1.0, n) * self.forward_scale_sigma
        lat = rng.normal(0.0, 1.0, n) * self.lateral_scale_sigma
        slip = rng.normal(0.0, 1.0, n) * self.lateral_slip_sigma
        yaw = rng.normal(0.0, 1.0, n) * self.yaw_sigma_rad
        out = np.empty_like(poses)
        out[0] = poses[0]
        current = tuple(poses[0])
        for k in range(n):
            dx, dy, dth = se2.relative(tuple(poses[k]), tuple(poses[k + 1]))
            d = math.hypot(dx, dy)
            step = (dx * (1.0 + fwd[k]),
                    dy * (1.0 + lat[k]) + slip[k] * d,
                    dth + yaw[k] + self.yaw_bias_rad_per_m * d)
            current = se2.compose(current, step)
            out[k + 1] = current
        return out


NONE = DriftModel(0.0, 0.0, 0.0, 0.0, 0.0)   # no drift: the reference itself


def drift(poses, seed, model=DriftModel()):
    """Return model.apply(poses, seed): the issue's drift model by default."""
    return model.apply(poses, seed)


def drifted_recording(recording, seed, model=DriftModel()):
    """Return a copy of recording whose odometry is its reference poses, drifted.

    One odometry sample per reference pose (the scans' own stamps on CARMEN logs); raises
    ValueError when the recording has no reference poses.
    """
    ref = recording.reference
    if ref is None or len(ref) < 2:
        raise ValueError(f'{recording.name}: no reference poses to drift')
    poses = model.apply(ref[:, 1:], seed)
    odometry = [OdometrySample(float(t), tuple(map(float, p))) for t, p in zip(ref[:, 0], poses)]
    return dataclasses.replace(recording, odometry=odometry,
                               notes={**recording.notes, 'drift_seed': seed})

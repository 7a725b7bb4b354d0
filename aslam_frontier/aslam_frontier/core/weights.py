"""The paper's weight of a candidate: w = C_k / sqrt(d), and the area of interest."""

import numpy as np

MIN_DISTANCE_M = 1e-3  # a candidate under the robot would divide by zero


def in_aoi(xy, aoi):
    """Return True where points (N, 2) lie in aoi = (x_min, x_max, y_min, y_max) (inclusive).

    aoi None means the whole map.
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    if aoi is None:
        return np.ones(len(xy), bool)
    x_min, x_max, y_min, y_max = aoi
    return ((xy[:, 0] >= x_min) & (xy[:, 0] <= x_max)
            & (xy[:, 1] >= y_min) & (xy[:, 1] <= y_max))


def cluster_weights(xy, labels, robot_xy, aoi=None):
    """Return w (N,) = C_k / sqrt(d) per candidate; 0 outside the area of interest.

    C_k: size of the candidate's cluster; d: Euclidean distance [m] candidate-robot.
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    labels = np.asarray(labels)
    if not len(xy):
        return np.zeros(0)
    sizes = np.bincount(labels)[labels].astype(float)
    d = np.hypot(xy[:, 0] - robot_xy[0], xy[:, 1] - robot_xy[1])
    w = sizes / np.sqrt(np.maximum(d, MIN_DISTANCE_M))
    w[~in_aoi(xy, aoi)] = 0.0
    return w

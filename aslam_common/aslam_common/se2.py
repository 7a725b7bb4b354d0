"""Planar rigid motions as (x, y, yaw) triples: compose, invert, relate, wrap angles."""

import math

import numpy as np


def wrap_angle(angle_rad):
    """Wrap an angle (scalar or array) into [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


def compose(a, b):
    """Return a ⊕ b: pose b expressed in the frame of a, mapped into a's parent frame."""
    ax, ay, ath = a
    bx, by, bth = b
    c, s = math.cos(ath), math.sin(ath)
    return (ax + c * bx - s * by, ay + s * bx + c * by, float(wrap_angle(ath + bth)))


def inverse(a):
    """Return the inverse pose, so that a composed with it is the identity."""
    ax, ay, ath = a
    c, s = math.cos(ath), math.sin(ath)
    return (-c * ax - s * ay, s * ax - c * ay, float(wrap_angle(-ath)))


def relative(a, b):
    """Return a⁻¹ ⊕ b: the pose of b seen from a."""
    return compose(inverse(a), b)


def transform_points(pose, points_xy):
    """Map (N, 2) points from the frame of pose into its parent frame."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    pts = np.asarray(points_xy, dtype=float)
    out = np.empty_like(pts)
    out[:, 0] = c * pts[:, 0] - s * pts[:, 1] + x
    out[:, 1] = s * pts[:, 0] + c * pts[:, 1] + y
    return out


def to_matrix3(pose):
    """Return the 3 × 3 homogeneous matrix of a planar pose."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def to_matrix4(pose):
    """Return the 4 × 4 homogeneous matrix of a planar pose (z = 0), as KISS-ICP uses."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    m = np.eye(4)
    m[0, 0], m[0, 1], m[1, 0], m[1, 1] = c, -s, s, c
    m[0, 3], m[1, 3] = x, y
    return m


def from_matrix4(matrix):
    """Project a 4 × 4 rigid transform onto the plane: (x, y, yaw); z, roll, pitch dropped."""
    m = np.asarray(matrix)
    return (float(m[0, 3]), float(m[1, 3]), math.atan2(m[1, 0], m[0, 0]))


def yaw_to_quaternion(yaw_rad):
    """Return the yaw-only quaternion (x, y, z, w) of REP 103."""
    return (0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0))


def quaternion_to_yaw(x, y, z, w):
    """Return the yaw of a quaternion (rotation about z; other axes ignored)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

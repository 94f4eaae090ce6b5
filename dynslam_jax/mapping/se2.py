"""SE(2) poses as (x_m, y_m, theta_rad) arrays; every function broadcasts over leading axes."""

from __future__ import annotations

import numpy as np

__all__ = ["wrap_angle", "compose", "inverse", "between", "transform_points", "to_matrix", "from_matrix"]


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi), radians."""
    return (np.asarray(theta) + np.pi) % (2 * np.pi) - np.pi


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a ∘ b: pose b (given in a's frame) expressed in the frame a lives in. (..., 3) each."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack(
        [a[..., 0] + c * b[..., 0] - s * b[..., 1],
         a[..., 1] + s * b[..., 0] + c * b[..., 1],
         wrap_angle(a[..., 2] + b[..., 2])],
        axis=-1,
    )


def inverse(a: np.ndarray) -> np.ndarray:
    """a⁻¹, (..., 3)."""
    a = np.asarray(a, np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack(
        [-c * a[..., 0] - s * a[..., 1], s * a[..., 0] - c * a[..., 1], wrap_angle(-a[..., 2])], axis=-1
    )


def between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a⁻¹ ∘ b: pose b seen from pose a (the odometry increment from a to b), (..., 3)."""
    return compose(inverse(a), b)


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (N, 2) in the frame of ``pose`` (3,) -> the frame ``pose`` is given in, (N, 2)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    R = np.array([[c, -s], [s, c]])
    return points @ R.T + pose[:2]


def to_matrix(pose: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) homogeneous matrices."""
    pose = np.asarray(pose, np.float64)
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    out = np.zeros(pose.shape[:-1] + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = c, -s, pose[..., 0]
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = s, c, pose[..., 1]
    out[..., 2, 2] = 1.0
    return out


def from_matrix(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) homogeneous matrices -> (..., 3) poses."""
    m = np.asarray(m, np.float64)
    return np.stack([m[..., 0, 2], m[..., 1, 2], np.arctan2(m[..., 1, 0], m[..., 0, 0])], axis=-1)

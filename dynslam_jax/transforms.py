"""Rigid transforms in numpy: quaternions, SE(3), and the planar part of an SE(3) transform
(SE(2) itself is :mod:`dynslam_jax.se2`).

Transforms in SE(3) are (..., 4, 4) homogeneous matrices. Quaternions are (..., 4) in ROS
order (x, y, z, w). Everything is float64 and pure.
"""

from __future__ import annotations

import numpy as np

from .se2 import time_brackets

__all__ = [
    "quat_to_matrix",
    "matrix_to_quat",
    "yaw_to_quat",
    "se3_from",
    "se3_to_se2",
    "se3_interpolate",
]

def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation of quaternions (..., 4) (x, y, z, w); normalised first."""
    q = np.asarray(q, np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = (q[..., i] for i in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """(4,) quaternion (x, y, z, w), w >= 0, of one rotation matrix (3, 3)."""
    R = np.asarray(R, np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
        q[3] = (R[k, j] - R[j, k]) / s
    q = np.array(q)
    return q if q[3] >= 0 else -q


def yaw_to_quat(yaw: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w) of rotations by ``yaw`` (...) about z."""
    yaw = np.asarray(yaw, np.float64)
    z = np.zeros_like(yaw)
    return np.stack([z, z, np.sin(yaw / 2), np.cos(yaw / 2)], axis=-1)


def se3_from(translation: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """(..., 4, 4) transforms from translations (..., 3) and quaternions (..., 4)."""
    translation = np.asarray(translation, np.float64)
    T = np.zeros(translation.shape[:-1] + (4, 4))
    T[..., :3, :3] = quat_to_matrix(quat)
    T[..., :3, 3] = translation
    T[..., 3, 3] = 1.0
    return T


def se3_to_se2(T: np.ndarray) -> np.ndarray:
    """(..., 3) planar part (x, y, yaw) of transforms (..., 4, 4); yaw from the rotated x axis."""
    return np.stack([T[..., 0, 3], T[..., 1, 3], np.arctan2(T[..., 1, 0], T[..., 0, 0])], axis=-1)


def _slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    q0 = q0 / np.linalg.norm(q0, axis=-1, keepdims=True)
    q1 = q1 / np.linalg.norm(q1, axis=-1, keepdims=True)
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)  # the short way round
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    near = theta < 1e-6
    st = np.where(near, 1.0, np.sin(theta))
    w0 = np.where(near, 1.0 - s, np.sin((1.0 - s) * theta) / st)
    w1 = np.where(near, s, np.sin(s * theta) / st)
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def se3_interpolate(times: np.ndarray, translations: np.ndarray, quats: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Transforms (Q, 4, 4) at ``query``: translation interpolated linearly, rotation by slerp
    (what tf2 does between two stamped transforms).

    Args:
      times: (K,) strictly increasing; translations (K, 3); quats (K, 4) (x, y, z, w).
    """
    times = np.asarray(times, np.float64)
    query = np.asarray(query, np.float64)
    if len(times) == 1:
        return np.repeat(se3_from(translations[:1], quats[:1]), len(query), axis=0)
    i, frac = time_brackets(times, query)
    t = translations[i] + frac[:, None] * (translations[i + 1] - translations[i])
    return se3_from(t, _slerp(quats[i], quats[i + 1], frac))

"""Rigid transforms in numpy: quaternions, SE(2) and SE(3), and interpolation in time.

Poses in SE(2) are (..., 3) arrays (x_m, y_m, theta_rad); in SE(3) (..., 4, 4) homogeneous
matrices. Quaternions are (..., 4) in ROS order (x, y, z, w). Everything is float64 and pure.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "quat_to_matrix",
    "matrix_to_quat",
    "yaw_to_quat",
    "se3_from",
    "se3_to_se2",
    "se2_compose",
    "se2_inverse",
    "se2_exp",
    "se2_log",
    "se2_interpolate",
    "se3_interpolate",
    "wrap_angle",
]

_SMALL = 1e-9  # below this rotation (rad), the series expansions are used


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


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


def se2_compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a * b for SE(2) poses (..., 3) (b expressed in a's frame)."""
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack(
        [
            a[..., 0] + c * b[..., 0] - s * b[..., 1],
            a[..., 1] + s * b[..., 0] + c * b[..., 1],
            wrap_angle(a[..., 2] + b[..., 2]),
        ],
        axis=-1,
    )


def se2_inverse(a: np.ndarray) -> np.ndarray:
    """Inverse of SE(2) poses (..., 3)."""
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack(
        [-c * a[..., 0] - s * a[..., 1], s * a[..., 0] - c * a[..., 1], wrap_angle(-a[..., 2])], axis=-1
    )


def _v_coeffs(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A = sin(w)/w and B = (1 - cos(w))/w, with their series near w = 0."""
    small = np.abs(w) < _SMALL
    ws = np.where(small, 1.0, w)
    A = np.where(small, 1.0 - w * w / 6.0, np.sin(ws) / ws)
    B = np.where(small, w / 2.0, (1.0 - np.cos(ws)) / ws)
    return A, B


def se2_exp(xi: np.ndarray) -> np.ndarray:
    """SE(2) poses (..., 3) of twists xi (..., 3) = (v_x, v_y, omega) (constant velocity, unit time)."""
    vx, vy, w = xi[..., 0], xi[..., 1], xi[..., 2]
    A, B = _v_coeffs(w)
    return np.stack([A * vx - B * vy, B * vx + A * vy, wrap_angle(w)], axis=-1)


def se2_log(a: np.ndarray) -> np.ndarray:
    """Twists (..., 3) with ``se2_exp(se2_log(a)) == a``; the rotation part in [-pi, pi)."""
    w = wrap_angle(a[..., 2])
    A, B = _v_coeffs(w)
    det = A * A + B * B  # V = [[A, -B], [B, A]] -> V^-1 = [[A, B], [-B, A]] / det
    x, y = a[..., 0], a[..., 1]
    return np.stack([(A * x + B * y) / det, (-B * x + A * y) / det, w], axis=-1)


def _brackets(times: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment index i (times[i] <= q <= times[i+1]) and fraction in [0, 1] for each query."""
    i = np.clip(np.searchsorted(times, query, side="right") - 1, 0, len(times) - 2)
    span = times[i + 1] - times[i]
    frac = np.clip((query - times[i]) / span, 0.0, 1.0)
    return i, frac


def se2_interpolate(times: np.ndarray, poses: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Poses (Q, 3) at ``query`` (Q,) by constant-twist (geodesic) interpolation in SE(2).

    Args:
      times: (K,) strictly increasing sample times, K >= 1; queries must lie in their span.
      poses: (K, 3) SE(2) samples.
    Between samples a and b the pose is a * exp(s log(a^-1 b)), s the time fraction: a robot
    turning at a constant rate is interpolated along its arc, not the chord.
    """
    times = np.asarray(times, np.float64)
    query = np.asarray(query, np.float64)
    if len(times) == 1:
        return np.repeat(poses[:1], len(query), axis=0)
    i, frac = _brackets(times, query)
    a, b = poses[i], poses[i + 1]
    xi = se2_log(se2_compose(se2_inverse(a), b))
    return se2_compose(a, se2_exp(frac[:, None] * xi))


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
    i, frac = _brackets(times, query)
    t = translations[i] + frac[:, None] * (translations[i + 1] - translations[i])
    return se3_from(t, _slerp(quats[i], quats[i + 1], frac))

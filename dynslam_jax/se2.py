"""SE(2) poses as (x_m, y_m, theta_rad) float64 arrays, the one module for them: composition,
inverse, relative poses, exponential and logarithm, interpolation in time, points and matrices.
Every function broadcasts over leading axes and is pure numpy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["wrap_angle", "compose", "inverse", "between", "exp", "log", "interpolate", "time_brackets",
           "transform_points", "to_matrix", "from_matrix"]

_SMALL = 1e-9  # below this rotation (rad), the series expansions are used


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi), radians."""
    return (np.asarray(theta) + np.pi) % (2 * np.pi) - np.pi


def compose(a: np.ndarray, b: np.ndarray, *, wrap: bool = True) -> np.ndarray:
    """a ∘ b: pose b (given in a's frame) expressed in the frame a lives in. (..., 3) each.
    ``wrap``: the heading wrapped to [-pi, pi) (False: a + b, so that a chain of increments
    keeps an unwrapped heading)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack(
        [a[..., 0] + c * b[..., 0] - s * b[..., 1],
         a[..., 1] + s * b[..., 0] + c * b[..., 1],
         wrap_angle(a[..., 2] + b[..., 2]) if wrap else a[..., 2] + b[..., 2]],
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


def _v_coeffs(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A = sin(w)/w and B = (1 - cos(w))/w, with their series near w = 0."""
    small = np.abs(w) < _SMALL
    ws = np.where(small, 1.0, w)
    A = np.where(small, 1.0 - w * w / 6.0, np.sin(ws) / ws)
    B = np.where(small, w / 2.0, (1.0 - np.cos(ws)) / ws)
    return A, B


def exp(xi: np.ndarray) -> np.ndarray:
    """SE(2) poses (..., 3) of twists xi (..., 3) = (v_x, v_y, omega) (constant velocity, unit time)."""
    vx, vy, w = xi[..., 0], xi[..., 1], xi[..., 2]
    A, B = _v_coeffs(w)
    return np.stack([A * vx - B * vy, B * vx + A * vy, wrap_angle(w)], axis=-1)


def log(a: np.ndarray) -> np.ndarray:
    """Twists (..., 3) with ``exp(log(a)) == a``; the rotation part in [-pi, pi)."""
    w = wrap_angle(a[..., 2])
    A, B = _v_coeffs(w)
    det = A * A + B * B  # V = [[A, -B], [B, A]] -> V^-1 = [[A, B], [-B, A]] / det
    x, y = a[..., 0], a[..., 1]
    return np.stack([(A * x + B * y) / det, (-B * x + A * y) / det, w], axis=-1)


def time_brackets(times: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment index i (times[i] <= q <= times[i+1]) and fraction in [0, 1] for each query."""
    i = np.clip(np.searchsorted(times, query, side="right") - 1, 0, len(times) - 2)
    span = times[i + 1] - times[i]
    frac = np.clip((query - times[i]) / span, 0.0, 1.0)
    return i, frac


def interpolate(times: np.ndarray, poses: np.ndarray, query: np.ndarray) -> np.ndarray:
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
    i, frac = time_brackets(times, query)
    a, b = poses[i], poses[i + 1]
    xi = log(between(a, b))
    return compose(a, exp(frac[:, None] * xi))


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

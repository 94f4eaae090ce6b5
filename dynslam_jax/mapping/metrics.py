"""Trajectory errors as the evo tool reports them, in the plane (numpy only).

* ATE: ``evo_ape tum TRUTH EST -a`` -- poses associated by time stamp (nearest within
  ``max_diff_s``), the estimate aligned to the truth by the rigid transform that minimises
  the squared position error (Umeyama without scale), then the error of each position.
* RPE: ``evo_rpe tum TRUTH EST`` -- for consecutive associated poses (delta 1 frame),
  E_i = (T_i^-1 T_{i+1})^-1 (P_i^-1 P_{i+1}) for truth T and estimate P; its translation norm
  (metres) and its rotation angle (degrees).

Statistics as evo names them: rmse, mean, median, std, min, max, sse. Poses are
(x_m, y_m, theta_rad); height, roll and pitch are not part of a 2D trajectory.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import se2
from ..errors import InputError

__all__ = ["associate", "align_rigid_2d", "error_stats", "TrajectoryErrors", "trajectory_errors"]


def associate(stamps_a: np.ndarray, stamps_b: np.ndarray, max_diff_s: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Indices (ia, ib) of matching time stamps, as evo's nearest-time association does it:
    every stamp of the trajectory with fewer poses (b when both have as many) is matched to
    the nearest stamp of the other, if it is within ``max_diff_s``.

    Args:
      stamps_a: (Na,) increasing; stamps_b: (Nb,) increasing.
    """
    a, b = np.asarray(stamps_a, np.float64), np.asarray(stamps_b, np.float64)
    b_is_short = len(a) >= len(b)
    short, long = (b, a) if b_is_short else (a, b)
    if len(long) == 0 or len(short) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    right = np.clip(np.searchsorted(long, short), 0, len(long) - 1)
    left = np.clip(right - 1, 0, len(long) - 1)
    nearest = np.where(np.abs(long[left] - short) <= np.abs(long[right] - short), left, right)
    ok = np.abs(long[nearest] - short) <= max_diff_s
    i_short, i_long = np.flatnonzero(ok), nearest[ok]
    return (i_long, i_short) if b_is_short else (i_short, i_long)


def align_rigid_2d(source_xy: np.ndarray, target_xy: np.ndarray) -> np.ndarray:
    """The pose (x_m, y_m, theta_rad) T minimising sum |target_i - T(source_i)|^2 (Umeyama
    1991 without scale; a proper rotation, never a reflection).

    Args:
      source_xy, target_xy: (N, 2) positions, N >= 2 and not all at one point.
    """
    src, dst = np.asarray(source_xy, np.float64), np.asarray(target_xy, np.float64)
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    cov = (dst - mu_d).T @ (src - mu_s) / len(src)
    u, _, vt = np.linalg.svd(cov)
    S = np.diag([1.0, np.sign(np.linalg.det(u) * np.linalg.det(vt)) or 1.0])
    R = u @ S @ vt
    t = mu_d - R @ mu_s
    return np.array([t[0], t[1], np.arctan2(R[1, 0], R[0, 0])])


def error_stats(errors: np.ndarray) -> dict[str, float]:
    """rmse, mean, median, std, min, max, sse of (N,) errors, as evo reports them."""
    e = np.asarray(errors, np.float64)
    return {
        "rmse": float(np.sqrt(np.mean(e**2))),
        "mean": float(np.mean(e)),
        "median": float(np.median(e)),
        "std": float(np.std(e)),
        "min": float(np.min(e)),
        "max": float(np.max(e)),
        "sse": float(np.sum(e**2)),
    }


class TrajectoryErrors(NamedTuple):
    """ATE and RPE of an estimate against the truth."""

    n_pairs: int  # associated poses
    alignment: np.ndarray  # (3,) pose applied to the estimate before the ATE
    ate_m: dict  # statistics of the aligned position errors, metres
    rpe_m: dict  # statistics of the relative translation errors (delta 1 frame), metres
    rpe_deg: dict  # statistics of the relative rotation errors (delta 1 frame), degrees
    ate_errors_m: np.ndarray  # (n_pairs,) per pose
    rpe_errors_m: np.ndarray  # (n_pairs - 1,)


def trajectory_errors(
    truth_stamps: np.ndarray,
    truth_poses: np.ndarray,
    est_stamps: np.ndarray,
    est_poses: np.ndarray,
    *,
    max_diff_s: float = 0.01,
) -> TrajectoryErrors:
    """ATE (after a rigid 2D alignment) and RPE of ``est`` against ``truth``.

    Args:
      truth_stamps: (N,) increasing; truth_poses: (N, 3); est_stamps: (M,); est_poses: (M, 3).

    Raises:
      ValueError: fewer than 2 poses could be associated.
    """
    it, ie = associate(truth_stamps, est_stamps, max_diff_s)
    if len(it) < 2:
        raise InputError(f"only {len(it)} poses have matching time stamps (within {max_diff_s} s); need 2")
    T, P = np.asarray(truth_poses, np.float64)[it], np.asarray(est_poses, np.float64)[ie]
    align = align_rigid_2d(P[:, :2], T[:, :2])
    aligned = se2.compose(align, P)
    ate = np.linalg.norm(aligned[:, :2] - T[:, :2], axis=1)
    E = se2.between(se2.between(T[:-1], T[1:]), se2.between(P[:-1], P[1:]))
    rpe_t = np.hypot(E[:, 0], E[:, 1])
    rpe_r = np.degrees(np.abs(se2.wrap_angle(E[:, 2])))
    return TrajectoryErrors(len(it), align, error_stats(ate), error_stats(rpe_t), error_stats(rpe_r), ate, rpe_t)

"""2D ICP: Gauss-Newton on (x, y, theta) with a Cauchy robust kernel, pairs from a KD-tree.

Every step is array code over all points at once; the only Python loop is over Gauss-Newton
iterations.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree
from ..errors import ConfigError

__all__ = ["IcpResult", "scan_normals", "icp_2d", "METRICS"]

METRICS = ("point-to-line", "point-to-point")


class IcpResult(NamedTuple):
    """What :func:`icp_2d` returns."""

    pose: np.ndarray  # (3,) x_m, y_m, theta_rad: source frame -> target frame
    rmse_m: float  # RMS residual of the pairs used in the last step (NaN if none), metres
    n_pairs: int  # pairs used in the last step
    iterations: int  # Gauss-Newton steps taken
    converged: bool  # the last step was below the tolerance


def scan_normals(points: np.ndarray, max_gap_m: float = 0.3) -> np.ndarray:
    """Unit normals of an ordered scan from its neighbouring beams.

    The tangent at beam i is p[i+1] - p[i-1] when both neighbours exist and lie within
    ``max_gap_m``, else the one-sided difference; a point with no close neighbour has no
    normal (NaN): it is a lone return (often a moving leg), useless for point-to-line.

    Args:
      points: (B, 2) endpoints in beam order, metres; NaN rows are beams not used.
      max_gap_m: neighbours farther than this are another surface.

    Returns:
      (B, 2) unit normals, NaN where there is none.
    """
    p = np.asarray(points, np.float64)
    nan = np.full((1, 2), np.nan)
    prev = np.concatenate([nan, p[:-1]])
    nxt = np.concatenate([p[1:], nan])
    with np.errstate(invalid="ignore"):
        ok_prev = np.linalg.norm(p - prev, axis=1) <= max_gap_m
        ok_next = np.linalg.norm(nxt - p, axis=1) <= max_gap_m
    tangent = np.where(
        (ok_prev & ok_next)[:, None], nxt - prev,
        np.where(ok_next[:, None], nxt - p, np.where(ok_prev[:, None], p - prev, np.nan)),
    )
    length = np.linalg.norm(tangent, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1) / length
    return np.where(length > 1e-9, normal, np.nan)


def icp_2d(
    source: np.ndarray,
    target: np.ndarray,
    init: np.ndarray,
    *,
    target_normals: np.ndarray | None = None,
    tree: cKDTree | None = None,
    metric: str = "point-to-line",
    max_iterations: int = 30,
    max_correspondence_m: float = 0.5,
    kernel_m: float = 0.05,
    tolerance: float = 1e-6,
) -> IcpResult:
    """Find the pose that puts ``source`` onto ``target``.

    Minimises sum_i rho(r_i) over pairs (source point, nearest target point) closer than
    ``max_correspondence_m``, with the Cauchy kernel rho of scale ``kernel_m`` (iteratively
    reweighted least squares). Point-to-line: r_i = n_j . (R p_i + t - q_j) with the target's
    normal n_j (pairs whose target has no normal are skipped); point-to-point: r_i = |R p_i + t - q_j|.
    A small Levenberg damping keeps directions the geometry does not constrain (a corridor's
    length) at the initial guess.

    Args:
      source: (N, 2) points in their own frame, metres (finite).
      target: (M, 2) points in the target frame, metres (finite).
      init: (3,) initial pose (x_m, y_m, theta_rad) of the source frame in the target frame.
      target_normals: (M, 2) unit normals (NaN: none); required for point-to-line.
      tree: a cKDTree of ``target``, to reuse across calls.
      metric: one of :data:`METRICS`.

    Returns:
      :class:`IcpResult`; with fewer than 3 pairs the pose stays at ``init``.
    """
    if metric not in METRICS:
        raise ConfigError(f"metric {metric!r}: expected one of {METRICS}")
    if metric == "point-to-line" and target_normals is None:
        raise ConfigError("point-to-line ICP needs target_normals")
    src = np.asarray(source, np.float64)
    pose = np.array(init, np.float64)
    if len(src) == 0 or len(target) == 0:
        return IcpResult(pose, float("nan"), 0, 0, False)
    tree = tree if tree is not None else cKDTree(target)
    kernel2 = kernel_m**2
    rmse, n_pairs, converged, it = float("nan"), 0, False, 0
    for it in range(1, max_iterations + 1):
        c, s = np.cos(pose[2]), np.sin(pose[2])
        rotated = src @ np.array([[c, s], [-s, c]])  # R p, (N, 2)
        moved = rotated + pose[:2]
        dist, idx = tree.query(moved, distance_upper_bound=max_correspondence_m)
        ok = np.isfinite(dist)
        if metric == "point-to-line":
            ok &= np.isfinite(target_normals[np.minimum(idx, len(target) - 1), 0])
        n_pairs = int(ok.sum())
        if n_pairs < 3:
            return IcpResult(np.array(init, np.float64), float("nan"), n_pairs, it, False)
        q = target[idx[ok]]
        dr = np.stack([-rotated[ok, 1], rotated[ok, 0]], axis=1)  # d(R p)/d theta
        e = moved[ok] - q  # (n, 2)
        if metric == "point-to-line":
            n = target_normals[idx[ok]]
            r = np.einsum("ij,ij->i", n, e)  # (n,)
            J = np.concatenate([n, np.einsum("ij,ij->i", n, dr)[:, None]], axis=1)  # (n, 3)
            w = 1.0 / (1.0 + r**2 / kernel2)
            H = (J * w[:, None]).T @ J
            g = (J * w[:, None]).T @ r
            rmse = float(np.sqrt(np.mean(r**2)))
        else:
            r2 = np.einsum("ij,ij->i", e, e)
            w = 1.0 / (1.0 + r2 / kernel2)
            sw = w.sum()
            swdr = (w[:, None] * dr).sum(axis=0)
            H = np.array([
                [sw, 0.0, swdr[0]],
                [0.0, sw, swdr[1]],
                [swdr[0], swdr[1], float((w * np.einsum("ij,ij->i", dr, dr)).sum())],
            ])
            g = np.array([*(w[:, None] * e).sum(axis=0), float((w * np.einsum("ij,ij->i", dr, e)).sum())])
            rmse = float(np.sqrt(np.mean(r2)))
        damping = 1e-6 * max(np.trace(H), 1e-12)
        step = -np.linalg.solve(H + damping * np.eye(3), g)
        pose += step
        pose[2] = (pose[2] + np.pi) % (2 * np.pi) - np.pi
        if np.abs(step[:2]).max() < tolerance and abs(step[2]) < tolerance:
            converged = True
            break
    return IcpResult(pose, rmse, n_pairs, it, converged)

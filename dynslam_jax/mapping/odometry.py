"""Laser odometry backends: scan-to-local-map numpy ICP, and KISS-ICP on the scan endpoints.

Both take the same inputs -- a :class:`~dynslam_jax.LaserLog`, a (n_scans, n_beams) mask of the
beams to register with (the static ones, or every return) and :class:`~dynslam_jax.Params` --
and return the same :class:`OdometryResult`, so they can be compared on one log. Both start at
the log's first laser pose and take the wheel-odometry increment as the initial guess of each
scan. No printing, timing or files here.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from ..config import Params
from ..log import LaserLog
from .. import se2
from .icp import icp_2d, scan_normals
from ..errors import InputError

__all__ = ["OdometryResult", "IcpTracker", "scan_points", "numpy_icp_odometry", "kiss_icp_odometry", "BACKENDS"]

MIN_PAIRS = 10  # fewer ICP pairs than this: keep the odometry guess for the scan


class OdometryResult(NamedTuple):
    """Estimated laser poses of every scan."""

    poses: np.ndarray  # (n_scans, 3) x_m, y_m, theta_rad in the log's odometry frame
    residual_m: np.ndarray  # (n_scans,) RMS ICP residual of each scan (NaN: not measured)
    n_points: np.ndarray  # (n_scans,) int32 points the scan was registered with
    registered: np.ndarray  # (n_scans,) bool: False where the odometry guess was kept


def scan_points(log: LaserLog, use: np.ndarray, max_range_m: float) -> np.ndarray:
    """(n_scans, n_beams, 2) beam endpoints in each scan's laser frame, metres; NaN where a
    beam is not in ``use`` (n_scans, n_beams) bool, did not return, or is beyond ``max_range_m``."""
    r = log.ranges_m.astype(np.float64)
    keep = np.asarray(use, bool) & log.valid & (r <= max_range_m)
    r = np.where(keep, r, np.nan)
    a = log.beam_angles_rad[None, :]
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)


def _check_use(log: LaserLog, use: np.ndarray) -> np.ndarray:
    use = np.asarray(use, bool)
    if use.shape != (log.n_scans, log.n_beams):
        raise InputError(f"use has shape {use.shape}, the log ({log.n_scans}, {log.n_beams})")
    return use


#: Scans between two calls of a backend's ``progress(done, total)``.
PROGRESS_EVERY = 25


def _report(progress: Callable[[int, int], None] | None, k: int, n: int) -> None:
    if progress is not None and ((k + 1) % PROGRESS_EVERY == 0 or k + 1 == n):
        progress(k + 1, n)


class IcpTracker:
    """Scan-to-local-map numpy ICP, one scan at a time (what :func:`numpy_icp_odometry` runs
    over a log, and what an online mapper runs as scans arrive).

    ``add(points, odom_pose)`` takes a scan's registration points (n_beams, 2) in its laser
    frame (NaN rows are not used; :func:`scan_points`) and its odometry pose, and returns
    (pose, residual_m, n_points, registered). The first scan keeps its odometry pose.
    """

    def __init__(self, params: Params | None = None):
        self.params = params or Params()
        self.keyframes: list[tuple[np.ndarray, np.ndarray]] = []  # (points, normals), world frame
        self.tree = self.target = self.normals = None
        self.last_key = self.last_pose = self.last_odom = None

    def _add_keyframe(self, local: np.ndarray, pose: np.ndarray) -> None:
        nrm = scan_normals(local)
        ok = np.isfinite(local[:, 0])
        c, s = np.cos(pose[2]), np.sin(pose[2])
        R = np.array([[c, -s], [s, c]])
        self.keyframes.append((local[ok] @ R.T + pose[:2], nrm[ok] @ R.T))
        del self.keyframes[: -self.params.icp_local_map_scans]
        self.target = np.concatenate([kf[0] for kf in self.keyframes])
        self.normals = np.concatenate([kf[1] for kf in self.keyframes])
        self.tree = cKDTree(self.target) if len(self.target) else None
        self.last_key = pose

    def add(self, points: np.ndarray, odom_pose: np.ndarray) -> tuple[np.ndarray, float, int, bool]:
        p = self.params
        odom_pose = np.asarray(odom_pose, np.float64)
        if self.last_pose is None:
            self.last_pose, self.last_odom = odom_pose.copy(), odom_pose
            self._add_keyframe(points, self.last_pose)
            return self.last_pose, float("nan"), 0, False
        guess = se2.compose(self.last_pose, se2.between(self.last_odom, odom_pose))
        src = points[np.isfinite(points[:, 0])]
        res = None
        if self.tree is not None and len(src) >= MIN_PAIRS:
            res = icp_2d(
                src, self.target, guess, target_normals=self.normals, tree=self.tree, metric=p.icp_metric,
                max_iterations=p.icp_max_iterations, max_correspondence_m=p.icp_max_correspondence_m,
                kernel_m=p.icp_kernel_m,
            )
        ok = res is not None and res.n_pairs >= MIN_PAIRS and bool(np.all(np.isfinite(res.pose)))
        pose = res.pose if ok else guess
        self.last_pose, self.last_odom = pose, odom_pose
        moved = se2.between(self.last_key, pose)
        if np.hypot(moved[0], moved[1]) >= p.icp_keyframe_m or abs(moved[2]) >= p.icp_keyframe_rad:
            self._add_keyframe(points, pose)
        return pose, (res.rmse_m if ok else float("nan")), len(src), ok


def numpy_icp_odometry(log: LaserLog, use: np.ndarray, params: Params | None = None, *,
                       progress: Callable[[int, int], None] | None = None) -> OdometryResult:
    """Register every scan against a local map of the last keyframes' points (numpy ICP).

    Scan k's initial guess is the previous estimate composed with the odometry increment
    between scans k-1 and k. A scan becomes a keyframe when the laser has moved
    ``icp_keyframe_m`` or turned ``icp_keyframe_rad`` since the last keyframe; the local map
    holds the points (and normals) of the last ``icp_local_map_scans`` keyframes, so a
    standing robot does not fill its map with copies of one scan. (:class:`IcpTracker`, one
    scan at a time.)

    Args:
      log: the scans and their odometry.
      use: (n_scans, n_beams) bool, the beams to register with (e.g. labels == 0).
      params: the ``icp_*`` and ``map_max_range_m`` fields are used.
      progress: called with (scans registered, n_scans) every few scans.
    """
    p = params or Params()
    use = _check_use(log, use)
    pts = scan_points(log, use, p.map_max_range_m)
    n = log.n_scans
    poses = np.empty((n, 3))
    residual = np.full(n, np.nan)
    n_points = np.zeros(n, np.int32)
    registered = np.zeros(n, bool)
    tracker = IcpTracker(p)
    for k in range(n):
        poses[k], residual[k], n_points[k], registered[k] = tracker.add(pts[k], log.laser_poses[k])
        _report(progress, k, n)
    return OdometryResult(poses, residual, n_points, registered)


def kiss_config(params: Params):
    """The kiss_icp configuration used for 2D scans: no deskewing (a 2D scan has no per-point
    times here), ranges up to ``map_max_range_m``, voxels of ``kiss_voxel_size_m``."""
    from kiss_icp.config import KISSConfig
    from kiss_icp.config.config import DataConfig, MappingConfig

    return KISSConfig(
        data=DataConfig(max_range=params.map_max_range_m, min_range=0.0, deskew=False),
        mapping=MappingConfig(voxel_size=params.kiss_voxel_size_m),
    )


def _se2_to_se3(pose: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:2, :2] = se2.to_matrix(pose)[:2, :2]
    m[:2, 3] = pose[:2]
    return m


def _se3_to_se2(m: np.ndarray) -> np.ndarray:
    return np.array([m[0, 3], m[1, 3], np.arctan2(m[1, 0], m[0, 0])])


def kiss_icp_odometry(log: LaserLog, use: np.ndarray, params: Params | None = None, *,
                      progress: Callable[[int, int], None] | None = None) -> OdometryResult:
    """Register every scan with KISS-ICP (the ``kiss_icp`` package) on its endpoints at z = 0.

    KISS-ICP predicts each frame with a constant-velocity model (``last_pose @ last_delta``);
    here ``last_delta`` is set to the wheel-odometry increment before each frame, so both
    backends start from the same guess. The planar result is read back as (x, y, yaw); KISS-ICP
    reports no residual, so ``residual_m`` is NaN.
    """
    from kiss_icp.kiss_icp import KissICP

    p = params or Params()
    use = _check_use(log, use)
    pts = scan_points(log, use, p.map_max_range_m)
    odom = log.laser_poses
    n = log.n_scans
    odometry = KissICP(config=kiss_config(p))
    poses = np.empty((n, 3))
    n_points = np.zeros(n, np.int32)
    registered = np.zeros(n, bool)
    for k in range(n):
        xy = pts[k][np.isfinite(pts[k][:, 0])]
        n_points[k] = len(xy)
        if k > 0:
            odometry.last_delta = _se2_to_se3(se2.between(odom[k - 1], odom[k]))
        if len(xy):
            frame = np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)
            odometry.register_frame(frame, np.zeros(len(xy)))
            registered[k] = k > 0
        else:  # nothing to register: move by the odometry increment
            odometry.last_pose = odometry.last_pose @ odometry.last_delta
        poses[k] = se2.compose(odom[0], _se3_to_se2(odometry.last_pose))
        _report(progress, k, n)
    return OdometryResult(poses, np.full(n, np.nan), n_points, registered)


#: ``--odometry`` name -> backend fn(log, use, params, *, progress=None) -> OdometryResult.
BACKENDS: dict[str, Callable[..., OdometryResult]] = {
    "numpy-icp": numpy_icp_odometry,
    "kiss-icp": kiss_icp_odometry,
}

"""Adapters that run peer methods on a :class:`LaserLog` (or on 3D clouds) and return
per-beam (per-point) labels.

DUFOMap (Duberg et al. 2024, ``pip install dufomap``, the ``peers`` extra) is an optional
dependency: :func:`dufomap_available` says whether it can be imported and
:func:`dufomap_labels` raises :class:`~dynslam_jax.errors.ConfigError` when it cannot.
"""

from __future__ import annotations

import importlib.util
from typing import NamedTuple

import numpy as np

from .errors import ConfigError, InputError
from .log import LaserLog

__all__ = ["DufomapParams", "dufomap_available", "dufomap_labels", "dufomap_removed_share", "dufomap_cloud_labels"]


class DufomapParams(NamedTuple):
    """DUFOMap's settings and how a 2D scan is lifted to 3D."""

    resolution_m: float = 0.1  # voxel side (the paper's 0.1 m)
    d_s_m: float = 0.2  # inflation of hits (the paper's d_s)
    d_p: int = 2  # inflation of unknown space, voxels (the paper's d_p)
    heights_m: tuple[float, ...] = (-0.1, 0.0, 0.1)  # the scan repeated at these heights
    one_origin: bool = False  # True: all copies in one cloud seen from z = 0; False: one cloud per height, seen from it
    min_removed: float = 0.5  # a beam is dynamic if more than this share of its copies is removed


def dufomap_available() -> bool:
    return importlib.util.find_spec("dufomap") is not None


def _pose7(x: float, y: float, z: float, theta: float) -> list[float]:
    # [x, y, z, qw, qx, qy, qz], a rotation about z
    return [float(x), float(y), float(z), float(np.cos(theta / 2)), 0.0, 0.0, float(np.sin(theta / 2))]


def dufomap_labels(log: LaserLog, params: DufomapParams = DufomapParams(), *, num_threads: int = 1) -> np.ndarray:
    """(n_scans, n_beams) int8 labels of DUFOMap fed every scan of ``log`` at its odometry pose:
    1 (dynamic) if more than ``params.min_removed`` of a beam's copies are removed
    (:func:`dufomap_removed_share`), else 0; -1 without a return.

    Raises:
      ConfigError: if dufomap is not installed.
      InputError: for parameters out of range.
    """
    share = dufomap_removed_share(log, params, num_threads=num_threads)
    labels = np.where(share > params.min_removed, 1, 0).astype(np.int8)
    return np.where(log.valid, labels, np.int8(-1)).astype(np.int8)


def dufomap_removed_share(log: LaserLog, params: DufomapParams = DufomapParams(), *,
                          num_threads: int = 1) -> np.ndarray:
    """(n_scans, n_beams) float64: the share of each beam's 3D copies that DUFOMap removes
    (0 for beams without a return).

    A 2D scan is lifted to 3D by repeating its endpoints (odometry frame, metres) at each
    height of ``params.heights_m``. DUFOMap finds free space per inserted cloud and keeps a
    voxel only ``d_p`` voxels inside it, so a single plane clears nothing: either each height
    is inserted as its own cloud seen from the same height (``one_origin=False``; useful with
    ``d_p = 0`` only) or all heights form one cloud seen from z = 0 (``one_origin=True``; the
    slanted rays make a free wedge thick enough for ``d_p >= 1`` away from the sensor).
    After the whole log is integrated and propagated, every cloud is segmented.

    Raises:
      ConfigError: if dufomap is not installed.
      InputError: for parameters out of range.
    """
    if not dufomap_available():
        raise ConfigError("DUFOMap is not installed: pip install dufomap (or the 'peers' extra)")
    if not (params.resolution_m > 0 and params.d_s_m >= 0 and params.d_p >= 0 and len(params.heights_m) > 0
            and 0 <= params.min_removed < 1):
        raise InputError(f"DUFOMap parameters out of range: {params}")
    from dufomap import dufomap

    mapper = dufomap(float(params.resolution_m), float(params.d_s_m), int(params.d_p), num_threads=num_threads)
    pts = log.endpoints_world()  # (S, B, 2)
    heights = np.asarray(params.heights_m, np.float64)
    groups = [heights] if params.one_origin else [heights[i:i + 1] for i in range(len(heights))]

    def clouds():
        for s in range(log.n_scans):
            v = log.valid[s]
            if not v.any():
                continue
            x, y, th = log.laser_poses[s]
            xy = pts[s][v]
            for zs in groups:
                xyz = np.concatenate([np.c_[xy, np.full(len(xy), z)] for z in zs]).astype(np.float32)
                origin_z = 0.0 if params.one_origin else float(zs[0])
                yield s, v, len(zs), xyz, _pose7(x, y, origin_z, th)

    for _, _, _, xyz, pose in clouds():
        mapper.run(xyz, pose, cloud_transform=False)
    mapper.oncePropagateCluster(if_propagate=True, if_cluster=False)
    removed = np.zeros(log.valid.shape, np.int64)
    for s, v, n_copies, xyz, pose in clouds():
        seg = np.asarray(mapper.segment(xyz, pose, cloud_transform=False), np.int64)
        removed[s, v] += seg.reshape(n_copies, -1).sum(axis=0)
    return removed / len(heights)


def _pose7_matrix(pose: np.ndarray) -> list[float]:
    # [x, y, z, qw, qx, qy, qz] of a (4, 4) pose
    from .transforms import matrix_to_quat

    qx, qy, qz, qw = matrix_to_quat(pose[:3, :3])
    return [float(v) for v in (*pose[:3, 3], qw, qx, qy, qz)]


def dufomap_cloud_labels(clouds: list, poses: np.ndarray, params: DufomapParams = DufomapParams(), *,
                         num_threads: int = 1) -> list[np.ndarray]:
    """Per scan (m_k,) int8 labels of DUFOMap fed 3D clouds: 1 where it removes the point
    (dynamic), else 0.

    Every cloud (m_k, 3), sensor frame, metres, is moved to the world frame by its pose
    ``poses[k]`` (n, 4, 4) and inserted seen from the sensor's position; after the whole log
    is integrated and propagated, every cloud is segmented. Only ``resolution_m``, ``d_s_m``
    and ``d_p`` of ``params`` apply (the other fields lift 2D scans).

    Raises:
      ConfigError: if dufomap is not installed.
      InputError: for parameters out of range, or clouds and poses that do not match.
    """
    if not dufomap_available():
        raise ConfigError("DUFOMap is not installed: pip install dufomap (or the 'peers' extra)")
    if not (params.resolution_m > 0 and params.d_s_m >= 0 and params.d_p >= 0):
        raise InputError(f"DUFOMap parameters out of range: {params}")
    poses = np.asarray(poses, np.float64)
    if poses.shape != (len(clouds), 4, 4):
        raise InputError(f"DUFOMap: {len(clouds)} clouds need poses of shape ({len(clouds)}, 4, 4), not {poses.shape}")
    bad = [k for k, c in enumerate(clouds) if np.ndim(c) != 2 or np.shape(c)[1] != 3]
    if bad:
        raise InputError(f"DUFOMap: cloud {bad[0]} has shape {np.shape(clouds[bad[0]])}; expected (m, 3)")
    from dufomap import dufomap

    mapper = dufomap(float(params.resolution_m), float(params.d_s_m), int(params.d_p), num_threads=num_threads)
    world = [np.ascontiguousarray(np.asarray(c, np.float64) @ np.ascontiguousarray(p[:3, :3].T) + p[:3, 3], np.float32)
             for c, p in zip(clouds, poses)]
    pose7 = [_pose7_matrix(p) for p in poses]
    for xyz, pose in zip(world, pose7):
        if len(xyz):
            mapper.run(xyz, pose, cloud_transform=False)
    mapper.oncePropagateCluster(if_propagate=True, if_cluster=False)
    return [np.asarray(mapper.segment(xyz, pose, cloud_transform=False), np.int8).reshape(-1) if len(xyz)
            else np.zeros(0, np.int8) for xyz, pose in zip(world, pose7)]

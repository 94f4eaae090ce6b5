"""Point clouds before classification: voxel downsampling to a fixed size, and KISS-ICP odometry.

numpy only (KISS-ICP is C++ behind its Python bindings); no files, no printing. The readers in
``io`` return the clouds as read (:class:`~dynslam_jax.io.ros_read.CloudMessages`);
:func:`cloud_log` turns them into the :class:`~dynslam_jax.CloudLog` the classifier takes,
estimating the poses here when the recording has no odometry.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .log import CloudLog

if TYPE_CHECKING:
    from .io.ros_read import CloudMessages

__all__ = ["voxel_centroids", "downsample_to", "scan_points", "kiss_icp_poses", "cloud_log"]


def _voxel_keys(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """(n,) int64 voxel index of each point (one integer: 1D unique is ~10x faster than rows)."""
    cell = np.floor((points - points.min(axis=0)) / voxel_m).astype(np.int64)
    dims = cell.max(axis=0) + 1
    return cell[:, 0] + dims[0] * (cell[:, 1] + dims[1] * cell[:, 2])


def voxel_centroids(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """(V, 3) centroids of the points (n, 3) in each occupied cubic voxel of side ``voxel_m``."""
    _, inverse, counts = np.unique(_voxel_keys(points, voxel_m), return_inverse=True, return_counts=True)
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inverse, points)
    return sums / counts[:, None]


def _n_voxels(points: np.ndarray, voxel_m: float) -> int:
    return len(np.unique(_voxel_keys(points, voxel_m)))


def downsample_to(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """At most ``n`` points spread evenly over the cloud: voxel centroids at the largest voxel
    size that still leaves ``n`` or more voxels (found by bisection), then a random ``n`` of them.

    Args:
      points: (m, 3) finite points, metres.
      n: the number wanted.
      rng: for the final random choice (seeded by the caller: reading a file twice gives the
        same points).

    Returns:
      (min(n, m), 3) float64 points, in random order.
    """
    points = np.asarray(points, np.float64)
    if len(points) <= n:
        return points[rng.permutation(len(points))]
    extent = float(np.max(np.ptp(points, axis=0)))
    # Bisect between a grid so fine that (almost) every point has its own voxel and one voxel;
    # the finest grid has at most 1e6 cells a side, so the keys fit in int64.
    lo, hi = max(1e-4, extent / 1e6), max(extent, 1e-3)
    if _n_voxels(points, lo) < n:
        cents = points  # duplicates: not even the finest grid has n voxels
    else:
        for _ in range(18):
            mid = np.sqrt(lo * hi)
            if _n_voxels(points, mid) >= n:
                lo = mid
            else:
                hi = mid
        cents = voxel_centroids(points, lo)
    return cents[rng.choice(len(cents), size=n, replace=False)]


def scan_points(points: np.ndarray, n_players: int, match_factor: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """One scan's fixed-size point set: ``n_players`` players, then ``match_factor * n_players``
    association candidates (a denser downsampling, so a static player finds a close match in
    another scan), padded with invalid points where the cloud is smaller.

    Returns:
      (n_players * (1 + match_factor), 3) float32 points and their validity (bool).
    """
    rng = np.random.default_rng(seed)
    n_cand = n_players * match_factor
    out = np.zeros((n_players + n_cand, 3), np.float32)
    valid = np.zeros(n_players + n_cand, bool)
    players = downsample_to(points, n_players, rng)
    cands = downsample_to(points, n_cand, rng)
    out[: len(players)], valid[: len(players)] = players, True
    out[n_players : n_players + len(cands)], valid[n_players : n_players + len(cands)] = cands, True
    return out, valid


def kiss_icp_poses(
    clouds: list[np.ndarray], *, max_range_m: float, min_range_m: float, voxel_m: float
) -> np.ndarray:
    """(n_scans, 4, 4) sensor poses from KISS-ICP LiDAR odometry, the first scan at the origin.

    Args:
      clouds: each (m_k, 3) float64 finite points in the sensor frame, metres.
      max_range_m, min_range_m: points outside are ignored by KISS-ICP.
      voxel_m: KISS-ICP's map voxel size (0: its own default, max range / 100).
    """
    from kiss_icp.config import load_config
    from kiss_icp.kiss_icp import KissICP

    config = load_config(None)
    config.data.max_range = float(max_range_m)
    config.data.min_range = float(min_range_m)
    config.data.deskew = False  # no per-point times in a generic PointCloud2
    config.mapping.voxel_size = float(voxel_m) if voxel_m > 0 else float(max_range_m) / 100.0
    odometry = KissICP(config)
    poses = np.empty((len(clouds), 4, 4))
    empty = np.zeros(0)
    for k, cloud in enumerate(clouds):
        odometry.register_frame(np.asarray(cloud, np.float64), empty)
        poses[k] = odometry.last_pose
    return poses


def cloud_log(
    messages: "CloudMessages",
    *,
    n_players: int = 1024,
    match_factor: int = 4,
    max_range_m: float = 80.0,
    min_range_m: float = 0.0,
    icp_voxel_m: float = 0.0,
) -> CloudLog:
    """The :class:`CloudLog` of clouds as read: each cloud voxel-downsampled to ``n_players``
    players and ``match_factor * n_players`` association candidates (:func:`scan_points`,
    seeded by the cloud's index among its topic's messages, so reading a file twice gives the
    same points); the recording's poses, or KISS-ICP poses on the full clouds where it has no
    odometry (``icp_voxel_m`` its voxel size, 0 for its default)."""
    if messages.poses is not None:
        poses, pose_source = messages.poses, messages.pose_source
    else:
        poses = kiss_icp_poses(messages.clouds, max_range_m=max_range_m, min_range_m=min_range_m, voxel_m=icp_voxel_m)
        pose_source = "kiss-icp"
    pts, valid = zip(*(scan_points(c, n_players, match_factor, seed=int(i))
                       for c, i in zip(messages.clouds, messages.ordinals)))
    return CloudLog(
        points_m=np.stack(pts), valid=np.stack(valid), poses=poses, stamps=messages.stamps,
        n_players=n_players, pose_source=pose_source, source=messages.source,
    )

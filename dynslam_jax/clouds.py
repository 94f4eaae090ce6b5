"""Point clouds before classification: voxel downsampling to a fixed size, range images with
surface normals, per-point labels from the players', and KISS-ICP odometry.

numpy only (KISS-ICP is C++ behind its Python bindings); no files, no printing. The readers in
``io`` return the clouds as read (:class:`~dynslam_jax.io.ros_read.CloudMessages`);
:func:`cloud_log` turns them into the :class:`~dynslam_jax.CloudLog` the classifier takes,
estimating the poses here when the recording has no odometry.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .log import CloudLog, RangeImages

if TYPE_CHECKING:
    from .io.ros_read import CloudMessages

__all__ = ["voxel_centroids", "voxel_medoids", "downsample_to", "scan_points", "kiss_icp_poses", "cloud_log", "ring_table",
           "RingLayout", "ring_layout", "range_image", "range_images", "point_labels",
           "level_points"]


def _per_column(reduce, points: np.ndarray) -> np.ndarray:
    """``reduce(points, axis=0)`` of an (n, k) array, one column at a time: the same values, ~10x
    faster (numpy reduces an (n, 3) array over its long axis at 0.8 ms for 14,400 points, a
    column at 0.03 ms)."""
    return np.array([reduce(points[:, i]) for i in range(points.shape[1])], points.dtype)


def _voxel_keys(points: np.ndarray, voxel_m: float, *, shifted: bool = False, top: np.ndarray | None = None
                ) -> np.ndarray:
    """(n,) int64 voxel index of each point (one integer: 1D unique is ~10x faster than rows);
    ``shifted``: the points' minimum is already 0; ``top``: the shifted points' maximum (3,)
    where known. (The grid's extent is floor(top / voxel) + 1, the largest cell index: division
    by a positive number and floor are monotonic.)"""
    if not shifted:
        points = points - _per_column(np.min, points)
    if top is None:
        top = _per_column(np.max, points)
    cell = np.floor(points / voxel_m).astype(np.int64)
    dims = np.floor(np.asarray(top) / voxel_m).astype(np.int64) + 1
    return cell[:, 0] + dims[0] * (cell[:, 1] + dims[1] * cell[:, 2])


def voxel_centroids(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """(V, 3) centroids of the points (n, 3) in each occupied cubic voxel of side ``voxel_m``."""
    _, inverse, counts = np.unique(_voxel_keys(points, voxel_m), return_inverse=True, return_counts=True)
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inverse, points)
    return sums / counts[:, None]


def voxel_medoids(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """(V, 3) in each occupied cubic voxel of side ``voxel_m``, the point nearest the centroid of
    its points: a measured point, so on a surface. (A centroid of a voxel that holds two
    surfaces, a floor and the foot of a wall or a car's flank, floats between them, at a
    distance from every surface that any companion reads as motion.)"""
    _, inverse, counts = np.unique(_voxel_keys(points, voxel_m), return_inverse=True, return_counts=True)
    centroids = np.stack([np.bincount(inverse, points[:, i], len(counts)) for i in range(3)], axis=-1) / counts[:, None]
    off = points - centroids[inverse]
    order = np.lexsort((np.einsum("ij,ij->i", off, off), inverse))  # per voxel, the nearest first
    first = np.r_[True, inverse[order][1:] != inverse[order][:-1]]
    return points[order[first]]


def _n_voxels(points: np.ndarray, voxel_m: float, top: np.ndarray | None = None) -> int:
    """Occupied voxels: ``len(np.unique(keys))``, counted on the sorted keys (numpy's int64 sort
    is ~3x faster than its hash-based unique here, 0.7 against 2.5 ms for 14,400 keys)."""
    keys = np.sort(_voxel_keys(points, voxel_m, shifted=True, top=top))
    return int(np.count_nonzero(keys[1:] != keys[:-1])) + (len(keys) > 0)


def downsample_to(points: np.ndarray, n: int, rng: np.random.Generator, *, medoids: bool = False) -> np.ndarray:
    """At most ``n`` points spread evenly over the cloud: voxel centroids (``medoids``: the
    voxels' medoids, :func:`voxel_medoids`) at the largest voxel size that still leaves ``n`` or
    more voxels (found by bisection), then a random ``n`` of them.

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
    low = _per_column(np.min, points)
    extent = float(np.max(_per_column(np.max, points) - low))
    shifted = points - low
    top = _per_column(np.max, shifted)
    # Bisect (in log space) between a grid so fine that (almost) every point has its own voxel
    # and one voxel; the finest grid has at most 1e6 cells a side, so the keys fit in int64.
    # A surface of side E holds about (E / v)^2 voxels of side v: n voxels at v ~ E / sqrt(n),
    # so the search starts from [E / (4 n), E] where that grid has enough voxels.
    lo, hi = max(1e-4, extent / 1e6), max(extent, 1e-3)
    start = max(lo, extent / (4.0 * n))
    if _n_voxels(shifted, start, top) >= n:
        lo = start
    if _n_voxels(shifted, lo, top) < n:
        cents = points  # duplicates: not even the finest grid has n voxels
    else:
        for _ in range(7):  # the voxel side to within 7 % (a 4n = 4096 bracket)
            mid = np.sqrt(lo * hi)
            if _n_voxels(shifted, mid, top) >= n:
                lo = mid
            else:
                hi = mid
        cents = (voxel_medoids if medoids else voxel_centroids)(points, lo)
    return cents[rng.choice(len(cents), size=n, replace=False)]


def scan_points(points: np.ndarray, n_players: int, match_factor: int, seed: int, *,
                sampling: str = "voxel") -> tuple[np.ndarray, np.ndarray]:
    """One scan's fixed-size point set: ``n_players`` players (``sampling`` 'voxel':
    :func:`downsample_to`, voxel centroids; 'medoid': the same with voxel medoids; 'points': a
    random subset of the points), then ``match_factor * n_players``
    association candidates (a denser downsampling, so a static player finds a close match in
    another scan; 0 for none: the projective association measures against the range images),
    padded with invalid points where the cloud is smaller.

    Returns:
      (n_players * (1 + match_factor), 3) float32 points and their validity (bool).
    """
    rng = np.random.default_rng(seed)
    n_cand = n_players * match_factor
    out = np.zeros((n_players + n_cand, 3), np.float32)
    valid = np.zeros(n_players + n_cand, bool)
    if sampling == "points":
        players = np.asarray(points, np.float64)[rng.choice(len(points), min(n_players, len(points)), replace=False)]
    else:
        players = downsample_to(points, n_players, rng, medoids=sampling == "medoid")
    cands = downsample_to(points, n_cand, rng) if n_cand else np.zeros((0, 3))
    out[: len(players)], valid[: len(players)] = players, True
    out[n_players : n_players + len(cands)], valid[n_players : n_players + len(cands)] = cands, True
    return out, valid


# ------------------------------------------------------------------------------ range images

#: most rings a ring table may have; a cloud whose elevations form more clusters (a solid-state
#: or merged cloud) gets even elevation bins of :data:`FALLBACK_BIN_RAD` instead
MAX_RINGS = 256
FALLBACK_BIN_RAD = float(np.deg2rad(0.5))
_RING_GAP_RAD = float(np.deg2rad(0.15))  # elevations farther apart than this are different rings


class RingLayout(NamedTuple):
    """The image layout of a log's clouds: one row per ring, ``columns`` azimuth columns."""

    elevations_rad: np.ndarray  # (H,) float64 ascending ring elevations
    columns: int  # W


def _elevation(points: np.ndarray) -> np.ndarray:
    return np.arctan2(points[:, 2], np.hypot(points[:, 0], points[:, 1]))


def ring_table(clouds: list[np.ndarray], rings: list[np.ndarray] | None = None, *, sample: int = 20) -> np.ndarray:
    """(H,) ascending elevations (radians) of the sensor's rings, from the first ``sample``
    clouds: the median elevation of each ring index where the clouds carry one (``rings``,
    e.g. a PointCloud2 ``ring`` field), else the clusters of the points' elevations (gaps
    wider than 0.15 degrees separate rings: a spinning lidar's lasers have fixed elevations).
    More than :data:`MAX_RINGS` clusters, or a cluster wider than 0.3 degrees (elevations
    spread evenly, not in rings): even bins of 0.5 degrees over the elevations seen.
    """
    pts = [np.asarray(c, np.float64) for c in clouds[:sample] if len(c)]
    if not pts:
        return np.zeros(1)
    el = _elevation(np.concatenate(pts))
    if rings is not None:
        ring = np.concatenate([np.asarray(r) for r, c in zip(rings[:sample], clouds[:sample]) if len(c)])
        ids = np.unique(ring)
        table = np.array([np.median(el[ring == i]) for i in ids])
        return np.sort(table)
    el = np.sort(el)
    cuts = np.flatnonzero(np.diff(el) > _RING_GAP_RAD) + 1
    parts = np.split(el, cuts)
    # a ring is narrow (its 5-95 % of elevations within 2 gaps); elevations spread evenly form
    # a few wide clusters instead
    wide = max(np.quantile(p, 0.95) - np.quantile(p, 0.05) for p in parts) > 2 * _RING_GAP_RAD
    if len(parts) > MAX_RINGS or wide:
        lo, hi = el[0], el[-1]
        n = max(1, int(np.ceil((hi - lo) / FALLBACK_BIN_RAD)))
        return lo + (np.arange(n) + 0.5) * (hi - lo) / n
    return np.array([np.median(part) for part in parts])


def ring_layout(clouds: list[np.ndarray], rings: list[np.ndarray] | None = None) -> RingLayout:
    """The :class:`RingLayout` of a log: its :func:`ring_table`, and as many columns as the
    busiest ring of the first clouds has points (a multiple of 8, at least 64): one return
    per column for a spinning lidar."""
    table = ring_table(clouds, rings)
    busiest = 0
    for c in clouds[:20]:
        if len(c):
            row = _rows_of(np.asarray(c, np.float64), table)
            busiest = max(busiest, int(np.bincount(row, minlength=len(table)).max()))
    return RingLayout(table, int(max(64, -(-busiest // 8) * 8)))


def _dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.sum(a * b, axis=-1)`` of (..., 3) arrays, the same sum in the same order (numpy sums a
    short axis left to right), written out: a reduction over an axis of 3 costs ~10x the products."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _norm3(a: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(a, axis=-1)`` of a (..., 3) array (see :func:`_dot3`)."""
    return np.sqrt(_dot3(a, a))


def _rows_of(points: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Nearest ring of each point (n,) by elevation."""
    mid = 0.5 * (table[1:] + table[:-1])
    return np.searchsorted(mid, _elevation(points)).astype(np.int64)


def _columns_of(points: np.ndarray, columns: int) -> np.ndarray:
    az = np.arctan2(points[:, 1], points[:, 0])
    return np.floor((az + np.pi) * (columns / (2 * np.pi)) + 0.5).astype(np.int64) % columns


def range_image(points: np.ndarray, layout: RingLayout, *, plane_tol_m: float = 0.05,
                plane_tol_per_range: float = 0.002) -> np.ndarray:
    """(H, W, 8) float32 cells of one cloud (see :class:`~dynslam_jax.log.RangeImages`).

    Each point goes to its nearest ring (by elevation) and azimuth column; where several
    land in one cell the nearest is kept. A cell's normal comes from the central differences
    of its 3 x 3 neighbourhood (one-sided at a missing neighbour; azimuth wraps); it is a
    plane (kind 2) if every neighbour of the patch lies within ``plane_tol_m +
    plane_tol_per_range * range`` of that plane, which rejects corners and the silhouettes
    of objects in front of others.
    """
    table, W = layout.elevations_rad, layout.columns
    H = len(table)
    pts = np.asarray(points, np.float64)
    img = np.full((H, W, 3), np.nan)
    if len(pts):
        rng = _norm3(pts)
        flat = _rows_of(pts, table) * W + _columns_of(pts, W)
        order = np.lexsort((-rng, flat))  # per cell, the nearest last: the last write wins
        img.reshape(-1, 3)[flat[order]] = pts[order]
    ok = np.isfinite(img[..., 0])

    def shifted(a, di, dj, fill):
        out = np.roll(a, -dj, axis=1)  # column j + dj (azimuth wraps)
        if di:
            out = np.concatenate([out[di:], np.full_like(out[:di], fill)]) if di > 0 else \
                np.concatenate([np.full_like(out[di:], fill), out[:di]])
        return out

    def tangent(di, dj):
        fwd, bwd = shifted(img, di, dj, np.nan), shifted(img, -di, -dj, np.nan)
        f_ok, b_ok = np.isfinite(fwd[..., 0]), np.isfinite(bwd[..., 0])
        t = np.where((f_ok & b_ok)[..., None], fwd - bwd,
                     np.where(f_ok[..., None], fwd - img, np.where(b_ok[..., None], img - bwd, np.nan)))
        return t

    n = np.cross(tangent(0, 1), tangent(1, 0))
    norm = _norm3(n)
    has_normal = ok & np.isfinite(norm) & (norm > 1e-9)
    n = np.where(has_normal[..., None], n / np.where(has_normal, norm, 1.0)[..., None], 0.0)
    reach = np.zeros((H, W))
    worst = np.zeros((H, W))
    count = np.zeros((H, W), np.int64)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == dj == 0:
                continue
            nb = shifted(img, di, dj, np.nan)
            nb_ok = np.isfinite(nb[..., 0]) & ok
            diff = np.where(nb_ok[..., None], nb - img, 0.0)
            reach = np.maximum(reach, _norm3(diff))
            worst = np.maximum(worst, np.abs(_dot3(diff, n)))
            count += nb_ok
    rng_img = np.where(ok, _norm3(np.where(ok[..., None], img, 0.0)), 0.0)
    planar = has_normal & (count >= 4) & (worst <= plane_tol_m + plane_tol_per_range * rng_img)
    cells = np.zeros((H, W, 8), np.float32)
    cells[..., :3] = np.where(ok[..., None], img, 0.0)
    cells[..., 3:6] = np.where(planar[..., None], n, 0.0)
    cells[..., 6] = reach
    cells[..., 7] = np.where(planar, 2, np.where(ok, 1, 0))
    return cells


def range_images(clouds: list[np.ndarray], layout: RingLayout) -> RangeImages:
    """The :class:`~dynslam_jax.log.RangeImages` of every cloud (``range_image``)."""
    cells = np.stack([range_image(c, layout) for c in clouds]) if clouds else \
        np.zeros((0, len(layout.elevations_rad), layout.columns, 8), np.float32)
    return RangeImages(cells, np.asarray(layout.elevations_rad, np.float64))


def point_labels(points: np.ndarray, players: np.ndarray, labels: np.ndarray, *, margin_m: float = 0.0,
                 level: np.ndarray | None = None, player_level: np.ndarray | None = None) -> np.ndarray:
    """(m,) int8 label of each point of one cloud (m, 3) from the players' (``players`` (n, 3),
    sensor frame, with ``labels`` (n,); players with label -1 are not used): dynamic where the
    nearest dynamic player is at most ``margin_m`` farther than the nearest static one (0: the
    nearest player's label). Players are sparse (a 1,024 of a street's 14,000 points): a
    walker's head or legs are often nearer a floor or wall player than one of its own, and the
    margin gives them the mover's label. ``level`` (m,) bool marks the points on a level plane
    (a floor, a ceiling: :func:`level_points`); they keep their nearest player's label, so that
    the floor round a walker's feet stays static, and with ``player_level`` (n,) bool (the
    players on a level plane) the label of the nearest level player within
    :data:`LEVEL_PLAYER_M` (a walker's foot is often the nearest player to the floor around it).
    -1 for every point where no player has a label."""
    from scipy.spatial import cKDTree

    keep = labels >= 0
    out = np.full(len(points), -1, np.int8)
    if not keep.any() or not len(points):
        return out
    pts, q, lab = np.asarray(points, np.float64), np.asarray(players, np.float64)[keep], labels[keep]
    dyn = lab == 1
    d_near, j = cKDTree(q).query(pts)
    out[:] = lab[j]
    if margin_m <= 0.0 or dyn.all() or not dyn.any():
        return out
    # A point whose nearest player j (at d_near) is static can have a dynamic player within
    # d_near + margin only if j has one within 2 d_near + margin (the triangle inequality):
    # only those points are looked up among the dynamic players.
    dynamic = cKDTree(q[dyn])
    to_dynamic = dynamic.query(q)[0]
    cand = ~dyn[j] & (to_dynamic[j] <= 2.0 * d_near + margin_m)
    if level is not None:
        cand &= ~np.asarray(level, bool)
    if cand.any():
        d_dynamic = dynamic.query(pts[cand])[0]
        out[cand] = (d_dynamic <= d_near[cand] + margin_m).astype(np.int8)
    if level is not None and player_level is not None:
        on_level = np.asarray(level, bool)
        lev_players = np.asarray(player_level, bool)[keep]
        if on_level.any() and lev_players.any():
            d_level, jl = cKDTree(q[lev_players]).query(pts[on_level], distance_upper_bound=LEVEL_PLAYER_M)
            near = np.isfinite(d_level)
            out[np.nonzero(on_level)[0][near]] = lab[lev_players][jl[near]]
    return out


#: metres: a point on a level plane takes the label of the nearest player on a level plane this near
#: (else its nearest player's); measured at this one value on compare_3d's training seeds
LEVEL_PLAYER_M = 1.0
#: a cell's plane is level (a floor, a ceiling) where its normal is within this of the sensor's
#: vertical (|n_z| in the sensor frame; about 26 degrees: a lidar mounted level, on a ramp)
LEVEL_NORMAL_Z = 0.9


def level_points(points: np.ndarray, cells: np.ndarray, layout: RingLayout) -> np.ndarray:
    """(m,) bool: the points of one cloud whose range-image cell (``cells`` (H, W, 8), its
    :func:`range_image`) is a plane whose normal is within :data:`LEVEL_NORMAL_Z` of vertical."""
    cell = cells[_rows_of(points, layout.elevations_rad), _columns_of(points, layout.columns)]
    return (cell[:, 7] > 1.5) & (np.abs(cell[:, 5]) > LEVEL_NORMAL_Z)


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
    images: bool = True,
    sampling: str = "voxel",
) -> CloudLog:
    """The :class:`CloudLog` of clouds as read: each cloud voxel-downsampled to ``n_players``
    players and ``match_factor * n_players`` association candidates (:func:`scan_points`,
    seeded by the cloud's index among its topic's messages, so reading a file twice gives the
    same points); the recording's poses, or KISS-ICP poses on the full clouds where it has no
    odometry (``icp_voxel_m`` its voxel size, 0 for its default); with ``images``, the full
    clouds as :class:`~dynslam_jax.log.RangeImages` for the projective association;
    ``sampling``: how the players are drawn (:func:`scan_points`)."""
    if messages.poses is not None:
        poses, pose_source = messages.poses, messages.pose_source
    else:
        poses = kiss_icp_poses(messages.clouds, max_range_m=max_range_m, min_range_m=min_range_m, voxel_m=icp_voxel_m)
        pose_source = "kiss-icp"
    pts, valid = zip(*(scan_points(c, n_players, match_factor, seed=int(i), sampling=sampling)
                       for c, i in zip(messages.clouds, messages.ordinals)))
    images = range_images(messages.clouds, ring_layout(messages.clouds, messages.rings)) if images else None
    return CloudLog(
        points_m=np.stack(pts), valid=np.stack(valid), poses=poses, stamps=messages.stamps,
        n_players=n_players, pose_source=pose_source, source=messages.source, images=images,
    )

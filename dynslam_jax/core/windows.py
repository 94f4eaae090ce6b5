"""Which scans form each window, and their poses relative to the reference scan (numpy).

Relative poses are computed here in float64 so that float32 inside the compiled program only
ever sees coordinates of the size of the sensor's range, not of the odometry frame.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import ConfigError, InputError
from ..log import LaserLog

#: Window placements :func:`window_indices` accepts (``Params.window_placement``).
PLACEMENTS = ("forward", "centered", "past")

__all__ = [
    "PLACEMENTS", "window_back", "WindowBatch", "MapBatch", "gather_map_windows", "turn_per_scan", "PointWindowBatch", "window_indices", "relative_poses", "path_length",
    "gather_windows", "gather_point_windows", "CloudWindowBatch", "gather_cloud_windows",
]


def window_indices(n_scans: int, window: int, placement: str = "forward") -> tuple[np.ndarray, np.ndarray]:
    """Reference scan and its ``window`` companion scans, for every scan of a log.

    ``placement='forward'`` (the paper): scan ``k`` is compared with ``k+1 .. k+t`` when those
    exist; each of the last ``t`` scans is compared with the other scans of the log's last
    ``t+1`` (a backward window). ``'centered'``: with the other scans of the block of ``t+1``
    consecutive scans centred on ``k`` (shifted to fit at the log's ends), so the window
    looks as far back as ahead. ``'past'`` (causal, for streaming): with ``k-t .. k-1`` when
    those exist; each of the first ``t`` scans is compared with the other scans of the log's
    first ``t+1`` (as 'forward' does at the log's end). Either way every scan is a reference
    exactly once and every window has exactly ``t`` companions.

    Returns:
      ref: (n_scans,) int64, ``arange(n_scans)``.
      nbr: (n_scans, window) int64 companion scan indices.

    Raises:
      InputError: if the log has fewer than ``window + 1`` scans.
    """
    if n_scans < window + 1:
        raise InputError(
            f"a window of {window} scans needs at least {window + 1} scans, the log has {n_scans}"
        )
    if placement not in PLACEMENTS:
        raise ConfigError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
    ref = np.arange(n_scans)
    back = window_back(window, placement)
    start = np.clip(ref - back, 0, n_scans - 1 - window)  # first scan of the t+1 block
    block = start[:, None] + np.arange(window + 1)[None, :]  # (n, t+1), contains k
    keep = block != ref[:, None]
    nbr = block[keep].reshape(n_scans, window)
    return ref, nbr


def window_back(window: int, placement: str) -> int:
    """Companions of scan ``k`` before it, away from the log's ends: 0 ('forward'), ``t // 2``
    ('centered'), ``t`` ('past'). A window then needs the scans up to ``k + t - back``."""
    return {"forward": 0, "centered": window // 2, "past": window}[placement]


def path_length(poses: np.ndarray) -> np.ndarray:
    """(n_scans,) float64 cumulative distance travelled along the poses' positions, metres."""
    steps = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def relative_poses(poses: np.ndarray, ref: np.ndarray, nbr: np.ndarray) -> np.ndarray:
    """Pose of each companion scan in its reference scan's frame.

    Args:
      poses: (n_scans, 3) float64 (x_m, y_m, theta_rad).
      ref: (W,) reference indices; nbr: (W, t) companion indices.

    Returns:
      (W, t, 3) float64 (dx_m, dy_m, dtheta_rad), dtheta wrapped to (-pi, pi].
    """
    p_ref = poses[ref][:, None, :]
    p_nbr = poses[nbr]
    dxy = p_nbr[..., :2] - p_ref[..., :2]
    c, s = np.cos(p_ref[..., 2]), np.sin(p_ref[..., 2])
    dx = c * dxy[..., 0] + s * dxy[..., 1]
    dy = -s * dxy[..., 0] + c * dxy[..., 1]
    dth = np.angle(np.exp(1j * (p_nbr[..., 2] - p_ref[..., 2])))
    return np.stack([dx, dy, dth], axis=-1)


class WindowBatch(NamedTuple):
    """A batch of C windows of t companion scans and B beams, ready for the compiled program."""

    ranges_ref: np.ndarray  # (C, B) float32 metres
    valid_ref: np.ndarray  # (C, B) bool
    ranges_nbr: np.ndarray  # (C, t, B) float32 metres
    valid_nbr: np.ndarray  # (C, t, B) bool
    rel_pose: np.ndarray  # (C, t, 3) float32 (dx_m, dy_m, dtheta_rad) in the reference frame
    travelled_m: np.ndarray  # (C, t) float32 distance travelled between reference and companion


def gather_windows(
    log: LaserLog, ref: np.ndarray, nbr: np.ndarray, *, pad_to: int | None = None
) -> WindowBatch:
    """Gather the arrays of windows ``ref``/``nbr``, padded with empty windows to ``pad_to``.

    Padding windows have no valid beam, so they have no players and label nothing.
    """
    cum = path_length(log.laser_poses)
    rel = relative_poses(log.laser_poses, ref, nbr)
    batch = WindowBatch(
        ranges_ref=log.ranges_m[ref],
        valid_ref=log.valid[ref],
        ranges_nbr=log.ranges_m[nbr],
        valid_nbr=log.valid[nbr],
        rel_pose=rel.astype(np.float32),
        travelled_m=np.abs(cum[nbr] - cum[ref][:, None]).astype(np.float32),
    )
    n = len(ref)
    if pad_to is not None and pad_to > n:
        extra = pad_to - n

        def pad(a: np.ndarray) -> np.ndarray:
            return np.concatenate([a, np.zeros((extra,) + a.shape[1:], a.dtype)])

        batch = WindowBatch(*(pad(a) for a in batch))
    return batch


class MapBatch(NamedTuple):
    """A batch of C scans with M long-horizon companions each (the map labels' windows)."""

    ranges_ref: np.ndarray  # (C, B) float32 metres
    valid_ref: np.ndarray  # (C, B) bool
    ranges_nbr: np.ndarray  # (C, M, B) float32 metres
    valid_nbr: np.ndarray  # (C, M, B) bool
    rel_pose: np.ndarray  # (C, M, 3) float32 companion laser poses in the scan's frame
    present: np.ndarray  # (C, M) bool: the companion exists
    motion: np.ndarray  # (C, B) float32: the scan's window labels, 1 dynamic (moving within its window)
    turn_ref: np.ndarray  # (C,) float32 radians the scan's laser turns per scan (a skewed sweep's distortion)
    turn_nbr: np.ndarray  # (C, M) float32 the same of each companion


def turn_per_scan(poses: np.ndarray) -> np.ndarray:
    """(n_scans,) |rotation| of the laser between consecutive scans, radians, the mean of the
    steps before and after each scan (a scan taken while turning is skewed by its sweep)."""
    step = np.abs(np.angle(np.exp(1j * np.diff(poses[:, 2])))) if len(poses) > 1 else np.zeros(0)
    before = np.concatenate([step[:1], step]) if len(step) else np.zeros(len(poses))
    after = np.concatenate([step, step[-1:]]) if len(step) else np.zeros(len(poses))
    return 0.5 * (before + after)


def gather_map_windows(log: LaserLog, ref: np.ndarray, nbr: np.ndarray, labels: np.ndarray, *,
                       pad_to: int | None = None, turn: np.ndarray | None = None) -> MapBatch:
    """The arrays of scans ``ref`` (C,) and their long-horizon companions ``nbr`` (C, M) (-1:
    none), on ``log``'s poses (the map poses), with their window ``labels`` (n_scans, B);
    padded with empty scans to ``pad_to``. ``turn``: :func:`turn_per_scan` of the log (computed
    here if not given)."""
    present = nbr >= 0
    safe = np.where(present, nbr, ref[:, None])
    turn = turn_per_scan(log.laser_poses) if turn is None else turn
    batch = MapBatch(
        ranges_ref=log.ranges_m[ref],
        valid_ref=log.valid[ref],
        ranges_nbr=log.ranges_m[safe],
        valid_nbr=log.valid[safe] & present[..., None],
        rel_pose=relative_poses(log.laser_poses, ref, safe).astype(np.float32),
        present=present,
        motion=(labels[ref] == 1).astype(np.float32),
        turn_ref=turn[ref].astype(np.float32),
        turn_nbr=turn[safe].astype(np.float32),
    )
    n = len(ref)
    if pad_to is not None and pad_to > n:
        batch = MapBatch(*(np.concatenate([a, np.zeros((pad_to - n,) + a.shape[1:], a.dtype)]) for a in batch))
    return batch


def _travelled_3d(poses: np.ndarray, ref: np.ndarray, nbr: np.ndarray) -> np.ndarray:
    """(W, t) float32 distance travelled along sensor poses (S, 4, 4) between each reference
    scan ``ref`` (W,) and its companions ``nbr`` (W, t), metres (:func:`path_length` in 3D)."""
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1))])
    return np.abs(cum[nbr] - cum[ref][:, None]).astype(np.float32)


class PointWindowBatch(NamedTuple):
    """A batch of C windows of 3D points: N players per reference scan, t companions of M points."""

    q: np.ndarray  # (C, N, 3) float32 reference players in the reference sensor frame, metres
    q_valid: np.ndarray  # (C, N) bool
    p: np.ndarray  # (C, t, M, 3) float32 companion points in the reference frame, metres
    p_valid: np.ndarray  # (C, t, M) bool
    travelled_m: np.ndarray  # (C, t) float32 distance travelled between reference and companion


def gather_point_windows(
    points: np.ndarray, valid: np.ndarray, poses: np.ndarray, n_players: int,
    ref: np.ndarray, nbr: np.ndarray, *, pad_to: int | None = None,
) -> PointWindowBatch:
    """Gather windows of a point-cloud log, companions moved into the reference frame.

    Args:
      points: (S, M, 3) float32 points in each scan's sensor frame; the first ``n_players`` of
        each scan are its players. valid: (S, M) bool.
      poses: (S, 4, 4) float64 sensor poses in the odometry frame.
      ref: (W,) reference indices; nbr: (W, t) companion indices.
      pad_to: pad with empty windows (no valid point) to this many.
    The rigid motions are applied in float64 (as :func:`relative_poses` does in 2D), so the
    float32 points the compiled program sees are sensor-sized.
    """
    rel = np.linalg.inv(poses[ref])[:, None] @ poses[nbr]  # (W, t, 4, 4)
    p = np.einsum("wtij,wtmj->wtmi", rel[..., :3, :3], points[nbr].astype(np.float64)) + rel[:, :, None, :3, 3]
    batch = PointWindowBatch(
        q=points[ref, :n_players],
        q_valid=valid[ref, :n_players],
        p=p.astype(np.float32),
        p_valid=valid[nbr],
        travelled_m=_travelled_3d(poses, ref, nbr),
    )
    n = len(ref)
    if pad_to is not None and pad_to > n:
        extra = pad_to - n
        batch = PointWindowBatch(*(np.concatenate([a, np.zeros((extra,) + a.shape[1:], a.dtype)]) for a in batch))
    return batch


class CloudWindowBatch(NamedTuple):
    """A batch of C 3D windows for the projective association: N players per reference scan,
    t companions given as scans of a slab of range images (:func:`gather_cloud_windows`)."""

    q: np.ndarray  # (C, N, 3) float32 reference players in the reference sensor frame, metres
    q_valid: np.ndarray  # (C, N) bool
    scans: np.ndarray  # (C, t) int32 index of each companion in the slab
    rel: np.ndarray  # (C, t, 4, 4) float32 transform from the reference frame to the companion's
    travelled_m: np.ndarray  # (C, t) float32 distance travelled between reference and companion


def gather_cloud_windows(
    points: np.ndarray, valid: np.ndarray, poses: np.ndarray, cells: np.ndarray, n_players: int,
    ref: np.ndarray, nbr: np.ndarray, *, pad_to: int, slab_scans: int,
) -> tuple[CloudWindowBatch, np.ndarray]:
    """Windows ``ref`` (W,) with companions ``nbr`` (W, t) of a cloud log, and the slab of the
    range images they read: ``slab_scans`` consecutive scans from the first companion (padded
    with empty images), flattened to (slab_scans * H * W, 8).

    Args:
      points, valid: (S, M, 3), (S, M) the log's points; the first ``n_players`` are players.
      poses: (S, 4, 4) float64 sensor poses; cells: (S, H, W, 8) range images.
      pad_to: pad with empty windows to this many (>= W).
    The transforms are formed in float64 (as :func:`relative_poses` does in 2D).
    """
    lo = int(nbr.min())
    span = int(nbr.max()) + 1 - lo
    if span > slab_scans:
        raise ConfigError(f"windows span {span} scans, more than the slab's {slab_scans}")
    rel = np.linalg.inv(poses[nbr]) @ poses[ref][:, None]  # (W, t, 4, 4): reference -> companion
    batch = CloudWindowBatch(
        q=points[ref, :n_players],
        q_valid=valid[ref, :n_players],
        scans=(nbr - lo).astype(np.int32),
        rel=rel.astype(np.float32),
        travelled_m=_travelled_3d(poses, ref, nbr),
    )
    n = len(ref)
    if pad_to > n:
        batch = CloudWindowBatch(*(np.concatenate([a, np.zeros((pad_to - n,) + a.shape[1:], a.dtype)]) for a in batch))
    slab = np.zeros((slab_scans,) + cells.shape[1:], np.float32)
    slab[:span] = cells[lo:lo + span]
    return batch, slab.reshape(-1, cells.shape[-1])

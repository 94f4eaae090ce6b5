"""Label-free evidence from a whole log: pseudo-labels from what other scans see (numpy).

A real log has no labels, but it holds evidence of its own. A beam endpoint on a person who
walked on leaves a cell that later (and earlier) scans *see through*: their beams pass through
the cell and hit something behind it. An endpoint on a wall is *hit again and again* by the
scans that look that way. Far enough apart in time (``min_gap_s`` .. ``max_gap_s``, so that the
scans are not the ones a classifier's window compares, and the robot has moved), the two are
nearly independent of the classifier's own evidence.

:func:`pseudo_labels` puts every scan in one frame by the given poses (ICP over all beams, for
a real log: :func:`icp_poses`), marks for every scan the grid cells its beams cross (stopping
``stop_m`` short of the return) and the cells around its returns, and counts, for each
endpoint within ``near_m`` of the robot, the distinct scans in its time range that crossed its
cell (*through*) and that returned within one cell of it (*hits*):

* pseudo-dynamic (1): through >= ``min_through`` and hits <= ``max_ratio`` * through;
* pseudo-static (0): hits >= ``min_hits`` and through <= ``max_ratio`` * hits;
* unknown (-1): anything else (seen too rarely, or both), beyond ``near_m``, or no return.

A person who stands still for the whole span, a door that opens once, glass and grazing
walls fool it; how far it can be trusted is measured on simulated scenes, where the truth is
known (``experiments/real_logs.py``; docs/real_logs.md).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .log import LaserLog

__all__ = [
    "EvidenceParams", "Evidence", "pseudo_labels", "cross_labels", "every_other", "icp_poses", "near_mask", "EvidenceScores", "evidence_scores",
    "turn_rates", "turn_bias", "isolated_share", "depth_jumps",
]


class EvidenceParams(NamedTuple):
    """Settings of :func:`pseudo_labels` (metres, seconds or stamp units)."""

    cell_m: float = 0.1  # side of a grid cell
    near_m: float = 8.0  # endpoints farther than this from the laser are not labelled
    max_ray_m: float = 15.0  # returns farther than this neither clear nor hit
    stop_m: float = 0.2  # a beam clears cells up to this much short of its return
    min_gap_s: float = 5.0  # other scans at least this far in time ...
    max_gap_s: float = 60.0  # ... and at most this far count
    min_through: int = 2  # scans that must see through a cell for pseudo-dynamic
    min_hits: int = 3  # scans that must hit near a cell for pseudo-static
    max_ratio: float = 0.2  # the other count may be at most this share of the deciding one


class Evidence(NamedTuple):
    """What :func:`pseudo_labels` returns."""

    labels: np.ndarray  # (n_scans, n_beams) int8: 1 pseudo-dynamic, 0 pseudo-static, -1 unknown
    through: np.ndarray  # (n_scans, n_beams) int32 scans in the time range that crossed the cell
    hits: np.ndarray  # (n_scans, n_beams) int32 scans in the time range that hit within a cell
    near: np.ndarray  # (n_scans, n_beams) bool valid returns within near_m


def every_other(log: LaserLog, first: int) -> LaserLog:
    """Scans ``first``, ``first`` + 2, ... of ``log`` as a log of their own (a half of it)."""
    import dataclasses

    s = slice(first, None, 2)
    return dataclasses.replace(log, ranges_m=log.ranges_m[s], valid=log.valid[s], laser_poses=log.laser_poses[s],
                               stamps=log.stamps[s], source=f"{log.source} (scans {first}, {first + 2}, ...)")


def near_mask(log: LaserLog, near_m: float) -> np.ndarray:
    """(n_scans, n_beams) bool: valid returns within ``near_m`` of the laser."""
    return log.valid & (log.ranges_m.astype(np.float64) <= near_m)


def icp_poses(log: LaserLog, params=None) -> np.ndarray:
    """(n_scans, 3) laser poses from scan-to-map ICP over every return (the mapper's numpy ICP)."""
    from .mapping.odometry import numpy_icp_odometry

    return numpy_icp_odometry(log, log.valid, params).poses


def _cells(xy: np.ndarray, origin: np.ndarray, cell: float, width: int) -> np.ndarray:
    ij = np.floor((xy - origin) / cell).astype(np.int64)
    return ij[..., 1] * width + ij[..., 0]


def _keys(cells: np.ndarray, scans: np.ndarray, n_scans: int) -> np.ndarray:
    return np.unique(cells * n_scans + scans)


def _count(keys: np.ndarray, cells: np.ndarray, lo: np.ndarray, hi: np.ndarray, n_scans: int) -> np.ndarray:
    """Distinct scans j in [lo, hi) with (cell, j) in keys, per query."""
    base = cells * n_scans
    return (np.searchsorted(keys, base + hi) - np.searchsorted(keys, base + lo)).astype(np.int32)


class _Rays(NamedTuple):
    """The cells a log's beams cross and hit, as sorted (cell * n + scan) keys (:func:`_rays`)."""

    through: np.ndarray
    hits: np.ndarray
    origin: np.ndarray
    width: int
    n: int  # the key's scan stride (the scans of the log the rays came from)


def _geometry(log: LaserLog, poses: np.ndarray, s: EvidenceParams):
    r = log.ranges_m.astype(np.float64)
    ret = log.valid & (r <= s.max_ray_m)
    ang = poses[:, 2:3] + log.beam_angles_rad[None, :]
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (n, b, 2)
    ends = poses[:, None, :2] + np.where(ret, r, 0.0)[..., None] * dirs
    return r, ret, dirs, ends


def _rays(log: LaserLog, poses: np.ndarray, s: EvidenceParams, origin: np.ndarray, width: int, chunk_scans: int) -> _Rays:
    """Every scan's crossed cells (samples every half cell up to ``stop_m`` short of each return)
    and the cells around its returns, on the grid of ``origin`` and ``width``."""
    n = log.n_scans
    r, ret, dirs, ends = _geometry(log, poses, s)
    step = 0.5 * s.cell_m
    through_keys, hit_keys = [], []
    offsets = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)], np.float64) * s.cell_m
    for start in range(0, n, chunk_scans):
        stop = min(start + chunk_scans, n)
        k = np.arange(start, stop)
        reach = np.where(ret[k], r[k] - s.stop_m, 0.0)
        m = int(np.ceil(max(float(reach.max()), 0.0) / step)) + 1
        t = np.arange(m) * step  # (m,)
        use = t[None, None, :] < reach[..., None]  # (c, b, m)
        xy = poses[k, None, None, :2] + t[None, None, :, None] * dirs[k][:, :, None, :]
        scan_of = np.broadcast_to(k[:, None, None], use.shape)
        through_keys.append(_keys(_cells(xy[use], origin, s.cell_m, width), scan_of[use], n))
        e = ends[k][ret[k]]  # (h, 2)
        js = np.broadcast_to(k[:, None], ret[k].shape)[ret[k]]
        around = (e[:, None, :] + offsets[None]).reshape(-1, 2)
        hit_keys.append(_keys(_cells(around, origin, s.cell_m, width), np.repeat(js, len(offsets)), n))
    return _Rays(np.unique(np.concatenate(through_keys)), np.unique(np.concatenate(hit_keys)), origin, width, n)


def _grid(parts, s: EvidenceParams) -> tuple[np.ndarray, int]:
    """The grid's origin and width covering the laser positions and endpoints of (log, poses) parts."""
    pts = []
    for log, poses in parts:
        _, ret, _, ends = _geometry(log, poses, s)
        pts += [poses[:, :2], ends[ret]]
    pts = np.concatenate(pts)
    origin = pts.min(axis=0) - 2 * s.cell_m
    return origin, int(np.ceil((pts.max(axis=0)[0] - origin[0]) / s.cell_m)) + 3


def _judge(log: LaserLog, poses: np.ndarray, rays: _Rays, ray_stamps: np.ndarray, s: EvidenceParams) -> Evidence:
    """Pseudo-labels of ``log``'s near endpoints from ``rays`` (scans stamped ``ray_stamps``) in
    the time ranges min_gap_s .. max_gap_s before and after each endpoint's scan."""
    n, b = log.n_scans, log.n_beams
    r, _, _, ends = _geometry(log, poses, s)
    near = log.valid & (r <= s.near_m)
    qk, qi = np.nonzero(near)
    qc = _cells(ends[qk, qi], rays.origin, s.cell_m, rays.width)
    t_q = log.stamps[qk]
    lo1 = np.searchsorted(ray_stamps, t_q - s.max_gap_s, side="left")
    hi1 = np.searchsorted(ray_stamps, t_q - s.min_gap_s, side="right")
    lo2 = np.searchsorted(ray_stamps, t_q + s.min_gap_s, side="left")
    hi2 = np.searchsorted(ray_stamps, t_q + s.max_gap_s, side="right")
    thr = _count(rays.through, qc, lo1, hi1, rays.n) + _count(rays.through, qc, lo2, hi2, rays.n)
    hit = _count(rays.hits, qc, lo1, hi1, rays.n) + _count(rays.hits, qc, lo2, hi2, rays.n)
    lab = np.full(len(qk), -1, np.int8)
    dyn = (thr >= s.min_through) & (hit <= s.max_ratio * thr)
    sta = (hit >= s.min_hits) & (thr <= s.max_ratio * hit)
    lab[dyn] = 1
    lab[sta & ~dyn] = 0
    labels = np.full((n, b), -1, np.int8)
    through = np.zeros((n, b), np.int32)
    hits = np.zeros((n, b), np.int32)
    labels[qk, qi], through[qk, qi], hits[qk, qi] = lab, thr, hit
    return Evidence(labels, through, hits, near)


def pseudo_labels(log: LaserLog, poses: np.ndarray | None = None, settings: EvidenceParams = EvidenceParams(),
                  *, chunk_scans: int = 64) -> Evidence:
    """Pseudo-labels of every beam of ``log`` seen from ``poses`` (default: the log's laser poses).

    Args:
      log: the scans; stamps give the time ranges (seconds, or stamp units).
      poses: (n_scans, 3) laser poses in one frame, e.g. :func:`icp_poses`.
      settings: :class:`EvidenceParams`.
      chunk_scans: scans whose rays are sampled at once (bounds memory).
    """
    poses = log.laser_poses if poses is None else np.asarray(poses, np.float64)
    origin, width = _grid([(log, poses)], settings)
    rays = _rays(log, poses, settings, origin, width, chunk_scans)
    return _judge(log, poses, rays, log.stamps, settings)


def cross_labels(log: LaserLog, poses: np.ndarray, other: LaserLog, other_poses: np.ndarray,
                 settings: EvidenceParams = EvidenceParams(), *, chunk_scans: int = 64) -> Evidence:
    """Pseudo-labels of the beams of ``log`` from the scans of ``other`` only (both in one frame:
    ``poses``, ``other_poses``), as :func:`pseudo_labels` forms them: e.g. the even scans of a log
    judged by the odd ones, evidence that a labelling of the even scans never saw."""
    poses, other_poses = np.asarray(poses, np.float64), np.asarray(other_poses, np.float64)
    origin, width = _grid([(log, poses), (other, other_poses)], settings)
    rays = _rays(other, other_poses, settings, origin, width, chunk_scans)
    return _judge(log, poses, rays, other.stamps, settings)


# ------------------------------------------------------------------------------ label-free scores


class EvidenceScores(NamedTuple):
    """How a labelling of a real log agrees with its pseudo-labels, and label-free symptoms."""

    pseudo_sa: float  # pseudo-static near beams labelled static / pseudo-static near beams
    pseudo_da: float  # pseudo-dynamic near beams labelled dynamic / pseudo-dynamic near beams
    pseudo_aa: float  # sqrt(pseudo_sa * pseudo_da)
    dynamic_confirmed: float  # near beams labelled dynamic that are pseudo-dynamic / near beams labelled dynamic
    dynamic_share: float  # valid beams labelled dynamic / valid beams
    turn_bias: float  # dynamic share in the fastest-turning tenth of the scans / in the rest
    turn_bias_static: float  # the same for pseudo-static beams labelled dynamic (errors while turning)
    turn_bias_log: float  # the same for the pseudo-dynamic beams (how much more the log moves while turning)
    turn_bias_recall: float  # pseudo-dynamic beams labelled dynamic: share in the fastest-turning tenth / in the
    #   rest (1: movers are caught as well while turning; with turn_bias_static ~1 the labels' turn
    #   bias is then the log's own)
    moving_share: float  # pseudo-dynamic near beams that moved within their own window (``moved``), the
    #   most a window-based labelling can catch (nan if ``moved`` was not given)
    isolated_share: float  # dynamic beams with no dynamic neighbour beam / dynamic beams
    jump_share: float  # near dynamic beams at a depth jump (:func:`depth_jumps`) / near dynamic beams
    jump_share_static: float  # the same for the near static beams
    median_range_dynamic_m: float
    median_range_static_m: float
    n_pseudo_dynamic: int
    n_pseudo_static: int
    n_dynamic_near: int


def turn_rates(log: LaserLog, half_span: int = 2) -> np.ndarray:
    """(n_scans,) |rotation rate| of the laser poses over +-half_span scans (rad per stamp unit)."""
    n = log.n_scans
    th = np.unwrap(log.laser_poses[:, 2])
    k = np.arange(n)
    a, b = np.clip(k - half_span, 0, n - 1), np.clip(k + half_span, 0, n - 1)
    return np.abs(th[b] - th[a]) / np.maximum(log.stamps[b] - log.stamps[a], 1e-12)


def turn_bias(log: LaserLog, labels: np.ndarray, share: float = 0.1) -> float:
    """Dynamic share (of valid beams) in the ``share`` of scans that turn fastest, divided by
    the dynamic share in the other scans (1: labels do not depend on turning)."""
    rate = turn_rates(log)
    fast = rate >= np.quantile(rate, 1.0 - share)
    dyn = labels == 1
    valid = labels >= 0
    a = dyn[fast].sum() / max(valid[fast].sum(), 1)
    b = dyn[~fast].sum() / max(valid[~fast].sum(), 1)
    return float(a / b) if b > 0 else float("nan")


def isolated_share(labels: np.ndarray) -> float:
    """Share of the dynamic beams whose neighbouring beams (i - 1, i + 1) are both not dynamic."""
    dyn = labels == 1
    left = np.zeros_like(dyn)
    right = np.zeros_like(dyn)
    left[:, 1:] = dyn[:, :-1]
    right[:, :-1] = dyn[:, 1:]
    iso = dyn & ~left & ~right
    return float(iso.sum() / dyn.sum()) if dyn.any() else float("nan")


def depth_jumps(log: LaserLog, tol_m: float = 0.1, tol_per_m: float = 0.05) -> np.ndarray:
    """(n_scans, n_beams) bool: valid beams at a depth jump, whose range differs from a
    neighbouring beam's (i - 1 or i + 1; a neighbour with no return counts as a jump) by more
    than ``tol_m + tol_per_m * range`` -- object edges, thin objects, and mixed pixels."""
    r = np.where(log.valid, log.ranges_m.astype(np.float64), np.nan)
    tol = tol_m + tol_per_m * np.nan_to_num(r)
    out = np.zeros(r.shape, bool)
    for a, b in ((slice(1, None), slice(None, -1)), (slice(None, -1), slice(1, None))):
        out[:, a] |= ~(np.abs(r[:, b] - r[:, a]) <= tol[:, a])  # nan (no return) compares False
    return out & log.valid


def _fast_over_rest(log: LaserLog, hit: np.ndarray, among: np.ndarray, share: float = 0.1) -> float:
    """(share of ``among`` that is ``hit`` in the fastest-turning scans) / (... in the rest)."""
    rate = turn_rates(log)
    fast = rate >= np.quantile(rate, 1.0 - share)
    a = (hit & among)[fast].sum() / max(among[fast].sum(), 1)
    b = (hit & among)[~fast].sum() / max(among[~fast].sum(), 1)
    return float(a / b) if b > 0 else float("nan")


def evidence_scores(log: LaserLog, labels: np.ndarray, ev: Evidence, moved: np.ndarray | None = None
                    ) -> EvidenceScores:
    """Scores of ``labels`` (n_scans, n_beams) against the pseudo-labels ``ev`` of the same log.

    Besides the turn bias of the labels, three that tell errors from movers: the turn bias of
    the *errors* (pseudo-static beams labelled dynamic), of the *catches* (pseudo-dynamic beams
    labelled dynamic, as a share of them) and of the log itself (its pseudo-dynamic beams among
    the near ones): a robot may really meet more people while it turns.

    ``moved`` (n_scans, n_beams) bool, optional: beams whose own window shows motion (e.g.
    :func:`dynslam_jax.pipeline.window_evidence` above ``init_threshold``); the share of the
    pseudo-dynamic beams among them bounds the pseudo-DA of any labelling by those windows."""
    near = ev.near
    dyn = labels == 1
    pd, ps = ev.labels == 1, ev.labels == 0
    sa = float((~dyn[ps]).mean()) if ps.any() else float("nan")
    da = float(dyn[pd].mean()) if pd.any() else float("nan")
    dn = dyn & near
    r = log.ranges_m.astype(np.float64)
    stat = (labels == 0) & log.valid
    jumps = depth_jumps(log)
    return EvidenceScores(
        pseudo_sa=sa, pseudo_da=da, pseudo_aa=float(np.sqrt(sa * da)),
        dynamic_confirmed=float(pd[dn].mean()) if dn.any() else float("nan"),
        dynamic_share=float(dyn.sum() / max(log.valid.sum(), 1)),
        turn_bias=turn_bias(log, labels), turn_bias_static=_fast_over_rest(log, dyn, ps),
        turn_bias_log=_fast_over_rest(log, pd, near), turn_bias_recall=_fast_over_rest(log, dyn, pd),
        moving_share=float(moved[pd & near].mean()) if moved is not None and (pd & near).any() else float("nan"),
        isolated_share=isolated_share(labels),
        jump_share=float(jumps[dn].mean()) if dn.any() else float("nan"),
        jump_share_static=float(jumps[stat & near].mean()) if (stat & near).any() else float("nan"),
        median_range_dynamic_m=float(np.median(r[dyn])) if dyn.any() else float("nan"),
        median_range_static_m=float(np.median(r[stat])) if stat.any() else float("nan"),
        n_pseudo_dynamic=int(pd.sum()), n_pseudo_static=int(ps.sum()), n_dynamic_near=int(dn.sum()),
    )

"""The whole log at once: keyframes, poses that agree across revisits, and each scan's
long-horizon companions (numpy on the host; the alignments are one vmapped JAX call per batch).

The classifier's window compares scan k with its neighbours in time, on poses that chain
consecutive alignments (:func:`dynslam_jax.poses.refine_poses`). Such poses drift: on the real
logs two scans 2-10 m of travel apart disagree by 4-38 cm and 0.8-7 deg (robotdata1, run_1). The
map labels ask what *other times* of the log saw where a beam ended, so they compare scans far
apart in time, and need poses that agree there. :func:`map_poses` makes them:

1. **Keyframes** (:func:`keyframes`): a scan every ``map_keyframe_m`` travelled or
   ``map_keyframe_rad`` turned (the companions of step 5 add one every ``map_keyframe_s``, so that
   a robot standing still still compares a scan with other times).
2. **A pose graph** over the keyframes: each consecutive pair joined by the chained increment
   (weakly: it sums many scan-to-scan errors), and pairs that see the same place -- at gaps of
   1, 2, 4, then 8, 16, then 32 keyframes, each level aligned from the poses the finer levels
   corrected, then any pair within ``map_loop_m`` of each other (a revisit) -- joined by their own
   alignment (robust point-to-line ICP, :func:`dynslam_jax.poses.align_pairs`, with a wider search
   than the consecutive one), kept where at least ``MIN_INLIERS`` of the points then lie within
   ``INLIER_M`` of the other scan's surface.
3. **Solved** after each level, linearly, headings first and then positions given the headings
   (the classic linear approximation of pose-graph SLAM; two rounds), by scipy's sparse least
   squares.
4. Every other scan keeps its chained offset from the keyframes on either side, the two
   corrections blended by its place between them.

:func:`long_companions` then picks, for every scan, up to ``map_companions`` keyframes (by motion,
and one every ``map_keyframe_s``) that can see what it sees (at least :data:`MIN_VIEW` of a sample
of its endpoints inside their field of view and range), spread over the whole log by
farthest-point sampling in time: first the candidate farthest in time from the scan (another
visit), then each time the one farthest from the scan and the picks so far.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from .core.windows import path_length
from .log import LaserLog
from .se2 import between, compose, wrap_angle

__all__ = ["MapPoses", "keyframes", "map_poses", "companion_keyframes", "long_companions", "cloud_companions",
           "with_poses", "INLIER_M", "MIN_INLIERS"]

INLIER_M = 0.05  #: a point within this of the other scan's surface is an inlier of an alignment
MIN_INLIERS = 0.3  #: an alignment edge is kept when at least this share of the visible points are inliers
#: Keyframe gaps aligned before the revisits are looked for, level by level (the graph is solved
#: after each level, and the next starts from its poses).
GAP_LEVELS = ((1, 2, 4), (8, 16), (32,))
MIN_OVERLAP = 0.5  #: two keyframes are aligned when each has this share of the other's sampled endpoints in view
MAX_EDGE_CORRECTION = (1.0, 0.35)  #: an alignment moving its start more than this (m, rad) is refused
SAMPLE_BEAMS = 12  #: endpoints of a scan sampled to judge which keyframes see them
MIN_VIEW = 0.25  #: a keyframe is a long-horizon companion of a scan when it has this share of the scan's samples in view


class MapPoses(NamedTuple):
    """What :func:`map_poses` returns."""

    poses: np.ndarray  # (n_scans, 3) laser poses that agree across revisits (x_m, y_m, theta_rad)
    keyframes: np.ndarray  # (K,) scan indices of the keyframes, increasing
    edges: np.ndarray  # (E, 2) keyframe indices (into ``keyframes``) joined by an accepted alignment
    inliers: np.ndarray  # (E,) inlier share of each accepted alignment


def keyframes(poses: np.ndarray, stamps: np.ndarray, *, step_m: float, step_rad: float, step_s: float) -> np.ndarray:
    """(K,) scan indices: the first scan, then every scan that has travelled ``step_m``, turned
    ``step_rad`` or waited ``step_s`` (stamp units) since the last keyframe; the last scan too."""
    cum = path_length(poses)
    turn = np.concatenate([[0.0], np.cumsum(np.abs(wrap_angle(np.diff(poses[:, 2]))))])
    out = [0]
    for k in range(1, len(poses)):  # a scalar loop over scans, host-side and O(n): cheap
        j = out[-1]
        if cum[k] - cum[j] >= step_m or turn[k] - turn[j] >= step_rad or stamps[k] - stamps[j] >= step_s:
            out.append(k)
    if out[-1] != len(poses) - 1:
        out.append(len(poses) - 1)
    return np.asarray(out, np.int64)


def _solve_graph(poses: np.ndarray, i: np.ndarray, j: np.ndarray, rel: np.ndarray, w_rot: np.ndarray,
                 w_pos: np.ndarray, rounds: int = 2) -> np.ndarray:
    """Poses (K, 3) minimising sum_e w (pose_j - pose_i - rel_e)^2, headings first then positions
    (linear least squares each, pose 0 held; the sparse normal equations factorised once),
    starting from ``poses``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import factorized

    k = len(poses)
    out = poses.copy()
    e = np.arange(len(i))
    # an anchor row holding keyframe 0
    rows = np.concatenate([e, e, [len(i)]])
    cols = np.concatenate([j, i, [0]])

    def normal(weights):
        """The factorised normal equations of the weighted differences (and the anchor)."""
        sw = np.sqrt(weights)
        A = coo_matrix((np.concatenate([sw, -sw, [1e3]]), (rows, cols)), shape=(len(i) + 1, k)).tocsc()
        return A, factorized((A.T @ A).tocsc())

    A_rot, solve_rot = normal(w_rot)
    A_pos, solve_pos = normal(w_pos)
    sw_rot, sw_pos = np.sqrt(w_rot), np.sqrt(w_pos)
    for _ in range(rounds):
        # headings: theta_j - theta_i = rel_theta (as a correction of the current estimate)
        r = wrap_angle(rel[:, 2] - (out[j, 2] - out[i, 2]))
        out[:, 2] = out[:, 2] + solve_rot(A_rot.T @ np.concatenate([sw_rot * r, [0.0]]))
        # positions: p_j - p_i = R(theta_i) rel_xy
        c, s = np.cos(out[i, 2]), np.sin(out[i, 2])
        dxy = np.stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]], axis=1)
        for d in range(2):
            out[:, d] = solve_pos(A_pos.T @ np.concatenate([sw_pos * dxy[:, d], [1e3 * poses[0, d]]]))
    return out


def _samples(log: LaserLog, poses: np.ndarray, scans: np.ndarray, reach_m: float):
    """A few endpoints of each of ``scans`` in the world frame of ``poses`` ((m, S, 2)) and which
    are returns within ``reach_m`` ((m, S))."""
    beams = np.linspace(0, log.n_beams - 1, SAMPLE_BEAMS).round().astype(np.int64)
    r = log.ranges_m[scans][:, beams].astype(np.float64)
    ok = log.valid[scans][:, beams] & (r <= reach_m)
    r = np.where(ok, r, 0.0)  # no-return beams may hold any range (+inf in ROS logs)
    ang = poses[scans, 2:3] + log.beam_angles_rad[beams][None, :]
    world = poses[scans, None, :2] + r[..., None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    return world, ok


def _seen_share(world: np.ndarray, ok: np.ndarray, pose: np.ndarray, fov: tuple[float, float], reach_m: float):
    """Share of the sampled endpoints ``world`` (..., S, 2) (``ok`` (..., S)) that a laser at
    ``pose`` (..., 3) has in its field of view ``fov`` (radians) and within ``reach_m``."""
    d = world - pose[..., None, :2]
    c, s = np.cos(pose[..., 2])[..., None], np.sin(pose[..., 2])[..., None]
    lx, ly = c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]
    bearing = np.arctan2(ly, lx)
    seen = (np.hypot(lx, ly) <= reach_m) & (bearing >= fov[0]) & (bearing <= fov[1]) & ok
    return seen.sum(axis=-1) / np.maximum(ok.sum(axis=-1), 1)


def _overlap(log: LaserLog, poses: np.ndarray, a: np.ndarray, b: np.ndarray, reach_m: float) -> np.ndarray:
    """(m,) how much scans a and b see of each other's surroundings: the smaller of the shares of
    each one's sampled endpoints that the other has in view."""
    fov = (float(log.beam_angles_rad.min()), float(log.beam_angles_rad.max()))
    wa, oa = _samples(log, poses, a, reach_m)
    wb, ob = _samples(log, poses, b, reach_m)
    return np.minimum(_seen_share(wa, oa, poses[b], fov, reach_m), _seen_share(wb, ob, poses[a], fov, reach_m))


def _candidate_pairs(log: LaserLog, poses: np.ndarray, kf: np.ndarray, kf_poses: np.ndarray, reach_m: float,
                     min_gap: int, view_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Keyframe pairs (a < b, b - a >= min_gap) within ``reach_m`` of each other that see the same
    surroundings (:data:`MIN_OVERLAP`), whichever way they face."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(kf_poses[:, :2]).query_pairs(reach_m, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    a, b = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
    keep = b - a >= min_gap
    a, b = a[keep], b[keep]
    keep = _overlap(log, poses, kf[a], kf[b], view_m) >= MIN_OVERLAP
    return a[keep], b[keep]


def _thin(a: np.ndarray, b: np.ndarray, per_keyframe: int) -> tuple[np.ndarray, np.ndarray]:
    """At most ``per_keyframe`` pairs per later keyframe b, those farthest back in time first
    (they close the longest loops)."""
    order = np.lexsort((a, b))
    a, b = a[order], b[order]
    first = np.searchsorted(b, b, side="left")
    rank = np.arange(len(b)) - first
    keep = rank < per_keyframe
    return a[keep], b[keep]


def map_poses(log: LaserLog, params) -> MapPoses:
    """Laser poses of ``log`` (whose poses are the classifier's, e.g. ``prepare_log``'s) that
    agree across the whole log (see the module docstring)."""
    from .poses import align_pairs

    chain = log.laser_poses
    # keyframes of the graph by motion only: a robot standing still adds no drift to correct
    kf = keyframes(chain, log.stamps, step_m=params.map_keyframe_m, step_rad=params.map_keyframe_rad,
                   step_s=np.inf)
    K = len(kf)
    if K < 3:
        return MapPoses(chain.copy(), kf, np.zeros((0, 2), np.int64), np.zeros(0))
    kp = chain[kf]
    # consecutive keyframes: the chained increment, trusted in proportion to its shortness
    cum = path_length(chain)
    seq_i = np.arange(K - 1)
    seq_j = seq_i + 1
    seq_rel = between(kp[seq_i], kp[seq_j])
    travel = cum[kf[seq_j]] - cum[kf[seq_i]] + np.abs(seq_rel[:, 2])
    seq_w = 1.0 / (0.02 + 0.1 * travel) ** 2

    def aligned_edges(a, b, current):
        if len(a) == 0:
            return np.zeros((0, 3)), np.zeros(0, bool), np.zeros(0)
        init = between(current[a], current[b])
        rel, share = align_pairs(log, kf[a], kf[b], init, params)
        corr = rel - init
        corr[:, 2] = wrap_angle(corr[:, 2])
        ok = (np.all(np.isfinite(rel), axis=1) & (share >= MIN_INLIERS)
              & (np.hypot(corr[:, 0], corr[:, 1]) <= MAX_EDGE_CORRECTION[0])
              & (np.abs(corr[:, 2]) <= MAX_EDGE_CORRECTION[1]))
        return rel, ok, share

    ei, ej, erel, eshare = [], [], [], []

    def solve():
        i = np.concatenate([seq_i] + ei)
        j = np.concatenate([seq_j] + ej)
        r = np.concatenate([seq_rel] + erel)
        w = np.concatenate([seq_w] + [np.full(len(x), 1.0 / 0.02**2) for x in ei])
        return _solve_graph(kp, i, j, r, w, w)

    # 1. keyframes 1, 2, 4, ... apart where the two see the same place, aligned from the poses of
    #    the graph solved so far (coarser gaps start from poses the finer ones corrected)
    current = kp
    for level in GAP_LEVELS:
        ga, gb = [], []
        for g in level:
            a = np.arange(0, max(K - g, 0))
            b = a + g
            near = np.hypot(*(current[b, :2] - current[a, :2]).T) <= params.map_loop_m
            a, b = a[near], b[near]
            seen = _overlap(log, _spread(chain, kf, current), kf[a], kf[b], params.map_reach_m) >= MIN_OVERLAP
            ga.append(a[seen]), gb.append(b[seen])
        ga, gb = np.concatenate(ga), np.concatenate(gb)
        rel, ok, share = aligned_edges(ga, gb, current)
        ei.append(ga[ok]), ej.append(gb[ok]), erel.append(rel[ok]), eshare.append(share[ok])
        current = solve()
    # 2. revisits: pairs close in the corrected poses, farther apart than the largest gap
    la, lb = _candidate_pairs(log, _spread(chain, kf, current), kf, current, params.map_loop_m,
                              max(max(level) for level in GAP_LEVELS) + 1, params.map_reach_m)
    la, lb = _thin(la, lb, params.map_loop_edges)
    if len(la):
        rel, ok, share = aligned_edges(la, lb, current)
        ei.append(la[ok]), ej.append(lb[ok]), erel.append(rel[ok]), eshare.append(share[ok])
        current = solve()
    out = _spread(chain, kf, current)
    edges = np.stack([np.concatenate(ei), np.concatenate(ej)], axis=1) if ei else np.zeros((0, 2), np.int64)
    return MapPoses(out, kf, edges.astype(np.int64), np.concatenate(eshare))


def _spread(chain: np.ndarray, kf: np.ndarray, kf_new: np.ndarray) -> np.ndarray:
    """Poses of every scan: each keyframe's corrected pose, and for the scans between two
    keyframes their chained offsets from both, blended by position between them."""
    n = len(chain)
    k = np.arange(n)
    nxt = np.clip(np.searchsorted(kf, k, side="left"), 0, len(kf) - 1)
    prv = np.clip(np.searchsorted(kf, k, side="right") - 1, 0, len(kf) - 1)
    from_prev = compose(kf_new[prv], between(chain[kf[prv]], chain))
    from_next = compose(kf_new[nxt], between(chain[kf[nxt]], chain))
    span = np.maximum(kf[nxt] - kf[prv], 1)
    w = np.where(nxt == prv, 0.0, (k - kf[prv]) / span)[:, None]
    out = (1 - w) * from_prev + w * from_next
    out[:, 2] = from_prev[:, 2] + w[:, 0] * wrap_angle(from_next[:, 2] - from_prev[:, 2])
    return out


def companion_keyframes(log: LaserLog, poses: np.ndarray, params) -> np.ndarray:
    """(K,) the scans other scans may be compared with over the whole log: a keyframe every
    ``map_keyframe_m``, ``map_keyframe_rad`` or ``map_keyframe_s``."""
    return keyframes(poses, log.stamps, step_m=params.map_keyframe_m, step_rad=params.map_keyframe_rad,
                     step_s=params.map_keyframe_s)


def long_companions(log: LaserLog, poses: np.ndarray, params, *, chunk: int = 256) -> np.ndarray:
    """(n_scans, map_companions) int64 keyframe scan indices each scan is compared with over the
    whole log, in time order (-1: none, last), by the module docstring's rule. ``poses``:
    :func:`map_poses`'s."""
    kf = companion_keyframes(log, poses, params)
    n, m = log.n_scans, params.map_companions
    fov = (float(log.beam_angles_rad.min()), float(log.beam_angles_rad.max()))
    world, ok = _samples(log, poses, np.arange(n), params.map_reach_m)
    kpose = poses[kf]
    # a keyframe farther than twice the reach from the scan sees none of its samples (within reach of both)
    far2 = (2.0 * params.map_reach_m) ** 2
    out = np.full((n, m), -1, np.int64)
    chunk = max(8, min(chunk, int(4e6 // max(len(kf) * SAMPLE_BEAMS, 1))))  # bounded temporaries
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        d2 = np.sum((poses[start:stop, None, :2] - kpose[None, :, :2]) ** 2, axis=-1)  # (C, K)
        ci, ki = np.nonzero(d2 <= far2)
        score = np.zeros(d2.shape)
        score[ci, ki] = _seen_share(world[start + ci], ok[start + ci], kpose[ki], fov, params.map_reach_m)
        own = kf[None, :] == np.arange(start, stop)[:, None]
        cand = (score >= MIN_VIEW) & ~own
        picks = _farthest_in_time(cand, log.stamps[kf], log.stamps[start:stop], m)
        out[start:stop] = np.where(picks >= 0, kf[np.maximum(picks, 0)], -1)
    return _in_time_order(out, log.stamps)


def _farthest_in_time(cand: np.ndarray, t_cand: np.ndarray, t_rows: np.ndarray, m: int) -> np.ndarray:
    """(C, m) indices into the candidates (-1: none left) picked for each of C scans by
    farthest-point sampling in time: each pick the candidate (``cand`` (C, K) bool, at times
    ``t_cand`` (K,)) farthest in time from the scan itself (``t_rows`` (C,)) and from the picks
    so far -- the other visits first, then the gaps between them. ``cand`` is consumed."""
    out = np.full((len(t_rows), m), -1, np.int64)
    t = t_cand[None, :]
    gap = np.abs(t - t_rows[:, None])
    rows = np.arange(len(t_rows))
    for g in range(m):
        key = np.where(cand, gap, -1.0)
        best = key.argmax(axis=1)
        has = key[rows, best] >= 0
        out[:, g] = np.where(has, best, -1)
        cand[rows[has], best[has]] = False
        gap = np.where(has[:, None], np.minimum(gap, np.abs(t - t_cand[best][:, None])), gap)
    return out


def _in_time_order(out: np.ndarray, stamps: np.ndarray) -> np.ndarray:
    """Each row of scan indices ``out`` (-1 padding) in time order, the missing ones last (the map
    evidence reads the companions as a time series)."""
    when = np.where(out >= 0, stamps[np.maximum(out, 0)], np.inf)
    return np.take_along_axis(out, np.argsort(when, axis=1, kind="stable"), axis=1)


def cloud_companions(points: np.ndarray, valid: np.ndarray, poses: np.ndarray, stamps: np.ndarray, params, *,
                     chunk: int = 256) -> np.ndarray:
    """(n_scans, map_companions) int64 scans each scan of a cloud log is compared with for its
    map labels, in time order (-1: none, last): scans outside its window (more than
    ``window // 2`` scans away) that have :data:`MIN_VIEW` of a sample of its players within
    ``map_reach_m``, spread over the whole log by farthest-point sampling in time (the other
    visits first, then the gaps between them), as :func:`long_companions` picks keyframes.

    Args:
      points, valid: (n_scans, n, 3) players in their sensor frames and (n_scans, n) validity.
      poses: (n_scans, 4, 4) sensor poses (the classifier's); stamps (n_scans,) seconds.
    """
    n, m = len(poses), params.map_companions
    out = np.full((n, m), -1, np.int64)
    if n == 0 or m == 0:
        return out
    # a sample of each scan's players in the world frame: the first valid ones of a fixed stride
    take = np.linspace(0, points.shape[1] - 1, min(points.shape[1], 4 * SAMPLE_BEAMS)).astype(np.int64)
    world = np.einsum("kij,ksj->ksi", poses[:, :3, :3], points[:, take].astype(np.float64)) + poses[:, None, :3, 3]
    ok = valid[:, take]
    pos = poses[:, :3, 3]
    reach2 = params.map_reach_m ** 2
    half = params.window // 2
    chunk = max(1, min(chunk, int(2e7 // (n * len(take)))))  # bounded temporaries (C, n, samples)
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        rows = np.arange(start, stop)
        # share of scan k's samples within reach of scan j's sensor: (C, n)
        d2 = np.sum((world[start:stop, None, :, :] - pos[None, :, None, :]) ** 2, axis=-1)  # (C, n, S)
        seen = ((d2 <= reach2) & ok[start:stop, None, :]).sum(axis=-1) / np.maximum(ok[start:stop].sum(axis=-1), 1)[:, None]
        cand = (seen >= MIN_VIEW) & (np.abs(np.arange(n)[None, :] - rows[:, None]) > half)
        out[start:stop] = _farthest_in_time(cand, stamps, stamps[rows], m)
    return _in_time_order(out, stamps)


def with_poses(log: LaserLog, poses: np.ndarray) -> LaserLog:
    """``log`` with ``poses`` as its laser poses."""
    return dataclasses.replace(log, laser_poses=poses)

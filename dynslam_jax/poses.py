"""Laser poses from the log's own scans: scan-to-scan refinement and the laser-odometry time offset.

The classifier compares scans put in one frame by the log's laser poses. On real robots those
poses are wheel odometry read at the laser's time stamp, and while the robot turns they are
wrong in ways the drift model of a simulator does not show: the stamp is late or jitters (the
CMU logs' scans are stamped 0.07 / 0.15 s apart in turn; at 1 rad/s, 65 ms is 3.7 deg, 0.3 m at
5 m), the wheels slip, the heading is misread. A wall then moves between two scans of one
window, and the classifier calls it dynamic.

* :func:`refine_poses` replaces each increment between consecutive scans by the one that aligns
  them: a few Gauss-Newton steps of robust point-to-line ICP (the projective matcher of
  :mod:`dynslam_jax.core.projective`, a Geman-McClure kernel so that movers do not pull the
  fit), started from the odometry increment. Directions the scene does not constrain (a
  corridor's length) keep the odometry, through the damping; an alignment that fails (too few
  matches, an implausible correction) keeps the odometry increment. The refined poses are
  the increments chained from the first pose: they drift like any odometry, which does not
  matter -- the classifier uses only poses relative to a window's reference scan.
* :func:`estimate_time_offset` finds the laser-odometry time offset tau (the scans were taken
  tau before their stamps) that best explains the aligned rotations between scans, from the
  pairs whose rotation rate changes (the only pairs that tell tau apart); :func:`apply_time_offset`
  reads the log's pose track at t - tau.

All of it is array code; the alignment of every consecutive pair of a log is one compiled,
vmapped call (in chunks).
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import executables, se2
from .core.features import endpoints
from .core.projective import align_companion, local_match, to_companion
from .core.windows import relative_poses
from .log import LaserLog

__all__ = [
    "PoseRefinement", "align_consecutive", "align_pairs", "refine_poses", "TimeOffset", "estimate_time_offset",
    "apply_time_offset", "interpolate_poses", "prepare_log",
]

#: Corrections larger than these are taken for failures of the alignment (the odometry stays).
MAX_CORRECTION_M = 0.5
MAX_CORRECTION_RAD = 0.35
# Consecutive pairs aligned per compiled call, for every log and the stream: one shape per
# beam count, so one compilation. XLA's CPU code gives a pair the same bits in any chunk of 32
# or more (fewer round differently: on robotdata1 the median pair by 4e-8 m, 10 of 712 pairs by
# more than 0.1 mm, none by more than 2 mm); calls of 32 were also the fastest on robotdata1
# (2-core machine, 712 pairs: 0.71-0.73 s for 32, 0.77-0.92 s for 64, 1.14-1.33 s for 128 and
# 1.34-1.38 s for 256, the earlier largest chunk; best of 5, a busy machine, one run).
MIN_CHUNK = 32


class PoseRefinement(NamedTuple):
    """What :func:`refine_poses` returns."""

    poses: np.ndarray  # (n_scans, 3) refined laser poses (x_m, y_m, theta_rad)
    increments: np.ndarray  # (n_scans - 1, 3) aligned increment of scan k+1 in scan k's frame
    odometry_increments: np.ndarray  # (n_scans - 1, 3) the log's increments
    aligned: np.ndarray  # (n_scans - 1,) bool: False where the odometry increment was kept


@partial(jax.jit, static_argnames=("iterations", "search_beams"))
def _align_batch(ranges_ref, valid_ref, ranges_nbr, valid_nbr, init, angles, kernel_m, gate_m, edge_max_m,
                 edge_per_range, occlusion_margin_m, *, iterations, search_beams):
    def one(r0, v0, r1, v1, p0):
        q = endpoints(r0, angles, jnp.zeros((3,), r0.dtype))
        return align_companion(q, v0, r1, v1, angles, p0, iterations=iterations, search_beams=search_beams,
                               edge_max_m=edge_max_m, occlusion_margin_m=occlusion_margin_m, kernel_m=kernel_m,
                               gate_m=gate_m, edge_per_range=edge_per_range)

    return jax.vmap(one)(ranges_ref, valid_ref, ranges_nbr, valid_nbr, init)


@partial(jax.jit, static_argnames=("iterations", "search_beams"))
def _align_checked(ranges_ref, valid_ref, ranges_nbr, valid_nbr, init, angles, kernel_m, gate_m, edge_max_m,
                   edge_per_range, occlusion_margin_m, inlier_m, *, iterations, search_beams):
    """:func:`_align_batch`, and the share of the reference's visible points within ``inlier_m``
    of the other scan's surface at the aligned pose."""
    def one(r0, v0, r1, v1, p0):
        q = endpoints(r0, angles, jnp.zeros((3,), r0.dtype))
        opts = dict(search_beams=search_beams, edge_max_m=edge_max_m, occlusion_margin_m=occlusion_margin_m,
                    edge_per_range=edge_per_range)
        pose = align_companion(q, v0, r1, v1, angles, p0, iterations=iterations, kernel_m=kernel_m, gate_m=gate_m,
                               **opts)
        mt = local_match(to_companion(jnp.where(v0[:, None], q, 0.0), pose), v0, jnp.where(v1, r1, 0.0), v1, angles,
                         **opts)
        seen = mt.visible & v0
        share = jnp.sum(seen & (mt.dist <= inlier_m)) / jnp.maximum(jnp.sum(seen), 1)
        return pose, share

    return jax.vmap(one)(ranges_ref, valid_ref, ranges_nbr, valid_nbr, init)


#: The search of the pair alignments (the map poses' graph edges).
PAIR_SEARCH_BEAMS = 3
PAIR_ITERATIONS = 8
# pairs per compiled call (padded): as for the consecutive pairs, 32 gives each pair the bits
# of 64 or 128 (robotdata1, 700 pairs; the map labels of robotdata1 and run_1 identical) and
# pads a short log's few pairs least
PAIR_CHUNK = MIN_CHUNK


def align_pairs(log: LaserLog, first: np.ndarray, second: np.ndarray, init: np.ndarray, params, *,
                inlier_m: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Aligned poses (m, 3) of scans ``second`` in the frames of scans ``first`` (m,), started
    from ``init`` (m, 3), and the share (m,) of each first scan's visible points within
    ``inlier_m`` of the second scan's surface after the alignment (the robust point-to-line ICP
    of the consecutive alignment: :data:`PAIR_SEARCH_BEAMS` beams either
    side, :data:`PAIR_ITERATIONS` steps), in calls of :data:`PAIR_CHUNK` pairs."""
    first, second = np.asarray(first, np.int64), np.asarray(second, np.int64)
    if len(first) == 0:
        return np.zeros((0, 3)), np.zeros(0)
    angles = np.asarray(log.beam_angles_rad, np.float32)
    chunk = PAIR_CHUNK  # one shape, one compilation
    f32 = np.float32
    poses, shares = [], []
    for start in range(0, len(first), chunk):
        part = np.arange(start, min(start + chunk, len(first)))
        sel = np.concatenate([part, np.full(chunk - len(part), part[-1])])
        a, b = first[sel], second[sel]
        pose, share = executables.call(
            _align_checked,
            log.ranges_m[a], log.valid[a], log.ranges_m[b], log.valid[b], init[sel].astype(f32), angles,
            f32(params.pose_kernel_m), f32(0.5), f32(params.edge_max_m), f32(params.edge_per_range),
            f32(params.occlusion_margin_m), f32(inlier_m), iterations=PAIR_ITERATIONS, search_beams=PAIR_SEARCH_BEAMS)
        poses.append(np.asarray(pose, np.float64)[: len(part)])
        shares.append(np.asarray(share, np.float64)[: len(part)])
    return np.concatenate(poses), np.concatenate(shares)


def align_consecutive(log: LaserLog, params, *, gap: int = 1, first: np.ndarray | None = None,
                      chunk: int = MIN_CHUNK) -> tuple[np.ndarray, np.ndarray]:
    """Aligned poses (m, 3) of scan k + gap in scan k's frame, for every k of ``first`` (default
    every scan that has a scan ``gap`` later), and the odometry's (same shape), float64.
    ``params``: :class:`~dynslam_jax.Params` (the ``pose_*`` fields and the projective
    matcher's). ``chunk``: pairs per compiled call (padded); the default gives every pair the
    bits it gets in any log; fewer (the stream's one pair) round differently (see MIN_CHUNK)."""
    first = np.arange(max(log.n_scans - gap, 0)) if first is None else np.asarray(first, np.int64)
    if len(first) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    odo = relative_poses(log.laser_poses, first, (first + gap)[:, None])[:, 0]
    angles = np.asarray(log.beam_angles_rad, np.float32)
    out = []
    f32 = np.float32
    for start in range(0, len(first), chunk):
        part = np.arange(start, min(start + chunk, len(first)))
        sel = np.concatenate([part, np.full(chunk - len(part), part[-1])])
        k = first[sel]
        res = executables.call(
            _align_batch,
            log.ranges_m[k], log.valid[k], log.ranges_m[k + gap], log.valid[k + gap], odo[sel].astype(f32),
            angles, f32(params.pose_kernel_m), f32(params.gate_radius_m), f32(params.edge_max_m),
            f32(params.edge_per_range), f32(params.occlusion_margin_m), iterations=params.pose_iterations,
            search_beams=params.search_beams)
        out.append(np.asarray(res, np.float64)[: len(part)])
    return np.concatenate(out), odo


def refine_poses(log: LaserLog, params) -> PoseRefinement:
    """Laser poses whose increments align consecutive scans (see the module docstring)."""
    aligned, odo = align_consecutive(log, params)
    corr = aligned - odo
    corr[:, 2] = np.angle(np.exp(1j * corr[:, 2]))
    ok = (np.all(np.isfinite(aligned), axis=1) & (np.hypot(corr[:, 0], corr[:, 1]) <= MAX_CORRECTION_M)
          & (np.abs(corr[:, 2]) <= MAX_CORRECTION_RAD))
    inc = np.where(ok[:, None], aligned, odo)
    poses = np.empty_like(log.laser_poses)
    poses[0] = log.laser_poses[0]
    for k in range(len(inc)):
        poses[k + 1] = se2.compose(poses[k], inc[k], wrap=False)
    return PoseRefinement(poses, inc, odo, ok)


# ------------------------------------------------------------------------------ time offset


class TimeOffset(NamedTuple):
    """What :func:`estimate_time_offset` returns."""

    offset_s: float  # tau: the scans were taken this long before their stamps (0 if not found)
    found: bool  # the rotations identify tau (enough pairs, a clear minimum inside the range)
    cost_at_zero: float  # mean clipped heading residual (rad) of the chosen pairs with tau = 0
    cost: float  # ... with tau = offset_s
    pairs: int  # pairs of scans used


def interpolate_poses(poses: np.ndarray, stamps: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(len(t), 3) poses read from a track (stamps, poses) at times t by linear interpolation
    (heading unwrapped; constant beyond the ends)."""
    th = np.unwrap(poses[:, 2])
    return np.stack([np.interp(t, stamps, poses[:, 0]), np.interp(t, stamps, poses[:, 1]),
                     np.interp(t, stamps, th)], axis=1)


def _heading_residual(log: LaserLog, pairs: np.ndarray, measured: np.ndarray, tau: float, clip: float) -> float:
    q = interpolate_poses(log.laser_poses, log.stamps, log.stamps - tau)
    pred = q[pairs[:, 1], 2] - q[pairs[:, 0], 2]
    res = np.angle(np.exp(1j * (measured - pred)))
    return float(np.mean(np.minimum(np.abs(res), clip)))


def estimate_time_offset(log: LaserLog, params, *, max_offset_s: float = 0.3, gap: int = 4,
                         max_pairs: int = 200, clip_rad: float = 0.05) -> TimeOffset:
    """The laser-odometry time offset tau that best explains the aligned rotations.

    With stamps t_k and odometry headings th(t), a scan taken at t_k - tau sees the rotation
    th(t_b - tau) - th(t_a - tau) between scans a and b. For a constant rotation rate tau
    changes nothing, so the ``max_pairs`` pairs (a, a + ``gap``) whose rate changes most are
    aligned (:func:`align_consecutive` with that gap) and tau is the grid point in
    [-max_offset_s, max_offset_s] (in units of the stamps) with the least mean clipped heading
    residual. ``found`` is False (and tau 0) when the log never changes its rotation rate
    (fewer than 20 usable pairs) or the minimum lies on the edge of the range.
    """
    n = log.n_scans
    none = TimeOffset(0.0, False, float("nan"), float("nan"), 0)
    if n <= gap + 4:
        return none
    t, th = log.stamps, np.unwrap(log.laser_poses[:, 2])
    k = np.arange(n)
    a, b = np.clip(k - 2, 0, n - 1), np.clip(k + 2, 0, n - 1)
    rate = (th[b] - th[a]) / np.maximum(t[b] - t[a], 1e-9)
    first = np.arange(n - gap)
    change = np.abs(rate[first + gap] - rate[first])
    order = first[np.argsort(-change)]
    order = order[change[order] > 0.05 * max(np.max(np.abs(rate)), 1e-9)][:max_pairs]
    if len(order) < 20:
        return none
    aligned, odo = align_consecutive(log, params, gap=gap, first=order)
    ok = np.all(np.isfinite(aligned), axis=1) & (np.abs(np.angle(np.exp(1j * (aligned[:, 2] - odo[:, 2]))))
                                                  <= MAX_CORRECTION_RAD)
    order, aligned = order[ok], aligned[ok]
    if len(order) < 20:
        return none
    pairs = np.stack([order, order + gap], axis=1)
    # the aligned heading of b in a's frame, unwrapped next to the odometry's
    measured = odo[ok, 2] + np.angle(np.exp(1j * (aligned[:, 2] - odo[ok, 2])))
    taus = np.linspace(-max_offset_s, max_offset_s, 121)
    costs = np.array([_heading_residual(log, pairs, measured, tau, clip_rad) for tau in taus])
    i = int(np.argmin(costs))
    zero = _heading_residual(log, pairs, measured, 0.0, clip_rad)
    if i in (0, len(taus) - 1):
        return TimeOffset(0.0, False, zero, zero, len(order))
    # refine on a finer grid around the minimum
    fine = np.linspace(taus[i - 1], taus[i + 1], 41)
    fc = np.array([_heading_residual(log, pairs, measured, tau, clip_rad) for tau in fine])
    j = int(np.argmin(fc))
    return TimeOffset(float(fine[j]), True, zero, float(fc[j]), len(order))


def apply_time_offset(log: LaserLog, offset_s: float) -> LaserLog:
    """The log with each scan's laser pose read from its own pose track at t - offset_s."""
    if offset_s == 0.0:
        return log
    poses = interpolate_poses(log.laser_poses, log.stamps, log.stamps - offset_s)
    return dataclasses.replace(log, laser_poses=poses)


def prepare_log(log: LaserLog, params) -> LaserLog:
    """The log with the poses the classifier should use: ``laser_time_offset_s`` applied (and the
    offset :func:`estimate_time_offset` finds, with ``find_time_offset``), then
    ``pose_refinement`` ('odometry': as they are; 'scan_to_scan': :func:`refine_poses`)."""
    log = apply_time_offset(log, float(params.laser_time_offset_s))
    if params.find_time_offset:
        found = estimate_time_offset(log, params)
        if found.found:
            log = apply_time_offset(log, found.offset_s)
    if params.pose_refinement == "scan_to_scan" and log.n_scans >= 2:
        log = dataclasses.replace(log, laser_poses=refine_poses(log, params).poses)
    return log

"""Scan-aware association: projective lookup, point-to-line distances, visibility, and an
in-window alignment that corrects the odometry (pure jnp; one window, vmap for batches).

The paper's displacement is the distance from a reference endpoint to its nearest endpoint in
a companion scan. On real scans that distance is dominated by things other than motion: beams
one degree apart sample a wall at grazing incidence tens of centimetres apart, odometry drifts
within the window, and points leave the field of view or hide behind something. This module
measures the displacement the way the scan geometry allows:

* **projective lookup**: a reference point is expressed in the companion's laser frame and
  compared only with the companion beams around its bearing (``search_beams`` either side);
* **point-to-line**: its distance is to the polyline through consecutive companion endpoints
  (edges no longer than ``edge_max_m``), not to the nearest sample;
* **visibility**: a companion that cannot see the point (outside its field of view, or a
  return clearly in front of it: occlusion) says nothing about it -- that companion is *not
  observed* for that player; one that looks through where the point was and finds nothing
  near is evidence of motion: the displacement saturates at the gate;
* **alignment**: before measuring, each companion's pose is refined by a few Gauss-Newton
  steps of robust point-to-line ICP against the reference scan (a Geman-McClure kernel, so
  that movers do not pull the fit), starting from odometry.

Everything keeps the landscape energy at the centre: the output is the same
:class:`~dynslam_jax.core.features.WindowFeatures`, with an ``observed`` mask.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..config import NumericParams
from ._materialise import materialise
from .features import WindowFeatures

__all__ = [
    "ProjectiveMatch", "WindowMatches", "to_companion", "own_endpoints", "local_match", "align_companion", "projective_matches",
    "match_features", "projective_features",
]


class ProjectiveMatch(NamedTuple):
    dist: jnp.ndarray  # (n,) metres to the companion's surface near the bearing (+inf: none)
    normal: jnp.ndarray  # (n, 2) unit normal of the closest segment (zeros for point matches)
    foot: jnp.ndarray  # (n, 2) closest point on the companion's surface, companion frame
    is_line: jnp.ndarray  # (n,) bool, the closest element is a segment
    visible: jnp.ndarray  # (n,) bool, inside the field of view and not occluded
    point_dist: jnp.ndarray  # (n,) metres to the nearest companion endpoint of the two beams either side of the
    #   bearing and their outer neighbours (+inf: none)
    beyond: jnp.ndarray  # (n,) metres the two beams either side of the bearing reach past the point (the
    #   shorter of the two; +inf where neither returns): > 0 where the companion sees past it


def to_companion(q: jnp.ndarray, pose: jnp.ndarray) -> jnp.ndarray:
    """Points q (n, 2) of the reference frame in the frame of a companion at ``pose`` (3,)."""
    # once per pose, not once per point (XLA would fuse the cosine into the per-point arithmetic)
    c, s = materialise(jnp.stack([jnp.cos(pose[2]), jnp.sin(pose[2])]))
    dx, dy = q[:, 0] - pose[0], q[:, 1] - pose[1]
    return jnp.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def local_match(
    qc: jnp.ndarray,
    q_valid: jnp.ndarray,
    ranges: jnp.ndarray,
    valid: jnp.ndarray,
    angles: jnp.ndarray,
    *,
    search_beams: int,
    edge_max_m,
    occlusion_margin_m,
    edge_per_range=0.0,
) -> ProjectiveMatch:
    """Match points qc (n, 2), given in a companion's laser frame, against that companion.

    Args:
      qc: (n, 2) points in the companion's frame; q_valid (n,) bool.
      ranges, valid: (m,) the companion scan; angles (m,) its beam angles, ascending and
        evenly spaced (checked by the pipeline).
      search_beams: K, beams examined on either side of the bearing (static).
      edge_max_m: longest edge between consecutive endpoints treated as one surface, plus
        ``edge_per_range`` times the mean range of its two endpoints.
      occlusion_margin_m: a return this much in front of the point means it is hidden.

    Vmapped (over companions, windows, parameter sets, in any nesting), it runs as one batch
    of rows: the mapped axes are folded into the rows of :func:`_match_rows` rather than
    turned into batched gathers (see there).
    """
    dtype = qc.dtype

    def row(v):
        return jnp.reshape(jnp.asarray(v, dtype), (1,))

    out = _rows_fn(search_beams)(qc[None], q_valid[None], ranges[None], valid[None], angles, row(edge_max_m),
                                 row(occlusion_margin_m), row(edge_per_range))
    return ProjectiveMatch(*(a[0] for a in out))


@functools.lru_cache(maxsize=None)
def _rows_fn(search_beams: int):
    """:func:`_match_rows` for one K, with a batching rule that folds a vmapped axis into the
    rows (so that nested vmaps end in one flat batch, whose gathers index one flat array)."""

    @jax.custom_batching.custom_vmap
    def rows(qc, q_valid, ranges, valid, angles, edge_max_m, occlusion_margin_m, edge_per_range):
        return _match_rows(qc, q_valid, ranges, valid, angles, edge_max_m, occlusion_margin_m, edge_per_range,
                           search_beams=search_beams)

    @rows.def_vmap
    def _(axis_size, in_batched, *args):
        if in_batched[4]:  # per-window beam angles: no flat form; map the rows function itself
            axes = tuple(0 if b else None for b in in_batched)
            out = jax.vmap(rows, in_axes=axes)(*args)
            return out, tuple(True for _ in out)
        n_rows = args[0].shape[1] if in_batched[0] else args[0].shape[0]  # qc: ([V,] R, n, 2)

        def fold(a, batched):
            a = a if batched else jnp.broadcast_to(a, (axis_size,) + a.shape)
            return a.reshape((axis_size * n_rows,) + a.shape[2:])

        flat = [a if k == 4 else fold(a, b) for k, (a, b) in enumerate(zip(args, in_batched))]
        out = rows(*flat)
        out = tuple(a.reshape((axis_size, n_rows) + a.shape[1:]) for a in out)
        return out, tuple(True for _ in out)

    return rows


def _match_rows(qc, q_valid, ranges, valid, angles, edge_max_m, occlusion_margin_m, edge_per_range, *,
                search_beams: int) -> tuple:
    """:func:`local_match` of R rows at once: qc (R, n, 2), q_valid (R, n), ranges and valid
    (R, m), angles (m,), the three lengths (R,). Returns the fields of ProjectiveMatch with a
    leading R.

    Candidates are the beams b-K-1 .. b+K+1 of each point's bearing b and the segments
    joining consecutive ones. The rows' endpoints are laid out in one flat array, each row
    padded by K+1 beams on either side (the edge beam repeated, no return), so a candidate is
    one gather from it at ``row * stride + b + k``, always in bounds: no clipping, and no
    batched gather (whose index arrays XLA builds per gather, with the index arithmetic).
    The running minimum stays on (R, n) arrays, which XLA vectorises; (n, candidates, 2)
    arrays with tiny minor axes run ~5x slower on CPU.

    (Where all the outputs are used -- the alignment -- XLA evaluates the candidates once per
    output. Choosing the closest element by its index and computing only its foot and normal
    evaluates them once, but XLA contracts the same arithmetic into fused multiply-adds
    differently there, and the refined poses of the real logs moved by up to 7 mm; so the
    running choice stays as it is.)
    """
    n_rows, m = ranges.shape
    dtype = qc.dtype
    K = search_beams
    pad = K + 1
    stride = m + 2 * pad
    # the companions' endpoints in their own frames (each beam's cosine computed once), each
    # row padded by its edge beam, whose range counts as no return there; the concatenation
    # also keeps the padded arrays materialised for the gathers (fused into them, the
    # endpoints would be recomputed for every candidate)
    p = own_endpoints(ranges, angles)  # (R, m, 2)
    r_in = jnp.where(valid, ranges.astype(dtype), jnp.inf)

    def padded(a, fill_lo, fill_hi):
        return jnp.concatenate([jnp.broadcast_to(fill_lo, (n_rows, pad)), a, jnp.broadcast_to(fill_hi, (n_rows, pad))],
                               axis=1).reshape(-1)

    x, y = p[..., 0], p[..., 1]
    inf = jnp.full((n_rows, 1), jnp.inf, dtype)
    xs, ys, rs = padded(x, x[:, :1], x[:, -1:]), padded(y, y[:, :1], y[:, -1:]), padded(r_in, inf, inf)

    qx, qy = qc[..., 0], qc[..., 1]
    rho = jnp.sqrt(qx * qx + qy * qy)
    bearing = jnp.arctan2(qc[..., 1], qc[..., 0])
    step = (angles[-1] - angles[0]) / max(m - 1, 1)
    pos = (bearing - angles[0]) / step  # fractional beam index of the bearing
    in_fov = (pos >= -0.5) & (pos <= m - 0.5)
    b = jnp.clip(jnp.floor(pos).astype(jnp.int32), 0, m - 1)
    first = b + (jnp.arange(n_rows, dtype=jnp.int32) * stride)[:, None]  # flat index of beam b - K - 1

    edge_max_m, edge_per_range = edge_max_m[:, None], edge_per_range[:, None]
    best = jnp.full(qx.shape, jnp.inf, dtype)
    best_pt = best
    zero = jnp.zeros(qx.shape, dtype)
    fx, fy, nx, ny = zero, zero, zero, zero
    is_line = jnp.zeros(qx.shape, bool)
    prev = None
    r_cols = {}
    for k, o in enumerate(range(-K - 1, K + 2)):
        j = first + k
        cx, cy, cr = (a.at[j].get(mode="promise_in_bounds") for a in (xs, ys, rs))
        r_cols[o] = cr
        ok = jnp.isfinite(cr)
        d2 = jnp.where(ok, (qx - cx) ** 2 + (qy - cy) ** 2, jnp.inf)  # the point itself
        d2_vertex = d2
        if -1 <= o <= 2:  # beams b - 1 .. b + 2: the two that bracket the bearing and one beyond each
            best_pt = jnp.minimum(best_pt, d2)
        take = d2 < best
        best, fx, fy = jnp.where(take, d2, best), jnp.where(take, cx, fx), jnp.where(take, cy, fy)
        nx, ny, is_line = jnp.where(take, 0.0, nx), jnp.where(take, 0.0, ny), is_line & ~take
        if prev is not None:  # the segment from the previous candidate to this one
            px, py, pr, pok, pd2 = prev
            ex, ey = cx - px, cy - py
            len2 = ex * ex + ey * ey
            longest = edge_max_m + edge_per_range * 0.5 * (pr + cr)
            seg_ok = pok & ok & (len2 <= longest * longest) & (len2 > 0)
            inv = jnp.where(seg_ok, 1.0 / jnp.where(seg_ok, len2, 1.0), 0.0)
            t = ((qx - px) * ex + (qy - py) * ey) * inv
            # A foot clamped to an end of the segment IS that endpoint, with the endpoint's own
            # distance: an exact tie, which the endpoint keeps (``take`` is strict), so the point
            # matches a vertex (not a line). Computed afresh, px + 1 * ex rounds apart from cx,
            # and the rounding decided vertex or line: the alignment's inliers then changed with
            # a pose moved by 1e-6 m (a third of a pair's points), and a pair aligned in a call
            # of 1 and of 32 pairs ended up to 9 mm apart.
            # (Clamped at 0 the foot px + 0 * ex is px already; only its distance is taken from
            # the endpoint, so that XLA's contraction of the two formulas cannot tell them apart.)
            lo, hi = t <= 0.0, t >= 1.0
            u = jnp.clip(t, 0.0, 1.0)
            sx = jnp.where(hi, cx, px + u * ex)
            sy = jnp.where(hi, cy, py + u * ey)
            d2 = jnp.where(seg_ok, jnp.where(lo, pd2, jnp.where(hi, d2_vertex, (qx - sx) ** 2 + (qy - sy) ** 2)),
                           jnp.inf)
            take = d2 < best
            norm = jnp.sqrt(jnp.where(seg_ok, len2, 1.0))
            best, fx, fy = jnp.where(take, d2, best), jnp.where(take, sx, fx), jnp.where(take, sy, fy)
            nx, ny = jnp.where(take, -ey / norm, nx), jnp.where(take, ex / norm, ny)
            is_line = is_line | take
        prev = (cx, cy, cr, ok, d2_vertex)
    foot = jnp.stack([fx, fy], axis=-1)
    normal = jnp.stack([nx, ny], axis=-1)
    # occlusion: the beam nearest in angle (b or b+1) returned clearly in front of the point
    # (b is floor(pos) clipped into the scan; the nearest beam is round(pos), clipped too, i.e. b or b + 1)
    nearest = jnp.clip(jnp.floor(pos + 0.5).astype(jnp.int32), 0, m - 1)
    r_near = jnp.where(nearest == b, r_cols[0], r_cols[1])
    occluded = r_near < rho - occlusion_margin_m[:, None]
    dist = jnp.where(q_valid, jnp.sqrt(best), jnp.inf)
    point_dist = jnp.where(q_valid, jnp.sqrt(best_pt), jnp.inf)
    beyond = jnp.minimum(r_cols[0], r_cols[1]) - rho  # beams b and b + 1 bracket the bearing
    return dist, normal, foot, is_line, q_valid & in_fov & ~occluded, point_dist, beyond


def own_endpoints(ranges: jnp.ndarray, angles: jnp.ndarray) -> jnp.ndarray:
    """(..., m, 2) endpoints of ranges (..., m) in their scan's own frame: ``endpoints(ranges,
    angles, 0)``, with the cosine and sine of each beam angle computed once, not per scan
    (vmapped, the angles are not batched)."""
    c, s = materialise(jnp.stack([jnp.cos(angles), jnp.sin(angles)]))
    lead = (1,) * (ranges.ndim - 1)
    return jnp.stack([ranges * c.reshape(lead + c.shape), ranges * s.reshape(lead + s.shape)], axis=-1)


def align_companion(
    q: jnp.ndarray,
    q_valid: jnp.ndarray,
    ranges: jnp.ndarray,
    valid: jnp.ndarray,
    angles: jnp.ndarray,
    pose0: jnp.ndarray,
    *,
    iterations: int,
    search_beams: int,
    edge_max_m,
    occlusion_margin_m,
    kernel_m,
    gate_m,
    edge_per_range=0.0,
) -> jnp.ndarray:
    """Refine a companion's pose (3,) in the reference frame by robust point-to-line ICP.

    Each step matches the reference points q (n, 2) projectively, weighs the point-to-line
    residuals with a Geman-McClure kernel of scale ``kernel_m`` (matches beyond ``gate_m``
    are dropped), and solves the damped 3x3 normal equations for a small correction of the
    companion's pose. Directions the scene does not constrain (a featureless corridor) keep
    the odometry, thanks to the damping.
    """

    # Beams without a return may hold any range (inf in ROS logs, a sentinel in text logs):
    # zeroed, every term below is finite, so a zero weight drops a point (no inf * 0 = NaN).
    q = jnp.where(q_valid[:, None], q, 0.0)
    ranges = jnp.where(valid, ranges, 0.0)

    def step(pose, _):
        qc = to_companion(q, pose)
        mt = local_match(qc, q_valid, ranges, valid, angles, search_beams=search_beams,
                         edge_max_m=edge_max_m, occlusion_margin_m=occlusion_margin_m,
                         edge_per_range=edge_per_range)
        use = mt.is_line & mt.visible & (mt.dist <= gate_m)
        r = jnp.sum(mt.normal * (qc - mt.foot), axis=-1)  # signed point-to-line residual
        w = jnp.where(use, 1.0 / (1.0 + (r / kernel_m) ** 2) ** 2, 0.0)  # 0 drops a point (all finite)
        # qc moves with the companion pose: qc = R(-th)(q - t). Perturbing the pose by
        # (dx, dy, dth) in the companion's own frame moves qc by -(dx, dy) - dth * perp(qc),
        # perp(qc) = (-qc_y, qc_x): the residual's Jacobian has the columns below.
        nx, ny = mt.normal[:, 0], mt.normal[:, 1]
        cols = [-nx, -ny, -(ny * qc[:, 0] - nx * qc[:, 1])]
        # H = J' W J and g = J' W r as explicit sums over the points: as an einsum (a
        # dot_general of a 3 x n by an n x 3 matrix per pair) XLA's CPU code ran the whole
        # step 1.6x slower.
        wc = [w * c for c in cols]
        H = jnp.stack([jnp.stack([jnp.sum(wc[i] * cols[j]) for j in range(3)]) for i in range(3)])
        g = jnp.stack([jnp.sum(wc[i] * r) for i in range(3)])
        damp = 1e-3 * (jnp.trace(H) / 3.0) + 1e-6
        delta = -jnp.linalg.solve(H + damp * jnp.eye(3, dtype=H.dtype), g)
        # compose: new companion pose = pose (+) delta (delta in the companion frame)
        c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
        new = pose + jnp.stack([c * delta[0] - s * delta[1], s * delta[0] + c * delta[1], delta[2]])
        ok = jnp.all(jnp.isfinite(new)) & (jnp.sum(w) > 3.0)
        return jnp.where(ok, new, pose), None

    pose, _ = jax.lax.scan(step, pose0, None, length=iterations)
    return pose


class WindowMatches(NamedTuple):
    """The parameter-free part of one window's projective association (the tuner caches it)."""

    dist: jnp.ndarray  # (t, n) metres from each reference point to each companion's surface (+inf: none)
    observed: jnp.ndarray  # (t, n) bool: the companion can see the point (field of view, occlusion)
    turned: jnp.ndarray  # (t,) |rotation| of each companion relative to the reference, radians
    points: jnp.ndarray  # (n, 2) reference endpoints in the reference frame, metres


def projective_matches(
    ranges_ref: jnp.ndarray,
    valid_ref: jnp.ndarray,
    ranges_nbr: jnp.ndarray,
    valid_nbr: jnp.ndarray,
    rel_pose: jnp.ndarray,
    angles_rad: jnp.ndarray,
    num: NumericParams,
    *,
    search_beams: int,
    align_iterations: int,
) -> WindowMatches:
    """The association of one 2D window: distances and visibility (arguments as
    :func:`projective_features`)."""
    q = own_endpoints(ranges_ref, angles_rad)  # (n, 2)
    opts = dict(search_beams=search_beams, edge_max_m=num.edge_max_m, occlusion_margin_m=num.occlusion_margin_m,
                edge_per_range=num.edge_per_range)
    if align_iterations > 0:
        align = jax.vmap(
            lambda r, v, p0: align_companion(q, valid_ref, r, v, angles_rad, p0, iterations=align_iterations,
                                             kernel_m=num.align_kernel_m, gate_m=num.gate_radius_m, **opts)
        )
        rel_pose = align(ranges_nbr, valid_nbr, rel_pose)

    def match(r, v, pose):
        return local_match(to_companion(q, pose), valid_ref, r, v, angles_rad, **opts)

    mt = jax.vmap(match)(ranges_nbr, valid_nbr, rel_pose)  # fields (t, n, ...)
    return WindowMatches(mt.dist, mt.visible, jnp.abs(rel_pose[:, 2]), q)


def match_features(m: WindowMatches, valid_ref: jnp.ndarray, travelled_m: jnp.ndarray, num: NumericParams
                   ) -> WindowFeatures:
    """Features of one window from its :class:`WindowMatches` (differentiable in the numeric
    parameters gate_radius_m, delta*, sigma_min, propensity_cap almost everywhere).

    d_i^a = min(dist, gate) / delta_ia for the companions that observe player i, with
    delta_ia = delta0 + delta_per_m * travelled_a + (delta_per_range + delta_per_turn *
    |turned_a|) * range_i. Sizes and propensities use only observed companions (a pair: those
    observing both); a valid beam observed by fewer than ``min_observed`` companions is not a
    player.
    """
    q, observed = m.points, m.observed
    rng = jnp.sqrt(jnp.sum(q * q, axis=-1))
    delta = ((num.delta0_m + num.delta_per_m * travelled_m)[:, None]
             + (num.delta_per_range + num.delta_per_turn * m.turned[:, None]) * rng[None, :])
    # No match within the gate where the companion could see the point: it has gone; its
    # displacement saturates at the gate.
    d_obs = jnp.where(observed, jnp.minimum(m.dist, num.gate_radius_m) / delta, 0.0)
    w = observed.astype(q.dtype)
    count = jnp.sum(w, axis=0)
    player = valid_ref & (count >= num.min_observed)
    mean_d = jnp.where(player, jnp.sum(d_obs, axis=0) / jnp.maximum(count, 1.0), 0.0)
    var = jnp.sum(w * (d_obs - mean_d[None, :]) ** 2, axis=0) / jnp.maximum(count, 1.0)
    # (the + 1e-12 keeps the gradient of the square root finite where the spread is zero)
    sizes = jnp.where(player, 1.0 / jnp.maximum(jnp.sqrt(var + 1e-12), num.sigma_min), 0.0)
    # unobserved entries carry the player's mean, so code reading d alone sees sensible values
    d = jnp.where(player[None, :], jnp.where(observed, d_obs, mean_d[None, :]), 0.0)

    acc = jnp.zeros((q.shape[0], q.shape[0]), q.dtype)
    common = jnp.zeros_like(acc)
    for a in range(d.shape[0]):
        both = w[a][:, None] * w[a][None, :]
        acc = acc + both * jnp.minimum(jnp.abs(d_obs[a][:, None] - d_obs[a][None, :]), num.propensity_cap)
        common = common + both
    pair = player[:, None] & player[None, :] & (common > 0)
    prop = jnp.where(pair, 1.0 - acc / jnp.maximum(common, 1.0), 0.0)
    return WindowFeatures(player=player, d=d, mean_d=mean_d, sizes=sizes, propensity=prop,
                          observed=observed & player[None, :], points=q)


def projective_features(
    ranges_ref: jnp.ndarray,
    valid_ref: jnp.ndarray,
    ranges_nbr: jnp.ndarray,
    valid_nbr: jnp.ndarray,
    rel_pose: jnp.ndarray,
    travelled_m: jnp.ndarray,
    angles_rad: jnp.ndarray,
    num: NumericParams,
    *,
    search_beams: int,
    align_iterations: int,
) -> WindowFeatures:
    """Features of one 2D window with scan-aware association (same arguments as
    :func:`~dynslam_jax.core.features.window_features`, plus the two static options):
    :func:`projective_matches`, then :func:`match_features`."""
    m = projective_matches(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, angles_rad, num,
                           search_beams=search_beams, align_iterations=align_iterations)
    return match_features(m, valid_ref, travelled_m, num)

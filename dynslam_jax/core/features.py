"""Players, displacements, sizes and propensities of one window (pure jnp; vmap for batches).

For the reference scan k and companions k+a, a = 1..t (the paper's Section 3.2, Defs. 1-3):

* each valid beam endpoint l_i^k of scan k is associated with its nearest valid endpoint of
  scan k+a, both in scan k's frame by odometry; a match farther than the gate is no match;
* a *player* is a valid beam of scan k matched in every companion scan (the others are not
  players; ``Params.unmatched`` decides their label);
* d_i^a = ||l_i^k - l_i^(k+a)|| / delta_a, delta_a = delta0 + delta_per_m * (distance travelled);
* size s_i = 1 / max(sigma_i, sigma_min), sigma_i the standard deviation of d_i^a over a;
* propensity p_ij = 1 - (1/t) sum_a |d_i^a - d_j^a|.

Non-players have d = 0, s = 0 and p = 0 with everyone, so nothing downstream divides by zero.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..config import NumericParams

__all__ = [
    "WindowFeatures", "endpoints", "associate", "propensity", "window_features", "point_features", "dist_features",
    "observed_median", "observed_quantile",
]


class WindowFeatures(NamedTuple):
    player: jnp.ndarray  # (n,) bool
    d: jnp.ndarray  # (t, n) normalised displacements (0 for non-players)
    mean_d: jnp.ndarray  # (n,) mean over the window of d (0 for non-players)
    sizes: jnp.ndarray  # (n,) 1/sigma, guarded (0 for non-players)
    propensity: jnp.ndarray  # (n, n) p_ij (0 where i or j is not a player)
    observed: jnp.ndarray | None = None  # (t, n) bool companions that observe each player
    #   (None: every companion of a player; set by the projective association)
    points: jnp.ndarray | None = None  # (n, D) reference endpoints in the reference frame,
    #   metres (the spatial coherence of the energy needs them)


def endpoints(ranges_m: jnp.ndarray, angles_rad: jnp.ndarray, pose: jnp.ndarray) -> jnp.ndarray:
    """(..., n, 2) endpoints of ranges (..., n) at beam angles (n,) seen from pose (..., 3)."""
    ang = angles_rad.reshape((1,) * (pose.ndim - 1) + angles_rad.shape) + pose[..., 2:3]
    return jnp.stack(
        [pose[..., 0:1] + ranges_m * jnp.cos(ang), pose[..., 1:2] + ranges_m * jnp.sin(ang)],
        axis=-1,
    )


def associate(q: jnp.ndarray, p: jnp.ndarray, p_valid: jnp.ndarray) -> jnp.ndarray:
    """Distance from each point q (n, D) to its nearest valid point of each scan p (t, m, D).

    Returns (t, n) metres; +inf where a scan has no valid point.
    """
    # A running minimum over the candidates m keeps the minor axis (n) contiguous, which XLA
    # vectorises; a (t, n, m) array reduced over its minor axis is ~7x slower on CPU.
    dim = q.shape[-1]
    cand = jnp.moveaxis(p, 1, 0)  # (m, t, D)
    cand = jnp.where(p_valid.T[..., None], cand, jnp.inf)  # invalid points are at infinity
    qs = [q[:, k] for k in range(dim)]

    def nearer(best, c):  # c: (t, D), one candidate per companion scan
        dist2 = sum((qs[k][None, :] - c[:, k : k + 1]) ** 2 for k in range(dim))
        return jnp.minimum(best, dist2), None

    init = jnp.full((p.shape[0], q.shape[0]), jnp.inf, q.dtype)
    best, _ = jax.lax.scan(nearer, init, cand, unroll=8)
    return jnp.sqrt(best)


def propensity(d: jnp.ndarray, cap=jnp.inf) -> jnp.ndarray:
    """p_ij = 1 - (1/t) sum_a min(|d_i^a - d_j^a|, cap) for displacements d (t, n): (n, n)
    (``cap`` = inf: the paper's Eq. 13)."""
    # An unrolled sum over a (t is static and small) fuses into one pass over (n, n); a
    # (t, n, n) array reduced over t is ~10x slower on CPU.
    acc = jnp.zeros((d.shape[1], d.shape[1]), d.dtype)
    for a in range(d.shape[0]):
        acc = acc + jnp.minimum(jnp.abs(d[a][:, None] - d[a][None, :]), cap)
    return 1.0 - acc / d.shape[0]


def _observed_order(d: jnp.ndarray, observed: jnp.ndarray | None):
    """(cnt, kth) of d (t, n) over the observing companions: cnt (n,) how many observe each
    column, kth(k) (n,) the k-th smallest observed value of each column (k (n,), clipped)."""
    t = d.shape[0]
    if observed is None:
        observed = jnp.ones(d.shape, bool)
    v = jnp.where(observed, d, jnp.inf)
    cnt = jnp.sum(observed, axis=0, dtype=jnp.int32)
    # Each entry's rank in its column, ties broken by the companion's index: the position a
    # stable sort would give it. O(t^2 n) elementwise comparisons, vectorised; XLA's CPU sort
    # of the (t, n) columns took ~25x longer for t = 20 (a quarter of a whole log's time).
    idx = jnp.arange(t)
    before = (v[None, :, :] < v[:, None, :]) | ((v[None, :, :] == v[:, None, :]) & (idx[None, :, None] < idx[:, None, None]))
    rank = jnp.sum(before, axis=1, dtype=jnp.int32)  # (t, n)

    def kth(k):
        return jnp.sum(jnp.where(rank == jnp.clip(k, 0, t - 1)[None, :], v, 0.0), axis=0)

    return cnt, kth


def observed_median(d: jnp.ndarray, observed: jnp.ndarray | None) -> jnp.ndarray:
    """(n,) median over the observing companions of d (t, n) (every companion if ``observed``
    is None; 0 where none observes)."""
    cnt, kth = _observed_order(d, observed)
    lo, hi = kth((cnt - 1) // 2), kth(cnt // 2)
    return jnp.where(cnt > 0, 0.5 * (lo + hi), 0.0)


def observed_quantile(d: jnp.ndarray, observed: jnp.ndarray | None, q: float) -> jnp.ndarray:
    """(n,) the ``q``-quantile (0..1, linear between order statistics) over the observing
    companions of d (t, n); 0 where none observes. q = 0.5 is the median's value."""
    cnt, kth = _observed_order(d, observed)
    pos = q * (cnt - 1).astype(d.dtype)
    lo = jnp.floor(pos).astype(jnp.int32)
    w = pos - lo.astype(d.dtype)
    return jnp.where(cnt > 0, (1 - w) * kth(lo) + w * kth(jnp.minimum(lo + 1, cnt - 1)), 0.0)


def window_features(
    ranges_ref: jnp.ndarray,
    valid_ref: jnp.ndarray,
    ranges_nbr: jnp.ndarray,
    valid_nbr: jnp.ndarray,
    rel_pose: jnp.ndarray,
    travelled_m: jnp.ndarray,
    angles_rad: jnp.ndarray,
    num: NumericParams,
) -> WindowFeatures:
    """Features of one window of 2D scans.

    Args:
      ranges_ref, valid_ref: (n,) the reference scan (metres, validity).
      ranges_nbr, valid_nbr: (t, n) the companion scans.
      rel_pose: (t, 3) companion poses in the reference frame (dx_m, dy_m, dtheta_rad).
      travelled_m: (t,) distance travelled between the reference and each companion, metres.
      angles_rad: (n,) beam angles in the laser frame.
      num: numeric parameters (scalars).
    """
    zero = jnp.zeros((3,), ranges_ref.dtype)
    q = endpoints(ranges_ref, angles_rad, zero)  # (n, 2)
    p = endpoints(ranges_nbr, angles_rad, rel_pose)  # (t, n, 2)
    return point_features(q, valid_ref, p, valid_nbr, travelled_m, num)


def point_features(
    q: jnp.ndarray,
    q_valid: jnp.ndarray,
    p: jnp.ndarray,
    p_valid: jnp.ndarray,
    travelled_m: jnp.ndarray,
    num: NumericParams,
) -> WindowFeatures:
    """Features of one window given its points, in 2D or 3D, all in the reference frame.

    Args:
      q: (n, D) reference points, metres; q_valid (n,) bool.
      p: (t, m, D) companion points in the reference frame; p_valid (t, m) bool.
      travelled_m: (t,) distance travelled between the reference and each companion, metres.
      num: numeric parameters (scalars).
    """
    return dist_features(associate(q, p, p_valid), q, q_valid, travelled_m, num)


def dist_features(dist: jnp.ndarray, q: jnp.ndarray, q_valid: jnp.ndarray, travelled_m: jnp.ndarray,
                  num: NumericParams) -> WindowFeatures:
    """Features of one window from its nearest-neighbour distances ``dist`` (t, n) metres
    (:func:`associate`); q (n, D) the reference points, q_valid (n,), travelled_m (t,)."""
    player = q_valid & jnp.all(dist <= num.gate_radius_m, axis=0)

    delta = num.delta0_m + num.delta_per_m * travelled_m  # (t,)
    d = jnp.where(player[None, :], dist / delta[:, None], 0.0)
    mean_d = jnp.mean(d, axis=0)
    # (+ 1e-12: a finite gradient of the square root where the spread is zero; far below sigma_min)
    sigma = jnp.sqrt(jnp.mean((d - mean_d[None, :]) ** 2, axis=0) + 1e-12)
    sizes = jnp.where(player, 1.0 / jnp.maximum(sigma, num.sigma_min), 0.0)

    prop = propensity(d, num.propensity_cap)
    pair = player[:, None] & player[None, :]
    prop = jnp.where(pair, prop, 0.0)
    return WindowFeatures(player=player, d=d, mean_d=mean_d, sizes=sizes, propensity=prop, points=q)

"""The aggregation energy of a two-group labelling, its terms and its single-flip gains (pure jnp).

One energy, used by every solver, the flip gains, ``exact``, the landscape helpers and the
notebooks. For labels x_i in {0 static, 1 dynamic} of the players,

    E(x) = sum_{i<j} J_ij [x_i != x_j]  +  sum_i h_i x_i,

with symmetric couplings J (zero diagonal, zero rows for non-players) and an external field h.
:func:`energy_terms` builds them from a window's features:

* **pairwise** (the paper's Eq. 12 with two groups): sum_{i != j} (s_j p_ij / s_i)[x_i != x_j]
  = sum_{i<j} Jp_ij [x_i != x_j], Jp_ij = s_j p_ij / s_i + s_i p_ji / s_j, times ``pair_weight``;
* **field** (a player's own evidence): h_i = field_weight * Z * c_i * clip(tau - e_i,
  -field_cap, field_cap), e_i the player's mean (or median: ``Params.evidence``) normalised
  displacement, tau = ``init_threshold``, c_i the share of the window's companions that
  observe player i (its visibility count as a confidence). Positive h_i makes "dynamic" cost
  more: a player whose mean normalised displacement is below tau resists joining the moving
  group on the strength of its couplings alone, and one far above tau cannot be absorbed by
  the static group;
* **spatial coherence**: smooth_weight * Z * [i, j neighbours on one surface], added to J, so an
  object's beams change label together and an isolated single beam needs strong evidence to
  be dynamic. In 2D the neighbours are beams at most ``smooth_span`` apart in the scan whose
  endpoints are within smooth_radius_m + smooth_per_range * (the nearer range); in 3D, players
  within that distance of each other. A link is weighed by exp(-|e_i - e_j| / smooth_contrast)
  (e the players' evidence): players whose evidence differs much -- a leg and the wall behind
  it -- are linked weakly.

Z is the window's *coupling scale*: the median over players of their pairwise coupling mass
sum_j |Jp_ij|. The field and the coherence are measured in it, so their weights mean the same
on every window whatever the sizes (1/sigma, which span orders of magnitude) and the number of
players; with field_weight = smooth_weight = 0 the energy is exactly the paper's, in its units.

Without a field (h = 0) E is invariant under swapping the two groups and the one-group
labellings have E = 0; a field breaks that symmetry. With spins sigma = 2x - 1 the gain of
flipping player i is Delta E_i = sigma_i ((J sigma)_i - h_i): every gain from one mat-vec.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

__all__ = [
    "EnergyTerms", "couplings", "coupling_scale", "field", "scan_neighbours", "scan_neighbour_bands",
    "band_matrix", "radius_neighbours",
    "energy_terms", "energy", "flip_gains", "local_fields", "swap_delta",
]


class EnergyTerms(NamedTuple):
    """The energy of one window: E(x) = sum_{i<j} J_ij [x_i != x_j] + sum_i h_i x_i."""

    J: jnp.ndarray  # (n, n) symmetric couplings, zero diagonal and zero rows for non-players
    h: jnp.ndarray  # (n,) external field (cost of labelling the player dynamic); 0 for non-players
    scale: jnp.ndarray  # () the coupling scale Z the field and coherence are measured in


def couplings(propensity: jnp.ndarray, sizes: jnp.ndarray, mask: jnp.ndarray, *, symmetric: bool = False
              ) -> jnp.ndarray:
    """(n, n) symmetric pairwise couplings Jp of players (zero rows/columns for non-players).

    Args:
      propensity: (n, n) p_ij.
      sizes: (n,) s_i > 0 for players (anything for the others).
      mask: (n,) bool, True for players.
      symmetric: static; the caller promises p_ij == p_ji bit for bit (the features' own
        propensities are), so Jp_ij = p_ij s_j / s_i + p_ij s_i / s_j is formed without a
        transpose -- the same numbers as the general w + w.T, one pass over (n, n) instead
        of two reads of the propensity, one of them transposed.
    """
    pair = mask[:, None] & mask[None, :] & ~jnp.eye(mask.shape[0], dtype=bool)
    safe = jnp.where(mask, sizes, 1.0)
    if symmetric:
        # w_ji = (p_ji * s_i) / s_j with p_ji = p_ij: the operations of the transpose, in its order
        return jnp.where(pair, propensity * safe[None, :] / safe[:, None] + propensity * safe[:, None] / safe[None, :],
                         0.0)
    w = jnp.where(pair, propensity * safe[None, :] / safe[:, None], 0.0)
    return w + w.T


def coupling_scale(J: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    """() median over players of sum_j |J_ij| (1 where there are no players or no couplings)."""
    mass = jnp.sum(jnp.abs(J), axis=1)
    n = jnp.sum(mask, dtype=jnp.int32)
    # median of the masked entries: sort with non-players at +inf, take the middle one(s)
    srt = jnp.sort(jnp.where(mask, mass, jnp.inf))
    lo = srt[jnp.maximum((n - 1) // 2, 0)]
    hi = srt[jnp.maximum(n // 2, 0)]
    med = 0.5 * (lo + hi)
    ok = (n > 0) & jnp.isfinite(med) & (med > 0)
    return jnp.where(ok, med, jnp.ones((), J.dtype))


def field(mean_d: jnp.ndarray, confidence: jnp.ndarray, mask: jnp.ndarray, threshold, cap) -> jnp.ndarray:
    """(n,) c_i * clip(threshold - mean_d_i, -cap, cap) for players, 0 for the others (units of delta)."""
    return jnp.where(mask, confidence * jnp.clip(threshold - mean_d, -cap, cap), 0.0)


def scan_neighbours(points: jnp.ndarray, mask: jnp.ndarray, radius_m, per_range, span: int) -> jnp.ndarray:
    """(n, n) 0/1 symmetric adjacency of players of one ordered 2D scan: beams i and j,
    1 <= |i - j| <= ``span``, whose endpoints (n, 2) lie within radius_m + per_range *
    min(range_i, range_j) of each other."""
    return band_matrix(scan_neighbour_bands(points, mask, radius_m, per_range, span))


def scan_neighbour_bands(points: jnp.ndarray, mask: jnp.ndarray, radius_m, per_range, span: int) -> jnp.ndarray:
    """(span, n) the adjacency of :func:`scan_neighbours` by diagonals: row o - 1, column i
    is the link of beams i and i + o (0 where i + o is past the scan). O(span n), where the
    dense matrix is O(n^2); the same numbers, pair by pair."""
    n = points.shape[0]
    rng = jnp.sqrt(jnp.sum(points * points, axis=-1))
    rows = []
    for o in range(1, span + 1):
        if o >= n:
            rows.append(jnp.zeros((n,), points.dtype))
            continue
        a, b = points[:-o], points[o:]
        # the sum over the coordinates written out (an (m, D) sum over D of 2 is slow on CPU)
        gap2 = sum((a[:, k] - b[:, k]) ** 2 for k in range(points.shape[1]))
        lim = radius_m + per_range * jnp.minimum(rng[:-o], rng[o:])
        link = (mask[:-o] & mask[o:] & (gap2 <= lim * lim)).astype(points.dtype)
        rows.append(jnp.concatenate([link, jnp.zeros((o,), points.dtype)]))
    return jnp.stack(rows)


def band_matrix(bands: jnp.ndarray) -> jnp.ndarray:
    """(n, n) symmetric matrix with entry (i, i + o) = (i + o, i) = bands[o - 1, i] for
    1 <= o <= len(bands), zero elsewhere: built by comparisons of indices and broadcasts
    (no gather, no scatter)."""
    span, n = bands.shape
    i = jnp.arange(n)[:, None]
    j = jnp.arange(n)[None, :]
    out = jnp.zeros((n, n), bands.dtype)
    for o in range(1, span + 1):
        b = bands[o - 1]
        out = jnp.where(j == i + o, b[:, None], jnp.where(i == j + o, b[None, :], out))
    return out


def radius_neighbours(points: jnp.ndarray, mask: jnp.ndarray, radius_m, per_range) -> jnp.ndarray:
    """(n, n) 0/1 symmetric adjacency of players (n, D) within radius_m + per_range *
    min(range_i, range_j) of each other (unordered points, e.g. 3D)."""
    rng = jnp.sqrt(jnp.sum(points * points, axis=-1))
    # the sum over the coordinates written out (an (n, n, D) sum over D is slow on CPU)
    gap2 = sum((points[:, None, k] - points[None, :, k]) ** 2 for k in range(points.shape[1]))
    lim = radius_m + per_range * jnp.minimum(rng[:, None], rng[None, :])
    pair = mask[:, None] & mask[None, :] & ~jnp.eye(mask.shape[0], dtype=bool)
    return (pair & (gap2 <= lim * lim)).astype(points.dtype)


def energy_terms(feats, num, *, ordered: bool, span: int, evidence=None, pair_normalise: bool = False) -> EnergyTerms:
    """J and h of one window from its :class:`~dynslam_jax.core.features.WindowFeatures`.

    Args:
      feats: the window's features (``points`` (n, D) the reference endpoints in the reference
        frame; ``observed`` (t, n) or None: every companion observes every player).
      num: numeric parameters (pair_weight, field_weight, field_cap, init_threshold,
        smooth_weight, smooth_radius_m, smooth_per_range).
      ordered: the players are the beams of one ordered scan (2D): neighbours by
        :func:`scan_neighbours`; else by :func:`radius_neighbours`.
      span: static, beams apart that can be neighbours (ordered scans).
      evidence: (n,) each player's own evidence the field thresholds (default ``feats.mean_d``).
      pair_normalise: static; scale the pairwise couplings symmetrically to the same mass for
        every player, Jp_ij Z / sqrt(m_i m_j) (m_i = sum_j |Jp_ij|): a player's pull towards
        the others no longer grows with the size ratio 1/s_i (Eq. 12 weighs a small, noisy
        player's frustration most, so it follows the majority).
    """
    mask = feats.player
    # the features' propensities are symmetric bit for bit (|d_i - d_j| = |d_j - d_i|)
    Jp = couplings(feats.propensity, feats.sizes, mask, symmetric=True)
    Z = coupling_scale(Jp, mask)
    if pair_normalise:
        m = jnp.sum(jnp.abs(Jp), axis=1)
        inv = jnp.where(m > 0, 1.0 / jnp.sqrt(jnp.where(m > 0, m, 1.0)), 0.0)
        Jp = Jp * (Z * inv[:, None] * inv[None, :])
    if feats.observed is None:
        conf = jnp.ones(mask.shape, Jp.dtype)
    else:
        conf = jnp.mean(feats.observed.astype(Jp.dtype), axis=0)
    own = feats.mean_d if evidence is None else evidence
    h = num.field_weight * Z * field(own, conf, mask, num.init_threshold, num.field_cap)
    # contrast-sensitive: neighbours whose evidence differs much are linked weakly (an object's
    # edge against the wall behind it); smooth_contrast = inf links all neighbours alike
    if ordered:
        # a band of width span: weigh its diagonals, then lay them out (O(span n) exponentials)
        bands = scan_neighbour_bands(feats.points, mask, num.smooth_radius_m, num.smooth_per_range, span)
        n = own.shape[0]
        gaps = jnp.stack([jnp.concatenate([jnp.abs(own[:-o] - own[o:]), jnp.zeros((o,), own.dtype)]) if o < n
                          else jnp.zeros((n,), own.dtype) for o in range(1, span + 1)])
        A = band_matrix(bands * jnp.exp(-gaps / num.smooth_contrast))
    else:
        A = radius_neighbours(feats.points, mask, num.smooth_radius_m, num.smooth_per_range)
        gap = jnp.abs(own[:, None] - own[None, :])
        A = A * jnp.exp(-gap / num.smooth_contrast)
    J = num.pair_weight * Jp + (num.smooth_weight * Z) * A
    return EnergyTerms(J=J, h=h.astype(J.dtype), scale=Z)


def energy(J: jnp.ndarray, x: jnp.ndarray, h: jnp.ndarray | None = None) -> jnp.ndarray:
    """E(x) = sum_{i<j} J_ij [x_i != x_j] + sum_i h_i x_i for labels x (..., n) in {0, 1}.

    J (n, n) symmetric with zero rows for non-players, h (n,) zero for non-players (so they
    add nothing whatever their label). Leading axes of x are labellings scored at once.
    """
    # A masked sum rather than x.(J 1) - x'Jx: no cancellation of large terms in float32.
    cut = x[..., :, None] != x[..., None, :]
    e = 0.5 * jnp.sum(jnp.where(cut, J, 0.0), axis=(-2, -1))
    if h is not None:
        e = e + jnp.sum(jnp.where(x == 1, h, 0.0), axis=-1)
    return e


def local_fields(J: jnp.ndarray, x: jnp.ndarray, h: jnp.ndarray | None = None) -> jnp.ndarray:
    """u = J sigma - h, sigma = 2x - 1: (n,); the flip gain of player i is sigma_i u_i."""
    u = J @ (2.0 * x.astype(J.dtype) - 1.0)
    return u if h is None else u - h


def flip_gains(J: jnp.ndarray, x: jnp.ndarray, h: jnp.ndarray | None = None) -> jnp.ndarray:
    """(n,) E(x with x_i flipped) - E(x), for every i at once (O(n^2) in all)."""
    sigma = 2.0 * x.astype(J.dtype) - 1.0
    return sigma * local_fields(J, x, h)


def swap_delta(x: jnp.ndarray, mask: jnp.ndarray, h: jnp.ndarray | None) -> jnp.ndarray:
    """() E(players' labels swapped) - E(x): only the field changes (the pairwise part is
    symmetric), sum_i h_i (1 - 2 x_i) over players; 0 without a field."""
    if h is None:
        return jnp.zeros(())
    return jnp.sum(jnp.where(mask, h * (1.0 - 2.0 * x.astype(h.dtype)), 0.0))

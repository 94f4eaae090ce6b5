"""The aggregation energy of a two-group labelling, and its single-flip gains (pure jnp).

With two groups, the paper's Eq. 12 is

    E(x) = sum_{i != j} (s_j p_ij / s_i) [x_i != x_j] = sum_{i < j} J_ij [x_i != x_j],
    J_ij = s_j p_ij / s_i + s_i p_ji / s_j   (symmetric, zero diagonal).

Only players take part (``mask``); E is invariant under swapping the two groups and the
one-group labellings have E = 0. With spins sigma = 2x - 1 the gain of flipping player i is
Delta E_i = sigma_i (J sigma)_i: every gain from one matrix-vector product.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["couplings", "energy", "flip_gains", "local_fields"]


def couplings(propensity: jnp.ndarray, sizes: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    """(n, n) symmetric couplings J of players (zero rows/columns for non-players).

    Args:
      propensity: (n, n) p_ij.
      sizes: (n,) s_i > 0 for players (anything for the others).
      mask: (n,) bool, True for players.
    """
    pair = mask[:, None] & mask[None, :] & ~jnp.eye(mask.shape[0], dtype=bool)
    safe = jnp.where(mask, sizes, 1.0)
    w = jnp.where(pair, propensity * safe[None, :] / safe[:, None], 0.0)
    return w + w.T


def energy(J: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
    """E(x) = sum_{i<j} J_ij [x_i != x_j] for labels x (n,) in {0, 1}; J (n, n) symmetric."""
    # A masked sum rather than x.(J 1) - x'Jx: no cancellation of large terms in float32.
    cut = x[:, None] != x[None, :]
    return 0.5 * jnp.sum(jnp.where(cut, J, 0.0))


def local_fields(J: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
    """h = J sigma, sigma = 2x - 1: (n,)."""
    return J @ (2.0 * x.astype(J.dtype) - 1.0)


def flip_gains(J: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
    """(n,) E(x with x_i flipped) - E(x), for every i at once (O(n^2) in all)."""
    sigma = 2.0 * x.astype(J.dtype) - 1.0
    return sigma * (J @ sigma)

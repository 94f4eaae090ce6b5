"""Sequential single-flip descent (iterated conditional modes): the report's optimiser.

Sweeps over the players in index order; a player flips when that lowers E by more than a
relative tolerance (1e-6 of its coupling mass, so float rounding cannot make it cycle). After
each flip the local fields are updated in O(n). It stops after a sweep without flips
(CONVERGED) or after ``max_iter`` sweeps (MAX_ITER). E never rises.

Implementation: rather than visiting all n players one by one, each step jumps to the next
player (in sweep order, after the last one visited) whose flip gains, which gives exactly the
same flips in the same order -- visiting a player that does not flip changes nothing -- in
(flips + sweeps) steps of O(n) instead of n steps per sweep.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .base import CONVERGED, MAX_ITER, register

__all__ = ["icm_sequential", "FLIP_RTOL"]

FLIP_RTOL = 1e-6  # a flip must gain more than this fraction of the player's coupling mass


def icm_sequential(J, mask, x0, key, max_iter):
    del key  # deterministic
    n = J.shape[0]
    idx = jnp.arange(n)
    tol = FLIP_RTOL * jnp.sum(jnp.abs(J), axis=1)
    sigma = jnp.where(mask, 2.0 * x0.astype(J.dtype) - 1.0, -1.0)
    h = J @ sigma

    # carry: sigma, h, pos (next index to visit), sweep (completed sweeps), flipped (this sweep),
    # done (a sweep ended without flips).
    def step(carry):
        sigma, h, pos, sweep, flipped, done = carry
        wants = mask & (sigma * h < -tol) & (idx >= pos)
        found = jnp.any(wants)
        i = jnp.argmax(wants)
        new = jnp.where(found, -sigma[i], sigma[i])
        h = h + jnp.where(found, 2.0 * new, 0.0) * J[i]  # J symmetric: a row is contiguous
        sigma = sigma.at[i].set(new)
        # No flip left in this sweep: the sweep ends; it converged if it flipped nothing.
        done = ~found & ~flipped
        sweep = jnp.where(found, sweep, sweep + 1)
        pos = jnp.where(found, i + 1, 0)
        return sigma, h, pos, sweep, found, done

    def more(carry):
        _, _, _, sweep, _, done = carry
        return ~done & (sweep < max_iter)

    init = (sigma, h, jnp.int32(0), jnp.int32(0), jnp.bool_(False), jnp.bool_(False))
    sigma, h, pos, sweep, flipped, done = jax.lax.while_loop(more, step, init)
    x = (sigma > 0).astype(jnp.int8)
    return x, sweep, jnp.where(done, CONVERGED, MAX_ITER)


register(
    "icm",
    icm_sequential,
    doc="sequential single flips in index order from the initial labels (the report's optimiser)",
    default_max_iter=10,
)

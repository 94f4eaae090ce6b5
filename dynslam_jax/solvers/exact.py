"""Exact minimisation by enumeration, for problems of at most 20 variables (tests, gaps)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .base import CONVERGED, register

__all__ = ["exact", "MAX_EXACT_N"]

MAX_EXACT_N = 20
_BLOCK = 1 << 12  # configurations scored per step (bounds memory under vmap)


def exact(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    """Global minimum of E over labellings of the players (ties: lowest enumeration index).

    The last variable is fixed to 0 (E is symmetric under swapping the groups), non-players to
    0, and the other 2^(n-1) labellings are scored in blocks. With ``nonempty`` the one-group
    labellings are excluded (with fewer than two players none is left: the result is then
    all 0 and :func:`~dynslam_jax.solve` reports INFEASIBLE).
    """
    del x0, key, max_iter, aux
    n = J.shape[0]
    if n > MAX_EXACT_N:
        raise ValueError(f"exact search takes at most {MAX_EXACT_N} variables, got {n}")
    free = mask.at[n - 1].set(False)
    total = 1 << max(n - 1, 0)
    block = min(_BLOCK, total)
    n_blocks = total // block
    bits = jnp.arange(n, dtype=jnp.uint32)

    def score(b):
        codes = b * block + jnp.arange(block, dtype=jnp.uint32)
        x = ((codes[:, None] >> bits[None, :]) & 1).astype(J.dtype)  # (block, n)
        allowed = jnp.all((x == 0) | free[None, :], axis=1)
        if nonempty:
            ones = jnp.sum(jnp.where(mask[None, :], x, 0.0), axis=1)
            allowed = allowed & (ones > 0) & (ones < jnp.sum(mask, dtype=x.dtype))
        # The masked sum of energy(), not (1/4) sum J - (1/4) sigma'J sigma: in float32 the
        # latter cancels large terms and can rank near-equal labellings wrongly.
        cut = x[:, :, None] != x[:, None, :]
        e = 0.5 * jnp.sum(jnp.where(cut, J[None], 0.0), axis=(1, 2))
        e = jnp.where(allowed, e, jnp.inf)
        i = jnp.argmin(e)
        return e[i], codes[i]

    es, codes = jax.lax.map(score, jnp.arange(n_blocks, dtype=jnp.uint32))
    k = jnp.argmin(es)
    best = jnp.where(jnp.isfinite(es[k]), codes[k], jnp.uint32(0))
    x = ((best >> bits) & 1).astype(jnp.int8)
    return x, jnp.int32(total), jnp.int32(CONVERGED)


register(
    "exact",
    exact,
    doc=f"enumeration of every labelling; at most {MAX_EXACT_N} variables",
    max_n=MAX_EXACT_N,
    default_max_iter=1,
)

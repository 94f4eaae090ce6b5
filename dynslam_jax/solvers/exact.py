"""Exact minimisation by enumeration, for problems of at most 20 variables (tests, gaps)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..core.energy import energy
from .base import CONVERGED, register
from .methods import MAX_EXACT_N
from ..errors import ConfigError

__all__ = ["exact", "MAX_EXACT_N"]

_BLOCK = 1 << 12  # configurations scored per step (bounds memory under vmap)


def exact(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    """Global minimum of E over labellings of the players (ties: lowest enumeration index).

    Non-players are fixed to 0 and the 2^n labellings of the others are scored in blocks by
    :func:`~dynslam_jax.core.energy.energy` (the field breaks the symmetry between a labelling
    and its complement, so no half is skipped). With ``nonempty`` the one-group labellings are
    excluded (with fewer than two players none is left: the result is then all 0 and
    :func:`~dynslam_jax.solve` reports INFEASIBLE).
    """
    del x0, key, max_iter
    n = J.shape[0]
    if n > MAX_EXACT_N:
        raise ConfigError(f"exact search takes at most {MAX_EXACT_N} variables, got {n}")
    field = None if aux is None else jnp.where(mask, aux.field, 0.0)
    total = 1 << n
    block = min(_BLOCK, total)
    n_blocks = total // block
    bits = jnp.arange(n, dtype=jnp.uint32)

    def score(b):
        codes = b * block + jnp.arange(block, dtype=jnp.uint32)
        x = ((codes[:, None] >> bits[None, :]) & 1).astype(jnp.int8)  # (block, n)
        allowed = jnp.all((x == 0) | mask[None, :], axis=1)
        if nonempty:
            ones = jnp.sum(jnp.where(mask[None, :], x, 0), axis=1)
            allowed = allowed & (ones > 0) & (ones < jnp.sum(mask))
        e = jnp.where(allowed, energy(J, x, field), jnp.inf)
        i = jnp.argmin(e)
        return e[i], codes[i]

    es, codes = jax.lax.map(score, jnp.arange(n_blocks, dtype=jnp.uint32))
    k = jnp.argmin(es)
    best = jnp.where(jnp.isfinite(es[k]), codes[k], jnp.uint32(0))
    x = ((best >> bits) & 1).astype(jnp.int8)
    return x, jnp.int32(total), jnp.int32(CONVERGED)


register("exact", exact)

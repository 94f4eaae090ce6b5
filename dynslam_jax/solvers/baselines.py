"""Labellers the paper compares against; not minimisers of E (listed in ``BASELINES``).

* ``kmeans``: Lloyd's k-means, k = 2, on each player's displacement vector (d_i^1..d_i^t),
  started from the players of least and largest mean displacement (deterministic).
* ``threshold``: the initial labels alone (the threshold on the mean displacement).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .base import CONVERGED, MAX_ITER, register
from ..errors import InputError

__all__ = ["kmeans", "threshold"]


def kmeans(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    del J, x0, key, nonempty  # solve() makes the result non-trivial when asked
    if aux is None:
        raise InputError("k-means needs the displacements d (t, n) in aux")
    f = aux.d.T  # (n, t) features
    mean = jnp.mean(f, axis=1)
    lo = jnp.argmin(jnp.where(mask, mean, jnp.inf))
    hi = jnp.argmax(jnp.where(mask, mean, -jnp.inf))
    centres = jnp.stack([f[lo], f[hi]])  # (2, t)

    def assign(centres):
        dist = jnp.sum((f[:, None, :] - centres[None, :, :]) ** 2, axis=-1)  # (n, 2)
        return mask & (dist[:, 1] < dist[:, 0])

    def step(carry):
        centres, x, it, _ = carry
        w1 = x.astype(f.dtype)
        w0 = (mask & ~x).astype(f.dtype)
        n1, n0 = jnp.sum(w1), jnp.sum(w0)
        c1 = jnp.where(n1 > 0, (w1 @ f) / jnp.maximum(n1, 1.0), centres[1])  # empty: keep
        c0 = jnp.where(n0 > 0, (w0 @ f) / jnp.maximum(n0, 1.0), centres[0])
        centres = jnp.stack([c0, c1])
        new = assign(centres)
        return centres, new, it + 1, jnp.all(new == x)

    def more(carry):
        *_, it, done = carry
        return ~done & (it < max_iter)

    x = assign(centres)
    _, x, it, done = jax.lax.while_loop(more, step, (centres, x, jnp.int32(0), jnp.bool_(False)))
    return x.astype(jnp.int8), it, jnp.where(done, CONVERGED, MAX_ITER)


def threshold(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    del J, key, max_iter, aux, nonempty
    return jnp.where(mask, x0, 0).astype(jnp.int8), jnp.int32(0), jnp.int32(CONVERGED)


register("kmeans", kmeans)
register("threshold", threshold)

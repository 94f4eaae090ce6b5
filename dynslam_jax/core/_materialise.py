"""``materialise``: compute a small array once where XLA would recompute it in every consumer.

XLA's CPU compiler counts cosines, sines, selects and gathers as cheap and fuses them into each
of their consumers, so a beam's cosine, broadcast to every companion of every window of a
batch, is evaluated once per element of the consumer (a libm call each time);
``jax.lax.optimization_barrier`` no longer prevents that (it is removed before fusion). A sort
cannot be fused, and sorting by a key that is already in order (an index) returns the values
unchanged, bit for bit; its result is a buffer that the consumers read. The sort costs
O(k log k) per row of length k: meant for small arrays (the beam angles' cosines, a window's
companion poses), not for (n, n) ones.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax

__all__ = ["materialise"]


def materialise(x: jnp.ndarray) -> jnp.ndarray:
    """``x`` unchanged (same values, shape and dtype), but computed once as its own buffer
    rather than fused into, and recomputed by, each consumer. ``x`` needs at least one axis
    and a last axis longer than 1 (XLA drops a sort along a single element)."""
    if x.ndim == 0 or x.shape[-1] < 2:
        raise ValueError(f"materialise needs a last axis of 2 or more elements, got shape {x.shape}")
    d = x.ndim - 1
    return lax.sort((lax.broadcasted_iota(jnp.int32, x.shape, d), x), dimension=d, num_keys=1, is_stable=True)[1]

"""Energy minimisers behind one interface: :func:`solve` and the names in :data:`SOLVERS`."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from ..core.energy import couplings
from ..errors import ConfigError
from . import exact as _exact  # noqa: F401  (registers)
from . import icm as _icm  # noqa: F401  (registers)
from .base import CONVERGED, MAX_ITER, REGISTRY, SolveResult, finish

__all__ = ["SOLVERS", "SolveResult", "solve", "solve_couplings", "CONVERGED", "MAX_ITER"]

#: Names of the available minimisers, for ``solve(method=...)`` and ``--solver``.
SOLVERS: tuple[str, ...] = tuple(REGISTRY)


def solve_couplings(J, mask, x0, sizes, key, *, method: str, max_iter: int) -> SolveResult:
    """Run ``method`` on one problem given by its couplings (traceable; vmap for batches)."""
    x, it, status = REGISTRY[method].fn(J, mask, x0, key, max_iter)
    return finish(J, mask, sizes, x, it, status)


@partial(jax.jit, static_argnames=("method", "max_iter"))
def _solve(P, s, mask, x0, key, *, method, max_iter):
    def one(P, s, mask, x0, key):
        J = couplings(P, s, mask)
        return solve_couplings(J, mask, x0, s, key, method=method, max_iter=max_iter)

    fn = one
    for _ in range(P.ndim - 2):
        fn = jax.vmap(fn)
    return fn(P, s, mask, x0, key)


def solve(P, s, *, method: str = "icm", mask=None, init=None, max_iter: int | None = None, seed: int = 0) -> SolveResult:
    """Minimise the aggregation energy for propensities ``P`` and sizes ``s``.

    Args:
      P: (..., n, n) propensities p_ij (leading axes are a batch of windows).
      s: (..., n) sizes, > 0 for players.
      method: one of :data:`SOLVERS`.
      mask: (..., n) bool players; default all.
      init: (..., n) initial labels in {0, 1}; default all 0.
      max_iter: the method's iteration bound; default the method's own.
      seed: for randomised methods.

    Returns:
      :class:`SolveResult` with labels (..., n) int8 (0 the group of larger mean size), energy,
      iterations and status.
    """
    if method not in REGISTRY:
        raise ConfigError(f"unknown solver {method!r}; expected one of {SOLVERS}")
    P = jnp.asarray(P, jnp.float32)
    s = jnp.asarray(s, jnp.float32)
    if P.ndim < 2 or P.shape[-1] != P.shape[-2] or s.shape != P.shape[:-1]:
        raise ValueError(f"expected P (..., n, n) and s (..., n); got P {P.shape}, s {s.shape}")
    solver = REGISTRY[method]
    n = P.shape[-1]
    if solver.max_n is not None and n > solver.max_n:
        raise ConfigError(f"solver {method!r} takes at most {solver.max_n} players, got {n}")
    mask = jnp.ones(s.shape, bool) if mask is None else jnp.asarray(mask, bool)
    x0 = jnp.zeros(s.shape, jnp.int8) if init is None else jnp.asarray(init, jnp.int8)
    if mask.shape != s.shape or x0.shape != s.shape:
        raise ValueError(f"mask {mask.shape} and init {x0.shape} must have the shape of s {s.shape}")
    batch = s.shape[:-1]
    root = jax.random.PRNGKey(seed)
    keys = jax.random.split(root, max(int(np.prod(batch)), 1)).reshape(batch + root.shape)
    return _solve(P, s, mask, x0, keys, method=method, max_iter=max_iter or solver.default_max_iter)

"""solve() and solve_couplings(): one problem or a batch of them through a registered method
(imported on first use of the package's solve names, so that the method names need no JAX)."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from ..core.energy import couplings
from ..errors import ConfigError, InputError
from . import icm as _icm  # noqa: F401, I001  (registers icm, icm_random)
from . import parallel as _parallel  # noqa: F401
from . import mean_field as _mean_field  # noqa: F401
from . import relaxation as _relaxation  # noqa: F401
from . import seeded as _seeded  # noqa: F401  (registers seeded, seeded_unpolished)
from . import exact as _exact  # noqa: F401
from . import baselines as _baselines  # noqa: F401  (registers kmeans, threshold)
from .base import (
    CONVERGED, INFEASIBLE, MAX_ITER, REGISTRY, Aux, SolveResult, finish, make_nonempty, n_players,
)
from .methods import BASELINES, SOLVERS

__all__ = [
    "SOLVERS", "BASELINES", "SolveResult", "Aux", "solve", "solve_couplings", "CONVERGED",
    "MAX_ITER", "INFEASIBLE", "REGISTRY",
]


def solve_couplings(
    J, mask, x0, sizes, key, *, method: str, max_iter: int, nonempty: bool = False, d=None, staticness=None,
    h=None,
) -> SolveResult:
    """Run ``method`` on one problem given by its energy's terms (traceable; vmap for batches).

    Args:
      J: (n, n) couplings; mask (n,) players; x0 (n,) int8 start; sizes (n,); key a PRNG key.
      method: a name in REGISTRY; max_iter: its static iteration bound.
      nonempty: static; both groups must keep a player. A one-group start is first moved to
        the best labelling one flip away, and so is a one-group result; with fewer than two
        players the status is INFEASIBLE.
      d: (t, n) normalised displacements, for the methods that use them.
      staticness: (n,) where the energy does not tell the two groups apart (no field), the
        group with the larger mean of this is the static one (default: the sizes, the
        report's rule).
      h: (n,) the energy's external field (default: none, the paper's energy).
    """
    solver = REGISTRY[method]
    has_d = d is not None
    if d is None:
        if solver.needs_d:
            raise InputError(f"method {method!r} needs the displacements d")
        d = jnp.zeros((1,) + sizes.shape, sizes.dtype)
    field = jnp.zeros(sizes.shape, J.dtype) if h is None else jnp.where(mask, h, 0.0).astype(J.dtype)
    aux = Aux(d=d, sizes=sizes, field=field, has_d=has_d)
    if nonempty:
        x0 = make_nonempty(J, mask, x0, field)
    x, it, status = solver.fn(J, mask, x0, key, max_iter, aux, nonempty)
    if nonempty:
        x = make_nonempty(J, mask, x, field)
        status = jnp.where(n_players(mask) < 2, INFEASIBLE, status)
    return finish(J, mask, sizes if staticness is None else staticness, x, it, status, field if h is not None else None)


@partial(jax.jit, static_argnames=("method", "max_iter", "nonempty", "has_d", "has_h", "has_extra"))
def _solve(P, s, mask, x0, key, d, h, extra, *, method, max_iter, nonempty, has_d, has_h, has_extra):
    def one(P, s, mask, x0, key, d, h, extra):
        J = couplings(P, s, mask)
        if has_extra:
            pair = mask[:, None] & mask[None, :] & ~jnp.eye(mask.shape[0], dtype=bool)
            J = J + jnp.where(pair, 0.5 * (extra + extra.T), 0.0)
        return solve_couplings(J, mask, x0, s, key, method=method, max_iter=max_iter, nonempty=nonempty,
                               d=d if has_d else None, h=h if has_h else None)

    fn = one
    for _ in range(P.ndim - 2):
        fn = jax.vmap(fn)
    return fn(P, s, mask, x0, key, d, h, extra)


def solve(
    P,
    s,
    *,
    method: str = "seeded",
    mask=None,
    init=None,
    max_iter: int | None = None,
    seed: int = 0,
    nonempty: bool = False,
    d=None,
    field=None,
    extra_couplings=None,
) -> SolveResult:
    """Minimise the aggregation energy for propensities ``P`` and sizes ``s``.

    E(x) = sum_{i<j} J_ij [x_i != x_j] + sum_i h_i x_i with J = the paper's couplings of
    (P, s) plus ``extra_couplings`` and h = ``field`` (:mod:`dynslam_jax.core.energy`).

    Args:
      P: (..., n, n) propensities p_ij (leading axes are a batch of windows).
      s: (..., n) sizes, > 0 for players.
      method: one of :data:`SOLVERS` (or :data:`BASELINES`); default ``seeded``, the
        classifier's default.
      mask: (..., n) bool players; default all.
      init: (..., n) initial labels in {0, 1}; default all 0.
      max_iter: the method's iteration bound; default the method's own.
      seed: for randomised methods.
      nonempty: require both groups to have a player (the paper's Eq. 14); default False.
      d: (..., t, n) normalised displacements: the seeds of ``seeded`` (Eqs. 15-16; without
        them it seeds from ``init``) and the features of ``kmeans`` (required there).
      field: (..., n) external field h (the cost of labelling each player dynamic); default 0.
      extra_couplings: (..., n, n) couplings added to the pairwise ones (e.g. spatial
        coherence; symmetrised, diagonal ignored); default none.

    Returns:
      :class:`SolveResult` with labels (..., n) int8 (0 the static group: the field decides
      where there is one, else the group of larger mean size), energy, iterations and status.
    """
    if method not in REGISTRY:
        raise ConfigError(f"unknown solver {method!r}; expected one of {SOLVERS + BASELINES}")
    P = jnp.asarray(P, jnp.float32)
    s = jnp.asarray(s, jnp.float32)
    if P.ndim < 2 or P.shape[-1] != P.shape[-2] or s.shape != P.shape[:-1]:
        raise InputError(f"expected P (..., n, n) and s (..., n); got P {P.shape}, s {s.shape}")
    solver = REGISTRY[method]
    n = P.shape[-1]
    if solver.max_n is not None and n > solver.max_n:
        raise ConfigError(f"solver {method!r} takes at most {solver.max_n} players, got {n}")
    mask = jnp.ones(s.shape, bool) if mask is None else jnp.asarray(mask, bool)
    x0 = jnp.zeros(s.shape, jnp.int8) if init is None else jnp.asarray(init, jnp.int8)
    if mask.shape != s.shape or x0.shape != s.shape:
        raise InputError(f"mask {mask.shape} and init {x0.shape} must have the shape of s {s.shape}")
    batch = s.shape[:-1]
    has_d = d is not None
    if d is None:
        if solver.needs_d:
            raise ConfigError(f"solver {method!r} needs the displacements: pass d=(..., t, n)")
        d = jnp.zeros(batch + (1, n), jnp.float32)
    d = jnp.asarray(d, jnp.float32)
    if d.ndim != s.ndim + 1 or d.shape[:-2] != batch or d.shape[-1] != n:
        raise InputError(f"expected d (..., t, n) with s {s.shape}; got d {d.shape}")
    has_h = field is not None
    h = jnp.zeros(s.shape, jnp.float32) if field is None else jnp.asarray(field, jnp.float32)
    if h.shape != s.shape:
        raise InputError(f"field {h.shape} must have the shape of s {s.shape}")
    has_extra = extra_couplings is not None
    extra = jnp.zeros((1,) * P.ndim, jnp.float32) if extra_couplings is None else jnp.asarray(extra_couplings, jnp.float32)
    if has_extra and extra.shape != P.shape:
        raise InputError(f"extra_couplings {extra.shape} must have the shape of P {P.shape}")
    if not has_extra:
        extra = jnp.zeros(P.shape, jnp.float32)
    root = jax.random.PRNGKey(seed)
    keys = jax.random.split(root, max(int(np.prod(batch)), 1)).reshape(batch + root.shape)
    return _solve(P, s, mask, x0, keys, d, h, extra, method=method,
                  max_iter=solver.default_max_iter if max_iter is None else max_iter,
                  nonempty=bool(nonempty), has_d=has_d, has_h=has_h, has_extra=has_extra)

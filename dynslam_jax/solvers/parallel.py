"""Parallel ICM: every flip gain from one matrix-vector product, many players flipped at once.

Each step computes the gains g = sigma * (J sigma - h) of all players and proposes to flip, at
once, every player whose gain is at least a fraction ``a`` of the best gain (a = 0: every
improving player; a = 1: only the best). The proposal is scored exactly (one more
matrix-vector product); it is accepted if E falls by more than the tolerance (and, with
``nonempty``, both groups keep a player). Otherwise only the single best flip is made -- which
always lowers E -- and ``a`` moves halfway to 1; after an accepted proposal ``a`` halves back
towards 0. So every step lowers E, E never ends above the start, and the method stops where
no single flip gains (the same fixed points as sequential ICM): CONVERGED, or MAX_ITER after
``max_iter`` steps. It ends with the flip polish of :func:`~dynslam_jax.solvers.icm.polish`
(single flips and variable-depth passes), which also never raises E.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..core.energy import energy
from .base import MAX_ITER, flip_allowed, register
from .icm import FLIP_RTOL, POLISH_SWEEPS, polish

__all__ = ["icm_parallel", "parallel_descent"]


def parallel_descent(J, mask, x0, max_iter: int, nonempty: bool = False, field=None):
    """The parallel flips alone (before the polish): (x, steps, done)."""
    field = jnp.zeros(J.shape[:1], J.dtype) if field is None else jnp.where(mask, field, 0.0)

    def _energy(J, sigma):  # the one energy (its masked sum: no drift over the steps)
        return energy(J, (sigma > 0).astype(jnp.int8), field)

    tol = FLIP_RTOL * (jnp.sum(jnp.abs(J), axis=1) + jnp.abs(field))
    sigma = jnp.where(mask, 2.0 * x0.astype(J.dtype) - 1.0, -1.0)
    h = J @ sigma - field
    e = _energy(J, sigma)
    # A proposal must lower E by more than the summed tolerance of its players (and float
    # noise on E itself), so a rounding wobble is never taken for progress.
    e_scale = 1e-6 * (jnp.sum(jnp.abs(J)) + jnp.sum(jnp.abs(field)))

    def step(carry):
        sigma, h, e, a, it, done = carry
        g = sigma * h
        allowed = flip_allowed(mask, sigma, nonempty)
        cand = allowed & (g < -tol)
        found = jnp.any(cand)
        g_min = jnp.min(jnp.where(cand, g, 0.0))
        many = cand & (g <= a * g_min)
        sigma_p = jnp.where(many, -sigma, sigma)
        h_p = J @ sigma_p - field
        e_p = _energy(J, sigma_p)
        ok = (e_p < e - e_scale) & (jnp.sum(many) > 1)
        if nonempty:
            up = jnp.sum(mask & (sigma_p > 0))
            ok = ok & (up > 0) & (up < jnp.sum(mask))
        # Fallback: the single best flip, a guaranteed descent.
        i = jnp.argmin(jnp.where(cand, g, jnp.inf))
        new = -sigma[i]
        sigma_1 = sigma.at[i].set(new)
        h_1 = h + 2.0 * new * J[i]
        e_1 = _energy(J, sigma_1)
        sigma_n = jnp.where(ok, sigma_p, sigma_1)
        h_n = jnp.where(ok, h_p, h_1)
        e_n = jnp.where(ok, e_p, e_1)
        a_n = jnp.where(ok, 0.5 * a, 0.5 * (1.0 + a))
        keep = ~found
        return (
            jnp.where(keep, sigma, sigma_n), jnp.where(keep, h, h_n), jnp.where(keep, e, e_n),
            jnp.where(keep, a, a_n), jnp.where(keep, it, it + 1), keep,
        )

    def more(carry):
        *_, it, done = carry
        return ~done & (it < max_iter)

    init = (sigma, h, e, jnp.asarray(0.0, J.dtype), jnp.int32(0), jnp.bool_(False))
    sigma, h, e, a, it, done = jax.lax.while_loop(more, step, init)
    return (sigma > 0).astype(jnp.int8), it, done


def icm_parallel(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    del key
    field = None if aux is None else aux.field
    x, it, done = parallel_descent(J, mask, x0, max_iter, nonempty, field)
    # Its fixed points are those of single flips; the polish adds the variable-depth passes.
    x, sweeps, status = polish(J, mask, x, POLISH_SWEEPS, nonempty, field)
    return x, it + sweeps, jnp.where(done, status, MAX_ITER)


register("icm_parallel", icm_parallel)

"""Sequential single-flip descent (iterated conditional modes): the report's optimiser.

Sweeps over the players in index order (``icm``) or in a fresh random order every sweep
(``icm_random``); a player flips when that lowers E by more than a relative tolerance (1e-6 of
its coupling and field mass, so float rounding cannot make it cycle). The local fields
u = J sigma - h (the flip gain of i is sigma_i u_i) are updated in O(n) after each flip. It stops after a sweep without flips (CONVERGED) or after ``max_iter``
sweeps (MAX_ITER). E never rises. With ``nonempty`` a flip that would empty a group is not
taken (the start must then already have both groups; :func:`solve` sees to that).

Implementation: rather than visiting all n players one by one, each step jumps to the next
player (in sweep order, after the last one visited) whose flip gains, which gives exactly the
same flips in the same order -- visiting a player that does not flip changes nothing -- in
(flips + sweeps) steps of O(n) instead of n steps per sweep. The random order is a uniform
random key per player and sweep (ties have probability ~0), so the jump needs no sort.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .base import CONVERGED, MAX_ITER, first_argmin, flip_allowed, make_nonempty, register
from .methods import POLISH_SWEEPS

__all__ = ["icm_sequential", "icm_random", "polish", "kl_pass", "FLIP_RTOL", "KL_DEPTH", "POLISH_SWEEPS"]

FLIP_RTOL = 1e-6  # a flip must gain more than this fraction of the player's coupling mass


def _sweeps(J, mask, sigma, h, tol, key, max_iter, nonempty: bool, randomised: bool, sweep0):
    """Single-flip sweeps from spins sigma (fields h = J sigma) until a sweep flips nothing or
    ``max_iter`` sweeps in all (counting from ``sweep0``). Returns sigma, h, sweeps, done."""
    n = J.shape[0]
    idx = jnp.arange(n)

    def order(sweep):  # (n,) visiting order of a sweep: smaller first
        if randomised:
            return jax.random.uniform(jax.random.fold_in(key, sweep), (n,))
        return idx.astype(J.dtype)

    # carry: sigma, h, pos (visit players with order > pos), sweep (completed sweeps),
    # flipped (this sweep), done (a sweep ended without flips).
    def step(carry):
        sigma, h, pos, sweep, flipped, done = carry
        rank = order(sweep)
        allowed = flip_allowed(mask, sigma, nonempty)
        wants = allowed & (sigma * h < -tol) & (rank > pos)
        found = jnp.any(wants)
        i = first_argmin(jnp.where(wants, rank, jnp.inf))
        new = jnp.where(found, -sigma[i], sigma[i])
        h = h + jnp.where(found, 2.0 * new, 0.0) * J[i]  # J symmetric: a row is contiguous
        sigma = jnp.where(idx == i, new, sigma)  # a one-hot select: elementwise under vmap, not a scatter
        # No flip left in this sweep: the sweep ends; it converged if it flipped nothing.
        done = ~found & ~flipped
        sweep = jnp.where(found, sweep, sweep + 1)
        pos = jnp.where(found, rank[i], -1.0)
        return sigma, h, pos, sweep, found, done

    def more(carry):
        _, _, _, sweep, _, done = carry
        return ~done & (sweep < max_iter)

    init = (sigma, h, jnp.asarray(-1.0, J.dtype), sweep0, jnp.bool_(False), jnp.bool_(False))
    sigma, h, _, sweep, _, done = jax.lax.while_loop(more, step, init)
    return sigma, h, sweep, done


def kl_pass(J, mask, sigma, h, tol, depth: int, nonempty: bool, field=None):
    """One variable-depth pass (Kernighan-Lin / Fiduccia-Mattheyses): flip, one at a time and
    each at most once, the player whose flip costs least -- even if it raises E -- for
    ``depth`` flips; keep the prefix of flips with the lowest E if that is lower than the
    start by more than the tolerance. It escapes the local minima of single flips that differ
    from a lower one by a group of players (each flip alone raises E). O(depth * n).

    ``h`` are the local fields J sigma - field. Returns sigma, h and whether E fell.
    """
    idx = jnp.arange(sigma.shape[0])

    def step(carry, _):
        s, hh, locked, total = carry
        allowed = flip_allowed(mask, s, nonempty) & ~locked
        g = jnp.where(allowed, s * hh, jnp.inf)
        i = first_argmin(g)
        ok = jnp.isfinite(g[i])
        new = jnp.where(ok, -s[i], s[i])
        hh = hh + jnp.where(ok, 2.0 * new, 0.0) * J[i]
        hit = idx == i  # one-hot selects: elementwise under vmap, not scatters
        s = jnp.where(hit, new, s)
        locked = locked | hit
        total = total + jnp.where(ok, g[i], jnp.inf)
        return (s, hh, locked, total), (i, total)

    init = (sigma, h, jnp.zeros(sigma.shape, bool), jnp.asarray(0.0, J.dtype))
    _, (order, totals) = jax.lax.scan(step, init, None, length=depth)
    k = jnp.argmin(totals)
    margin = jnp.sum(jnp.where(mask, tol, 0.0)) * 1e-3 + jnp.max(tol)
    better = totals[k] < -margin
    keep = better & (jnp.arange(depth) <= k)
    toggle = jnp.zeros(sigma.shape, bool).at[order].max(keep)
    sigma = jnp.where(toggle, -sigma, sigma)
    fresh = J @ sigma if field is None else J @ sigma - field
    h = jnp.where(better, fresh, h)  # refresh the fields exactly after a multi-flip move
    return sigma, h, better


def _descend(J, mask, x0, key, max_iter, nonempty: bool, randomised: bool, depth: int = 0, field=None):
    field = jnp.zeros(J.shape[:1], J.dtype) if field is None else jnp.where(mask, field, 0.0)
    tol = FLIP_RTOL * (jnp.sum(jnp.abs(J), axis=1) + jnp.abs(field))
    sigma = jnp.where(mask, 2.0 * x0.astype(J.dtype) - 1.0, -1.0)
    h = J @ sigma - field
    sigma, h, sweep, done = _sweeps(J, mask, sigma, h, tol, key, max_iter, nonempty, randomised, jnp.int32(0))
    if depth:
        depth = min(depth, J.shape[0])

        # Where single flips are stuck, a variable-depth pass; then sweep again.
        def cond(carry):
            _, _, sweep, done, moved = carry
            return done & moved & (sweep < max_iter)

        def body(carry):
            sigma, h, sweep, done, _ = carry
            sigma, h, moved = kl_pass(J, mask, sigma, h, tol, depth, nonempty, field)
            sigma, h, sweep, done = jax.lax.cond(
                moved,
                lambda: _sweeps(J, mask, sigma, h, tol, key, max_iter, nonempty, randomised, sweep),
                lambda: (sigma, h, sweep, done),
            )
            return sigma, h, sweep, done, moved

        sigma, h, sweep, done, _ = jax.lax.while_loop(cond, body, (sigma, h, sweep, done, jnp.bool_(True)))
    x = (sigma > 0).astype(jnp.int8)
    return x, sweep, jnp.where(done, CONVERGED, MAX_ITER)


KL_DEPTH = 32  #: flips per variable-depth pass of the polish


def _field(aux):
    return None if aux is None else aux.field


def icm_sequential(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    """Sequential ICM in index order (deterministic; ``key`` unused)."""
    return _descend(J, mask, x0, key, max_iter, nonempty, randomised=False, field=_field(aux))


def icm_random(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    """ICM visiting the players in a fresh random order every sweep, then variable-depth
    passes wherever single flips are stuck."""
    return _descend(J, mask, x0, key, max_iter, nonempty, randomised=True, depth=KL_DEPTH, field=_field(aux))


def polish(J, mask, x, max_sweeps: int, nonempty: bool, field=None):
    """The flip polish: index-order ICM and variable-depth passes from labels x (made
    non-trivial first when ``nonempty``); the final step of the methods that construct or
    round a labelling. E never rises. Returns (x, sweeps, status)."""
    if nonempty:
        x = make_nonempty(J, mask, x, field)
    return _descend(J, mask, x, None, max_sweeps, nonempty, randomised=False, depth=KL_DEPTH, field=field)




register("icm", icm_sequential)
register("icm_random", icm_random)


def rounded_then_polished(continuous, cut: float):
    """A solver (the registry's signature) from a continuous minimiser ``continuous(J, mask, x0,
    steps, field)`` of ``max_iter`` steps: its result rounded (above ``cut``: dynamic), then the
    flip polish. Iterations: the steps plus the polish's sweeps."""

    def solver(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
        del key
        field = None if aux is None else aux.field
        steps = max(int(max_iter), 1)
        x = (mask & (continuous(J, mask, x0, steps, field) > cut)).astype(jnp.int8)
        x, sweeps, status = polish(J, mask, x, POLISH_SWEEPS, nonempty, field)
        return x, jnp.int32(steps) + sweeps, status

    return solver

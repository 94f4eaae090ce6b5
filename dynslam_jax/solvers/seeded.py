"""Seeded expansion: the paper's own solver (Section 3.2, Algorithm 1).

Initial groups from Eqs. 15-16: a player is static if every normalised displacement d_i^a
<= 1, dynamic if every d_i^a > 1; the others are undecided. (Without displacements -- ``solve``
called with P and s only -- the seeds are the initial labels ``init``; every player is then
seeded and the method reduces to the flip polish from ``init``.) The undecided players then
join a group one at a time by frustration (Eq. 11) towards the players already placed. Player
i joining group c frustrates itself by F_i(c) = (1/s_i) sum_{j placed, not in c} s_j p_ij and
each placed j of the other group by s_i p_ji / s_j; the sum of the two is the rise of the
total frustration E (Eq. 12 is the sum of Eq. 11 over the players), plus the field's h_i if c
is the dynamic group:

    cost_i(c) = sum_{j placed, not in c} J_ij + [c = 1] h_i.

i joins the group of lower cost (ties: static); the most confident player goes first: the
largest |cost_i(0) - cost_i(1)| relative to its coupling mass sum_j |J_ij|.

(The one-sided reading, F_i alone, was measured too: after the polish it ends in a worse
local minimum on one window of the real logs at delta0 = 5 cm; see docs/solvers.md.)

``seeded`` (a solver) ends with the flip polish; ``seeded_unpolished`` (a baseline: a
construction, not a minimiser) is the expansion alone.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .base import CONVERGED, first_argmax, register
from .icm import polish

__all__ = ["seeded_expansion", "seeded", "seeded_unpolished", "seeds"]


def seeds(mask, d):
    """(static, dynamic) seed masks by Eqs. 15-16: every d_i^a <= 1, every d_i^a > 1."""
    # an unrolled AND over the t rows is elementwise along n (vectorised); a reduction over
    # the leading axis of (t, n), with d's producers fused into it, runs ~50x slower on CPU
    static0, dynamic0 = mask, mask
    for a in range(d.shape[0]):
        static0, dynamic0 = static0 & (d[a] <= 1.0), dynamic0 & (d[a] > 1.0)
    return static0, dynamic0 & ~static0


def seeded_expansion(J, mask, static0, dynamic0, field=None):
    """Labels (n,) int8 and the number of players placed one by one.

    Args:
      J: (n, n) couplings; mask (n,) players; static0, dynamic0 (n,) bool seed groups
        (:func:`seeds`); field (n,) the energy's field (None: zero).
    """
    field = jnp.zeros(J.shape[:1], J.dtype) if field is None else jnp.where(mask, field, 0.0)
    w = J
    w_cols = J  # symmetric: row i is how player i changes everyone's costs
    mass = jnp.sum(jnp.abs(w), axis=1) + jnp.abs(field)
    mass = jnp.where(mass > 0, mass, 1.0)
    static0 = static0 & mask
    dynamic0 = dynamic0 & mask & ~static0
    x = dynamic0.astype(jnp.int8)
    placed = static0 | dynamic0
    f_to0 = w @ dynamic0.astype(J.dtype)  # cost of joining group 0 (from group 1)
    f_to1 = w @ static0.astype(J.dtype) + field  # cost of joining group 1 (from group 0)

    idx = jnp.arange(J.shape[0])

    def step(carry):
        x, placed, f_to0, f_to1, count = carry
        open_ = mask & ~placed
        conf = jnp.abs(f_to0 - f_to1) / mass
        i = first_argmax(jnp.where(open_, conf, -1.0))
        to1 = f_to1[i] < f_to0[i]
        # one-hot selects rather than x.at[i].set: elementwise under vmap, not a scatter
        x = jnp.where(idx == i, to1.astype(jnp.int8), x)
        placed = placed | (idx == i)
        f_to0 = f_to0 + jnp.where(to1, w_cols[i], 0.0)
        f_to1 = f_to1 + jnp.where(to1, 0.0, w_cols[i])
        return x, placed, f_to0, f_to1, count + 1

    def more(carry):
        _, placed, *_ = carry
        return jnp.any(mask & ~placed)

    x, placed, *_, count = jax.lax.while_loop(more, step, (x, placed, f_to0, f_to1, jnp.int32(0)))
    return x, count


def _expand(J, mask, x0, aux):
    """The expansion from the paper's seeds (the displacements), or from x0 without them."""
    field = None if aux is None else aux.field
    if aux is not None and aux.has_d and aux.d.shape[-1] == J.shape[0]:
        static0, dynamic0 = seeds(mask, aux.d)
    else:
        static0, dynamic0 = mask & (x0 == 0), mask & (x0 == 1)
    return seeded_expansion(J, mask, static0, dynamic0, field)


def seeded(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    del key
    x, placed = _expand(J, mask, x0, aux)
    x, sweeps, status = polish(J, mask, x, max_iter, nonempty, None if aux is None else aux.field)
    return x, placed + sweeps, status


def seeded_unpolished(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    del key, max_iter, nonempty  # solve() makes the result non-trivial when asked
    x, placed = _expand(J, mask, x0, aux)
    return x, placed, jnp.int32(CONVERGED)


register("seeded", seeded)
register("seeded_unpolished", seeded_unpolished)

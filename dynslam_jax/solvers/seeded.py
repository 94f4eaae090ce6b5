"""Seeded expansion: the paper's own solver (Section 3.2, Algorithm 1).

Initial groups from Eqs. 15-16: a player is static if every normalised displacement d_i^a
<= 1, dynamic if every d_i^a > 1; the others are undecided. The undecided players then join a
group one at a time by frustration (Eq. 11) towards the players already placed. Player i
joining group c frustrates itself by F_i(c) = (1/s_i) sum_{j placed, not in c} s_j p_ij and
each placed j of the other group by s_i p_ji / s_j; the sum of the two is the rise of the
total frustration E (Eq. 12 is the sum of Eq. 11 over the players):

    cost_i(c) = sum_{j placed, not in c} J_ij.

i joins the group of lower cost (ties: static); the most confident player goes first: the
largest |cost_i(0) - cost_i(1)| relative to its coupling mass sum_j |J_ij|.

(The one-sided reading, F_i alone, was measured too: after the polish it ends in a worse
local minimum on one window of the real logs at delta0 = 5 cm; see README, Solvers.)

``seeded`` (a solver) ends with the flip polish; ``seeded_unpolished`` (a baseline: a
construction, not a minimiser) is the expansion alone.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .base import CONVERGED, register
from .icm import polish

__all__ = ["seeded_expansion", "seeded", "seeded_unpolished", "POLISH_SWEEPS"]

POLISH_SWEEPS = 50  #: bound on the ICM sweeps after the expansion


def seeded_expansion(J, mask, d, sizes):
    """Labels (n,) int8 and the number of players placed one by one.

    Args:
      J: (n, n) couplings; mask (n,) players; d (t, n) normalised displacements; sizes (n,)
        (unused: the couplings hold them).
    """
    del sizes  # the costs are sums of couplings, which already hold the sizes
    w = J
    w_cols = J  # symmetric: row i is how player i changes everyone's costs
    mass = jnp.sum(jnp.abs(w), axis=1)
    mass = jnp.where(mass > 0, mass, 1.0)
    static0 = mask & jnp.all(d <= 1.0, axis=0)
    dynamic0 = mask & jnp.all(d > 1.0, axis=0) & ~static0
    x = dynamic0.astype(jnp.int8)
    placed = static0 | dynamic0
    f_to0 = w @ dynamic0.astype(J.dtype)  # cost of joining group 0 (from group 1)
    f_to1 = w @ static0.astype(J.dtype)  # cost of joining group 1 (from group 0)

    def step(carry):
        x, placed, f_to0, f_to1, count = carry
        open_ = mask & ~placed
        conf = jnp.abs(f_to0 - f_to1) / mass
        i = jnp.argmax(jnp.where(open_, conf, -1.0))
        to1 = f_to1[i] < f_to0[i]
        x = x.at[i].set(to1.astype(jnp.int8))
        placed = placed.at[i].set(True)
        f_to0 = f_to0 + jnp.where(to1, w_cols[i], 0.0)
        f_to1 = f_to1 + jnp.where(to1, 0.0, w_cols[i])
        return x, placed, f_to0, f_to1, count + 1

    def more(carry):
        _, placed, *_ = carry
        return jnp.any(mask & ~placed)

    x, placed, *_, count = jax.lax.while_loop(more, step, (x, placed, f_to0, f_to1, jnp.int32(0)))
    return x, count


def _d(aux, n):
    if aux is None or aux.d.shape[-1] != n:
        raise ValueError("the seeded expansion needs the displacements d (t, n) in aux")
    return aux.d


def seeded(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    del x0, key
    x, placed = seeded_expansion(J, mask, _d(aux, J.shape[0]), aux.sizes)
    x, sweeps, status = polish(J, mask, x, max_iter, nonempty)
    return x, placed + sweeps, status


def seeded_unpolished(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    del x0, key, max_iter, nonempty  # solve() makes the result non-trivial when asked
    x, placed = seeded_expansion(J, mask, _d(aux, J.shape[0]), aux.sizes)
    return x, placed, jnp.int32(CONVERGED)


register(
    "seeded",
    seeded,
    doc="the paper's seeds (Eqs. 15-16), undecided players placed by Eq. 11 frustration, "
        "most confident first, then ICM polish",
    default_max_iter=POLISH_SWEEPS,
    needs_d=True,
)
register(
    "seeded_unpolished",
    seeded_unpolished,
    doc="the paper's seeded expansion alone (no polish): a construction, not a minimiser",
    default_max_iter=1,
    kind="baseline",
    needs_d=True,
)

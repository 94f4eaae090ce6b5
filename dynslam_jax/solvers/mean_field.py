"""Mean-field annealing: synchronous damped updates of the marginals, then rounding and polish.

q_i is the probability that player i is in group 1. Under the mean field the cost of putting
i in group 1 rather than 0 is c_i(q) = sum_j J_ij (1 - 2 q_j) + h_i (h the energy's field),
and the update is

    q_i <- (1 - lam) q_i + lam * sigmoid(-beta * c_i(q) / r_i),   r_i = sum_j |J_ij| + |h_i|,

all players at once (one matrix-vector product per step). Dividing by r_i makes beta a
dimensionless inverse temperature per player: couplings span six orders of magnitude (sizes
are 1/sigma), so one global temperature would freeze some players and leave others at 1/2.
beta grows geometrically from BETA_START to BETA_END over the ``max_iter`` steps; the start is
the initial labels softened (q = 1/4 or 3/4: q = 1/2 everywhere is a fixed point). Then q is
rounded at 1/2 and polished by index-order ICM. E of the result is never above the rounding's.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .base import register
from .icm import rounded_then_polished

__all__ = ["mean_field", "anneal", "BETA_START", "BETA_END", "DAMPING"]

BETA_START = 0.5  #: first inverse temperature (fields are in units of each player's |J| mass)
BETA_END = 200.0  #: last inverse temperature (the marginals are then nearly 0 or 1)
DAMPING = 0.5  #: lam, the share of the new marginal taken each step


def anneal(J, mask, x0, steps: int, field=None):
    """The annealed marginals q (n,) after ``steps`` damped synchronous updates (before rounding)."""
    field = jnp.zeros(J.shape[:1], J.dtype) if field is None else jnp.where(mask, field, 0.0)
    r = jnp.sum(jnp.abs(J), axis=1) + jnp.abs(field)
    r = jnp.where(r > 0, r, 1.0)
    q = jnp.where(mask, 0.25 + 0.5 * x0.astype(J.dtype), 0.0)
    steps = max(int(steps), 1)
    ratio = (BETA_END / BETA_START) ** (1.0 / max(steps - 1, 1))

    def body(k, q):
        beta = BETA_START * ratio ** k.astype(J.dtype)
        cost = J @ (1.0 - 2.0 * q) + field
        new = jax.nn.sigmoid(-beta * cost / r)
        return jnp.where(mask, (1.0 - DAMPING) * q + DAMPING * new, 0.0)

    return jax.lax.fori_loop(0, steps, body, q)


mean_field = rounded_then_polished(anneal, 0.5)

register("mean_field", mean_field)

"""Mean-field annealing: synchronous damped updates of the marginals, then rounding and polish.

q_i is the probability that player i is in group 1. Under the mean field the cost of putting
i in group 1 rather than 0 is h_i(q) = sum_j J_ij (1 - 2 q_j), and the update is

    q_i <- (1 - lam) q_i + lam * sigmoid(-beta * h_i(q) / r_i),   r_i = sum_j |J_ij|,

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
from .icm import polish

__all__ = ["mean_field", "BETA_START", "BETA_END", "DAMPING", "POLISH_SWEEPS"]

BETA_START = 0.5  #: first inverse temperature (fields are in units of each player's |J| mass)
BETA_END = 200.0  #: last inverse temperature (the marginals are then nearly 0 or 1)
DAMPING = 0.5  #: lam, the share of the new marginal taken each step
POLISH_SWEEPS = 50  #: bound on the ICM sweeps after rounding


def mean_field(J, mask, x0, key, max_iter, aux=None, nonempty: bool = False):
    del key, aux
    r = jnp.sum(jnp.abs(J), axis=1)
    r = jnp.where(r > 0, r, 1.0)
    q = jnp.where(mask, 0.25 + 0.5 * x0.astype(J.dtype), 0.0)
    steps = max(int(max_iter), 1)
    ratio = (BETA_END / BETA_START) ** (1.0 / max(steps - 1, 1))

    def body(k, q):
        beta = BETA_START * ratio ** k.astype(J.dtype)
        h = J @ (1.0 - 2.0 * q)
        new = jax.nn.sigmoid(-beta * h / r)
        return jnp.where(mask, (1.0 - DAMPING) * q + DAMPING * new, 0.0)

    q = jax.lax.fori_loop(0, steps, body, q)
    x = (mask & (q > 0.5)).astype(jnp.int8)
    x, sweeps, status = polish(J, mask, x, POLISH_SWEEPS, nonempty)
    return x, jnp.int32(steps) + sweeps, status


register(
    "mean_field",
    mean_field,
    doc="damped synchronous mean-field updates while beta anneals, then rounding and ICM polish",
    default_max_iter=100,
)

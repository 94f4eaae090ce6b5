"""Annealed relaxation: continuous labels, optax while the temperature falls, then rounding.

Labels become u = sigmoid(z) in [0, 1]^n and E its multilinear extension

    E(u) = sum_{i<j} J_ij (u_i + u_j - 2 u_i u_j) + sum_i h_i u_i = sum_i u_i ((J 1)_i + h_i) - u' J u,

which equals E on {0, 1}^n. The objective is E(u) - T sum_i r_i H(u_i), H the binary entropy
and r_i = sum_j |J_ij| + |h_i| (so T is a dimensionless temperature per player, as in mean_field: its
stationary points are the mean-field fixed points at beta = 1/T). Adam (optax) minimises it
over the logits z for ``max_iter`` steps while T falls geometrically from T_START to T_END;
then u is rounded at 1/2 and polished by index-order ICM.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from .base import register
from .icm import rounded_then_polished

__all__ = ["annealed_relaxation", "relax", "T_START", "T_END", "LEARNING_RATE"]

T_START = 2.0  #: first temperature
T_END = 5e-3  #: last temperature
LEARNING_RATE = 0.2  #: Adam step on the logits
LOGIT_START = 1.0  #: |z| of the start (the initial labels, softened)


def relax(J, mask, x0, steps: int, field=None):
    """The logits z (n,) after ``steps`` Adam steps of the annealed relaxation (before rounding)."""
    field = jnp.zeros(J.shape[:1], J.dtype) if field is None else jnp.where(mask, field, 0.0)
    r = jnp.sum(jnp.abs(J), axis=1) + jnp.abs(field)
    c = jnp.sum(J, axis=1) + field
    steps = max(int(steps), 1)
    ratio = (T_END / T_START) ** (1.0 / max(steps - 1, 1))
    # Normalise the objective by the total coupling mass: Adam is scale-free per coordinate,
    # but a common scale keeps its epsilon meaningful on every window.
    scale = jnp.maximum(jnp.sum(r), 1e-30)

    def objective(z, temp):
        u = jax.nn.sigmoid(z)
        log_u, log_1mu = jax.nn.log_sigmoid(z), jax.nn.log_sigmoid(-z)
        entropy = -(u * log_u + (1.0 - u) * log_1mu)
        e = jnp.dot(u, c) - jnp.dot(u, J @ u)
        return (e - temp * jnp.dot(r, entropy)) / scale

    opt = optax.adam(LEARNING_RATE)
    z = jnp.where(mask, LOGIT_START * (2.0 * x0.astype(J.dtype) - 1.0), 0.0)
    state = opt.init(z)

    def body(k, carry):
        z, state = carry
        temp = T_START * ratio ** k.astype(J.dtype)
        g = jax.grad(objective)(z, temp)
        g = jnp.where(mask, g, 0.0)
        with jax.numpy_dtype_promotion("standard"):  # optax mixes Python floats and int32 counts
            updates, state = opt.update(g, state, z)
        return optax.apply_updates(z, updates), state

    z, _ = jax.lax.fori_loop(0, steps, body, (z, state))
    return z


annealed_relaxation = rounded_then_polished(relax, 0.0)

register("relaxation", annealed_relaxation)

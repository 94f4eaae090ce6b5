"""Fixed points with gradients by implicit differentiation -- the project's only use of jaxopt.

jaxopt is archived: if a JAX release breaks it, this module is the one to swap (optimistix's
``ImplicitAdjoint`` states the same idea). ``tests/test_tune.py`` checks the implicit gradient
against finite differences and against differentiating the unrolled iteration.
"""

from __future__ import annotations

from functools import partial
from typing import Any, Callable

import jax
import jax.numpy as jnp
from jaxopt import implicit_diff, linear_solve

__all__ = ["fixed_point"]


def _iterate(fun: Callable, init: jnp.ndarray, params: Any, *, max_iter: int, damping: float, tol: float) -> jnp.ndarray:
    """Damped iteration x <- (1 - damping) x + damping fun(x, params) until the step is below
    ``tol`` (max norm) or ``max_iter`` steps."""

    def cond(carry):
        _, i, step = carry
        return (i < max_iter) & (step > tol)

    def body(carry):
        x, i, _ = carry
        new = (1.0 - damping) * x + damping * fun(x, params)
        return new, i + 1, jnp.max(jnp.abs(new - x))

    x, _, _ = jax.lax.while_loop(cond, body, (init, jnp.int32(0), jnp.asarray(jnp.inf, init.dtype)))
    return x


def fixed_point(
    fun: Callable[[jnp.ndarray, Any], jnp.ndarray],
    init: jnp.ndarray,
    params: Any,
    *,
    max_iter: int = 100,
    damping: float = 0.5,
    tol: float = 1e-5,
    implicit: bool = True,
) -> jnp.ndarray:
    """x* with x* = fun(x*, params), found by damped iteration from ``init``.

    With ``implicit`` (default), the gradient with respect to ``params`` (a pytree) comes from
    the implicit function theorem at x* (a GMRES solve with I - d fun / dx), not from the
    iterations, so memory does not grow with them; ``init`` gets no gradient. With
    ``implicit=False`` exactly ``max_iter`` iterations run and are differentiated as they are
    (for tests).
    """
    run = partial(_iterate, fun, max_iter=max_iter, damping=damping, tol=tol)
    if not implicit:  # exactly max_iter steps, as a scan (reverse mode needs a static length)
        def body(x, _):
            return (1.0 - damping) * x + damping * fun(x, params), None

        return jax.lax.scan(body, init, None, length=max_iter)[0]

    def optimality(x, params):  # the named signature jaxopt matches against the solver's
        return fun(x, params)

    @implicit_diff.custom_fixed_point(optimality, solve=partial(linear_solve.solve_gmres, tol=1e-6))
    def solver(x, params):
        return run(jax.lax.stop_gradient(x), params)

    return solver(init, params)

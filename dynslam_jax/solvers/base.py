"""One interface and one result type for every energy minimiser.

A solver is a pure function of one problem,

    fn(J, mask, x0, key, max_iter) -> (x, iterations, status)

with J (n, n) symmetric couplings (zero for non-players), mask (n,) bool players, x0 (n,) int8
initial labels in {0, 1}, key a PRNG key (for randomised methods), max_iter a static bound.
It is vmapped across windows by the caller. :func:`finish` turns its labels into a
:class:`SolveResult`: non-players get 0, the group with the larger mean size becomes the static
group 0 (the report's rule), and the energy is recomputed from scratch.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax.numpy as jnp

from ..core.energy import energy

__all__ = ["SolveResult", "Solver", "CONVERGED", "MAX_ITER", "finish", "REGISTRY", "register"]

CONVERGED = 0  #: status: no move of the method lowers the energy any more
MAX_ITER = 1  #: status: stopped by the iteration bound


class SolveResult(NamedTuple):
    labels: jnp.ndarray  # (..., n) int8, 0 static group, 1 dynamic group, 0 for non-players
    energy: jnp.ndarray  # (...,) float32, E(labels)
    iterations: jnp.ndarray  # (...,) int32, the method's iterations (sweeps, steps, ...)
    status: jnp.ndarray  # (...,) int32, CONVERGED or MAX_ITER


class Solver(NamedTuple):
    name: str
    fn: Callable
    max_n: int | None  # largest problem size it accepts (None: any)
    default_max_iter: int
    doc: str


REGISTRY: dict[str, Solver] = {}


def register(name: str, fn: Callable, *, doc: str, max_n: int | None = None, default_max_iter: int = 10) -> None:
    REGISTRY[name] = Solver(name, fn, max_n, default_max_iter, doc)


def finish(J, mask, sizes, x, iterations, status) -> SolveResult:
    """Normalise a solver's labels: players only, static group = larger mean size."""
    x = jnp.where(mask, x, 0).astype(jnp.int8)
    in1 = mask & (x == 1)
    in0 = mask & (x == 0)
    n1, n0 = jnp.sum(in1, dtype=sizes.dtype), jnp.sum(in0, dtype=sizes.dtype)
    mean1 = jnp.where(n1 > 0, jnp.sum(jnp.where(in1, sizes, 0.0)) / jnp.maximum(n1, 1.0), -jnp.inf)
    mean0 = jnp.where(n0 > 0, jnp.sum(jnp.where(in0, sizes, 0.0)) / jnp.maximum(n0, 1.0), -jnp.inf)
    swap = mean1 > mean0
    x = jnp.where(swap & mask, 1 - x, x).astype(jnp.int8)
    return SolveResult(
        labels=x,
        energy=energy(J, x),
        iterations=jnp.asarray(iterations, jnp.int32),
        status=jnp.asarray(status, jnp.int32),
    )

"""One interface and one result type for every energy minimiser.

A solver is a pure function of one problem,

    fn(J, mask, x0, key, max_iter, aux, nonempty) -> (x, iterations, status)

minimising the one energy of :mod:`dynslam_jax.core.energy`, E(x) = sum_{i<j} J_ij [x_i != x_j]
+ sum_i h_i x_i, with J (n, n) symmetric couplings (zero for non-players), the field
h = ``aux.field`` (n,) (zeros: the paper's energy), mask (n,) bool players, x0 (n,) int8
initial labels in {0, 1}, key a PRNG key (for randomised methods), max_iter a static bound,
``aux`` an :class:`Aux` of per-player data (the field; the displacements, which the seeded
expansion's seeds and k-means use), and ``nonempty`` a static bool: when True the result must
put at least one player in each group ("both classes non-empty", the paper's Eq. 14). It is
vmapped across windows by the caller. :func:`finish` turns its labels into a
:class:`SolveResult`: non-players get 0; where swapping the two groups leaves E unchanged
(always without a field) the group with the larger mean ``staticness`` becomes the static
group 0 (by default the sizes: the report's rule); and the energy is recomputed from scratch.

Registered methods are of two kinds: ``"solver"`` (a minimiser: listed in ``SOLVERS``) and
``"baseline"`` (a labeller that does not minimise E: listed apart in ``BASELINES``).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax.numpy as jnp

from ..core.energy import energy, flip_gains, swap_delta

__all__ = [
    "SolveResult", "Solver", "Aux", "CONVERGED", "MAX_ITER", "INFEASIBLE", "finish", "REGISTRY",
    "register", "flip_allowed", "make_nonempty", "n_players", "first_argmax", "first_argmin",
]

from .methods import CONVERGED, INFEASIBLE, MAX_ITER, METHODS  # noqa: F401  (re-exported)
from ..errors import ConfigError


class SolveResult(NamedTuple):
    labels: jnp.ndarray  # (..., n) int8, 0 static group, 1 dynamic group, 0 for non-players
    energy: jnp.ndarray  # (...,) float32, E(labels)
    iterations: jnp.ndarray  # (...,) int32, the method's iterations (sweeps, steps, ...)
    status: jnp.ndarray  # (...,) int32, CONVERGED, MAX_ITER or INFEASIBLE


class Aux(NamedTuple):
    """Per-player data besides the couplings, for the methods that use it."""

    d: jnp.ndarray  # (t, n) normalised displacements d_i^a (0 for non-players); t >= 1
    sizes: jnp.ndarray  # (n,) sizes s_i (> 0 for players)
    field: jnp.ndarray  # (n,) external field h_i of the energy (0 for non-players)
    has_d: bool = True  # static: d holds real displacements (False: zeros, none were given)


class Solver(NamedTuple):
    name: str
    fn: Callable
    max_n: int | None  # largest problem size it accepts (None: any)
    default_max_iter: int
    doc: str
    kind: str  # "solver" (a minimiser) or "baseline"
    needs_d: bool  # uses Aux.d (solve() then requires the displacements)


REGISTRY: dict[str, Solver] = {}


def register(name: str, fn: Callable) -> None:
    """Attach the code ``fn`` to the method ``name`` declared in :data:`~.methods.METHODS`."""
    if name not in METHODS:
        raise ConfigError(f"method {name!r} is not declared in dynslam_jax.solvers.methods.METHODS")
    m = METHODS[name]
    REGISTRY[name] = Solver(name, fn, m.max_n, m.default_max_iter, m.doc, m.kind, m.needs_d)


def first_argmax(v: jnp.ndarray) -> jnp.ndarray:
    """``jnp.argmax(v)`` of a vector (n,): the first index of the largest value (of the first
    NaN, if any), as a max and a min over plain reductions: XLA vectorises those, where it runs
    the (value, index) reduction of argmax element by element (~3x slower on CPU, and the
    solvers' loops take one per step)."""
    return _first_of(v, jnp.max(v))


def first_argmin(v: jnp.ndarray) -> jnp.ndarray:
    """``jnp.argmin(v)`` of a vector (n,) by plain reductions (see :func:`first_argmax`)."""
    return _first_of(v, jnp.min(v))


def _first_of(v: jnp.ndarray, extreme: jnp.ndarray) -> jnp.ndarray:
    """The first index where ``v`` equals ``extreme`` or is NaN."""
    hit = (v == extreme) | (v != v)
    return jnp.min(jnp.where(hit, jnp.arange(v.shape[0], dtype=jnp.int32), v.shape[0])).astype(jnp.int32)


def n_players(mask) -> jnp.ndarray:
    return jnp.sum(mask, dtype=jnp.int32)


def flip_allowed(mask, sigma, nonempty: bool):
    """(n,) bool: players whose single flip keeps both groups non-empty (all players if not
    ``nonempty``). ``sigma`` (n,) spins in {-1, +1}."""
    if not nonempty:
        return mask
    up = jnp.sum(mask & (sigma > 0))
    down = jnp.sum(mask & (sigma < 0))
    return mask & jnp.where(sigma > 0, up > 1, down > 1)


def make_nonempty(J, mask, x, h=None):
    """x unchanged if both groups have a player (or there are < 2 players); otherwise the
    labelling one flip away with the lowest energy (the player whose flip costs least)."""
    x = jnp.where(mask, x, 0).astype(jnp.int8)
    ones = jnp.sum(mask & (x == 1))
    n = n_players(mask)
    trivial = (n >= 2) & ((ones == 0) | (ones == n))
    gains = jnp.where(mask, flip_gains(J, x, h), jnp.inf)
    i = jnp.argmin(gains)
    return jnp.where(trivial, x.at[i].set(1 - x[i]), x).astype(jnp.int8)


def finish(J, mask, sizes, x, iterations, status, h=None) -> SolveResult:
    """Normalise a solver's labels: players only; of the two orientations of the groups, the
    one with the static group (0) of larger mean ``sizes`` (any staticness score) wherever the
    swap leaves E unchanged -- always without a field; with one, only if the field's part of
    E is unchanged too (within float tolerance), so the minimiser's choice stands."""
    x = jnp.where(mask, x, 0).astype(jnp.int8)
    in1 = mask & (x == 1)
    in0 = mask & (x == 0)
    n1, n0 = jnp.sum(in1, dtype=sizes.dtype), jnp.sum(in0, dtype=sizes.dtype)
    mean1 = jnp.where(n1 > 0, jnp.sum(jnp.where(in1, sizes, 0.0)) / jnp.maximum(n1, 1.0), -jnp.inf)
    mean0 = jnp.where(n0 > 0, jnp.sum(jnp.where(in0, sizes, 0.0)) / jnp.maximum(n0, 1.0), -jnp.inf)
    swap = mean1 > mean0
    if h is not None:
        # max(J, -J) = |J| (the sign of a zero aside, which no sum of magnitudes sees): a second
        # expression of it, so that XLA does not materialise |J| (n, n) to share it with the
        # solvers' row sums of |J|, and fuses each into its own reduction
        tol = 1e-6 * (jnp.sum(jnp.abs(h)) + 0.5 * jnp.sum(jnp.maximum(J, -J))) + 1e-30
        # unchanged, not lowered: a swap that lowers E would replace the minimiser's answer by one
        # it did not descend to (no longer a local minimum of single flips)
        swap = swap & (jnp.abs(swap_delta(x, mask, h)) <= tol)
    x = jnp.where(swap & mask, 1 - x, x).astype(jnp.int8)
    return SolveResult(
        labels=x,
        energy=energy(J, x, h),
        iterations=jnp.asarray(iterations, jnp.int32),
        status=jnp.asarray(status, jnp.int32),
    )

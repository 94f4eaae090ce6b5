"""What each energy minimiser is, apart from its code: name, kind, bounds and what it reads.

A leaf module (no JAX, no other import of the package): :class:`~dynslam_jax.config.Params`
checks solver names against it, ``Params.inert()`` and the pipeline read what a method needs
from its entry, and the command line lists the names, all without importing JAX. The code of a
method registers itself against its entry (:func:`dynslam_jax.solvers.base.register`).
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["Method", "METHODS", "SOLVERS", "BASELINES", "CONVERGED", "MAX_ITER", "INFEASIBLE", "MAX_EXACT_N",
           "POLISH_SWEEPS"]

CONVERGED = 0  #: status: no move of the method lowers the energy any more
MAX_ITER = 1  #: status: stopped by the iteration bound
INFEASIBLE = 2  #: status: both groups were asked to be non-empty but there are < 2 players

MAX_EXACT_N = 20  #: largest problem the exact enumeration takes (2^20 labellings)
POLISH_SWEEPS = 50  #: ICM sweeps of the polish after a construction or a relaxation


class Method(NamedTuple):
    name: str
    doc: str
    kind: str = "solver"  #: "solver" (a minimiser: in SOLVERS) or "baseline" (in BASELINES)
    max_n: int | None = None  #: largest problem size it accepts (None: any)
    default_max_iter: int = 10  #: its iteration bound unless the caller gives one
    needs_d: bool = False  #: reads the displacements (solve() then requires them)
    uses_start: bool = False  #: starts from the initial labels (Params.init, init_threshold act)
    counts_sweeps: bool = False  #: its bound is Params.max_sweeps (sweeps of single flips)
    uses_energy: bool = True  #: its labels depend on the energy's terms (False: a labeller that ignores them)


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("icm", "sequential single flips in index order from the initial labels (the report's optimiser)",
           default_max_iter=10, uses_start=True, counts_sweeps=True),
    Method("icm_random", "single flips in a fresh random order every sweep, then variable-depth passes",
           default_max_iter=50, uses_start=True, counts_sweeps=True),
    Method("icm_parallel", "parallel flips of the best improving players, a step kept only if E falls, "
                           "else the single best flip", default_max_iter=1000, uses_start=True),
    Method("mean_field", "damped synchronous mean-field updates while beta anneals, then rounding and ICM polish",
           default_max_iter=100, uses_start=True),
    Method("relaxation", "multilinear relaxation + per-player entropy, Adam while the temperature anneals, "
                         "then rounding and ICM polish", default_max_iter=200, uses_start=True),
    Method("seeded", "the paper's seeds (Eqs. 15-16), undecided players placed by Eq. 11 frustration, "
                     "most confident first, then ICM polish", default_max_iter=POLISH_SWEEPS),
    Method("seeded_unpolished", "the paper's seeded expansion alone (no polish): a construction, not a minimiser",
           kind="baseline", default_max_iter=1),
    Method("exact", f"enumeration of every labelling; at most {MAX_EXACT_N} variables", max_n=MAX_EXACT_N,
           default_max_iter=1),
    Method("kmeans", "k-means (k = 2) on the players' displacement vectors", kind="baseline", default_max_iter=50,
           needs_d=True, uses_energy=False),
    Method("threshold", "the initial labels alone (no optimisation)", kind="baseline", default_max_iter=1,
           uses_start=True, uses_energy=False),
)}

#: Names of the minimisers, for ``solve(method=...)`` and ``--solver``.
SOLVERS: tuple[str, ...] = tuple(k for k, v in METHODS.items() if v.kind == "solver")
#: Names of the baselines (not minimisers), also accepted by ``solve(method=...)``.
BASELINES: tuple[str, ...] = tuple(k for k, v in METHODS.items() if v.kind == "baseline")

"""Energy minimisers behind one interface: :func:`solve`, the names in :data:`SOLVERS`
(minimisers) and :data:`BASELINES` (labellers that do not minimise E).

What each method is and reads (:mod:`.methods`) needs no JAX; ``solve``, ``solve_couplings``,
``REGISTRY`` and the result types import the methods' code on first use (PEP 562), so that
``Params`` and ``dynslam --help`` check and list solver names without importing JAX.
"""

from __future__ import annotations

import importlib

from .methods import BASELINES, CONVERGED, INFEASIBLE, MAX_ITER, METHODS, SOLVERS, Method

__all__ = [
    "SOLVERS", "BASELINES", "METHODS", "Method", "SolveResult", "Aux", "solve", "solve_couplings", "CONVERGED",
    "MAX_ITER", "INFEASIBLE", "REGISTRY",
]

_LAZY = ("SolveResult", "Aux", "solve", "solve_couplings", "REGISTRY")


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(".api", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))

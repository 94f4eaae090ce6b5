"""One window, features -> energy -> solve -> labels, and one scan's map energy the same way
(pure jnp, traceable; the log-level loops are :mod:`dynslam_jax.pipeline`'s, the surrogates
:mod:`dynslam_jax.tune`'s, the online loop :mod:`dynslam_jax.online.stream`'s).

* :func:`window_features_for` -- the features of one 2D window by the association ``params``
  names (projective or nearest endpoint);
* :func:`player_evidence`, :func:`initial_labels` -- each player's own evidence and the
  threshold (or the paper's Eqs. 15-16) start;
* :func:`label_window` -- the energy's terms, the start and the solver: labels of one window
  (2D or 3D);
* :func:`label_map` -- the map energy of one scan from its long-horizon matches;
* :func:`static_options`, :func:`map_options` -- the compiled-in options of both, from a
  :class:`~dynslam_jax.config.Params`.
"""

from __future__ import annotations

import jax.numpy as jnp

from .config import NumericParams, Params
from .core.energy import energy_terms
from .core.features import WindowFeatures, observed_median, window_features
from .core.permanence import FAR_M, long_evidence, map_energy_terms
from .core.projective import projective_features
from .solvers import solve_couplings
from .solvers.methods import METHODS

__all__ = ["player_evidence", "initial_labels", "window_features_for", "label_window", "label_map", "static_options",
           "map_options", "max_iter_for", "SOLVE_OPTIONS", "ASSOC_OPTIONS"]


def player_evidence(feats: WindowFeatures, evidence: str) -> jnp.ndarray:
    """(n,) a player's own evidence of motion: the 'mean' or the 'median' of its normalised
    displacements over the observing companions."""
    return feats.mean_d if evidence == "mean" else observed_median(feats.d, feats.observed)


def initial_labels(feats: WindowFeatures, mode: str, threshold, evidence=None) -> jnp.ndarray:
    """(n,) int8 starting labels of one window.

    'threshold': dynamic iff the player's evidence (default its mean normalised displacement)
    exceeds ``threshold`` (report). 'paper': Eqs. 15-16 -- static if every d <= 1, dynamic if
    every d > 1; the undecided by the threshold.
    """
    by_threshold = (feats.mean_d if evidence is None else evidence) > threshold
    if mode == "paper":
        all_static = jnp.all(feats.d <= 1.0, axis=0)
        all_dynamic = jnp.all(feats.d > 1.0, axis=0)
        by_threshold = jnp.where(all_static, False, jnp.where(all_dynamic, True, by_threshold))
    return (by_threshold & feats.player).astype(jnp.int8)


def window_features_for(batch_row, angles, num: NumericParams, *, association, search_beams, align_iterations):
    """Features of one 2D window by the association the parameters name."""
    if association == "projective":
        return projective_features(*batch_row, angles, num, search_beams=search_beams,
                                   align_iterations=align_iterations)
    return window_features(*batch_row, angles, num)


def label_window(feats: WindowFeatures, valid_ref, num: NumericParams, key, *, solver, max_iter, init,
                 unmatched, static_group, nonempty=False, ordered=True, smooth_span=2, evidence="mean",
                 pair_normalise=False):
    """The energy's terms, initial labels and the solver for one window's features (2D or 3D).

    ``ordered``: the players are the beams of one ordered 2D scan (neighbours for the spatial
    coherence along the scan), else unordered points (3D: neighbours by distance).

    Returns labels (n,) int8 of the reference points, energy, iterations, status, players.
    """
    own = player_evidence(feats, evidence)
    terms = energy_terms(feats, num, ordered=ordered, span=smooth_span, evidence=own, pair_normalise=pair_normalise)
    x0 = initial_labels(feats, init, num.init_threshold, own)
    # where the energy cannot tell the groups apart, the one with the larger mean of this is static
    staticness = feats.sizes if static_group == "size" else -own
    res = solve_couplings(terms.J, feats.player, x0, feats.sizes, key, method=solver, max_iter=max_iter,
                          nonempty=nonempty, d=feats.d, staticness=staticness, h=terms.h)
    other = jnp.int8(1 if unmatched == "dynamic" else 0)
    labels = jnp.where(valid_ref, jnp.where(feats.player, res.labels, other), jnp.int8(-1))
    return labels.astype(jnp.int8), res.energy, res.iterations, res.status, jnp.sum(feats.player, dtype=jnp.int32)


def label_map(m, valid, motion, num: NumericParams, key, *, solver, max_iter, smooth_span, nonempty=False,
              ordered=True):
    """Map labels (n,) int8 of one scan from its long-horizon matches ``m``
    (:class:`~dynslam_jax.core.permanence.MapMatches`) and window labels ``motion`` (n,) 0/1:
    the map energy (:func:`~dynslam_jax.core.permanence.map_energy_terms`) minimised by
    ``solver`` from its threshold start. Returns labels (1 not permanent, 0 permanent, -1 no
    return), energy, iterations, status. ``ordered``: the beams of one 2D scan; else a cloud's
    players (coherence by distance)."""
    terms = map_energy_terms(m.points, valid, long_evidence(m, num), motion, num, span=smooth_span, ordered=ordered)
    x0 = (valid & (terms.h < 0)).astype(jnp.int8)
    d = None
    if METHODS[solver].needs_d:  # k-means clusters the long-horizon distances (map deltas)
        delta = num.map_delta0_m + (num.map_delta_per_range + num.map_delta_per_turn * m.turn[:, None]) * m.rho
        d = jnp.where(m.observed, jnp.minimum(m.dist, FAR_M) / delta, 0.0)
    res = solve_couplings(terms.J, valid, x0, jnp.ones(valid.shape, terms.J.dtype), key, method=solver,
                          max_iter=max_iter, nonempty=nonempty, d=d, staticness=-terms.h, h=terms.h)
    labels = jnp.where(valid, res.labels, jnp.int8(-1))
    return labels.astype(jnp.int8), res.energy, res.iterations, res.status


SOLVE_OPTIONS = ("solver", "max_iter", "init", "unmatched", "static_group", "nonempty", "smooth_span", "evidence",
          "pair_normalise")
ASSOC_OPTIONS = ("association", "search_beams", "align_iterations")


def static_options(params: Params) -> dict:
    """The static (compiled-in) options of :func:`classify_windows` from ``params``."""
    return dict(solver=params.solver, max_iter=max_iter_for(params), init=params.init, unmatched=params.unmatched,
                static_group=params.static_group, nonempty=params.nonempty, smooth_span=params.smooth_span,
                evidence=params.evidence, pair_normalise=params.pair_normalise,
                association=params.association,
                search_beams=params.search_beams, align_iterations=params.align_iterations)


def max_iter_for(params: Params) -> int:
    """The solver's iteration bound: ``max_sweeps`` for the sweep-based descents, the
    method's own default for the others."""
    method = METHODS[params.solver]
    return params.max_sweeps if method.counts_sweeps else method.default_max_iter


def map_options(params: Params) -> dict:
    """The static options of :func:`classify_map_windows` from ``params`` (the map energy's
    solver: ``map_solver``, or ``solver``'s)."""
    solver = params.map_solver or params.solver
    return dict(solver=solver, max_iter=max_iter_for(params.replace(solver=solver)), smooth_span=params.smooth_span,
                search_beams=params.search_beams)

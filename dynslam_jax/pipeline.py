"""Log -> windows -> batched features and solve -> per-beam labels. No printing, no files."""

from __future__ import annotations

from functools import partial
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .config import NumericParams, Params
from .core.energy import couplings
from .core.features import WindowFeatures, window_features
from .core.projective import projective_features
from .core.windows import WindowBatch, gather_windows, window_indices
from .errors import ConfigError
from .log import LaserLog
from .solvers import solve_couplings
from .solvers.base import REGISTRY

__all__ = ["Classification", "classify", "classify_log", "initial_labels", "classify_windows"]


class Classification(NamedTuple):
    """What :func:`classify_log` returns: labels per beam and per-window solver figures."""

    labels: np.ndarray  # (n_scans, n_beams) int8: 0 static, 1 dynamic, -1 no return
    energy: np.ndarray  # (n_scans,) float32 energy reached in the scan's window
    iterations: np.ndarray  # (n_scans,) int32 solver iterations
    status: np.ndarray  # (n_scans,) int32 solver status (0 converged)
    n_players: np.ndarray  # (n_scans,) int32 players in the scan's window
    params: Params


def initial_labels(feats: WindowFeatures, mode: str, threshold) -> jnp.ndarray:
    """(n,) int8 starting labels of one window.

    'threshold': dynamic iff the mean normalised displacement exceeds ``threshold`` (report).
    'paper': Eqs. 15-16 -- static if every d <= 1, dynamic if every d > 1; the undecided by
    the threshold.
    """
    by_threshold = feats.mean_d > threshold
    if mode == "paper":
        all_static = jnp.all(feats.d <= 1.0, axis=0)
        all_dynamic = jnp.all(feats.d > 1.0, axis=0)
        by_threshold = jnp.where(all_static, False, jnp.where(all_dynamic, True, by_threshold))
    return (by_threshold & feats.player).astype(jnp.int8)


def window_features_for(batch_row, angles, num: NumericParams, *, association, search_beams, align_iterations):
    """Features of one window by the association the parameters name."""
    if association == "projective":
        return projective_features(*batch_row, angles, num, search_beams=search_beams,
                                   align_iterations=align_iterations)
    return window_features(*batch_row, angles, num)


def _classify_one(batch_row, angles, num: NumericParams, key, *, solver, max_iter, init, unmatched, static_group, **assoc):
    ranges_ref, valid_ref = batch_row[0], batch_row[1]
    feats = window_features_for(batch_row, angles, num, **assoc)
    J = couplings(feats.propensity, feats.sizes, feats.player)
    x0 = initial_labels(feats, init, num.init_threshold)
    # the group with the larger mean of this score is the static one
    staticness = feats.sizes if static_group == "size" else -feats.mean_d
    res = solve_couplings(J, feats.player, x0, staticness, key, method=solver, max_iter=max_iter)
    other = jnp.int8(1 if unmatched == "dynamic" else 0)
    labels = jnp.where(valid_ref, jnp.where(feats.player, res.labels, other), jnp.int8(-1))
    return labels.astype(jnp.int8), res.energy, res.iterations, res.status, jnp.sum(feats.player, dtype=jnp.int32)


_STATIC = ("solver", "max_iter", "init", "unmatched", "static_group", "association", "search_beams", "align_iterations")


def static_options(params: Params) -> dict:
    """The static (compiled-in) options of :func:`classify_windows` from ``params``."""
    return dict(solver=params.solver, max_iter=params.max_sweeps, init=params.init, unmatched=params.unmatched,
                static_group=params.static_group,
                association=params.association, search_beams=params.search_beams,
                align_iterations=params.align_iterations)


@partial(jax.jit, static_argnames=_STATIC)
def classify_windows(batch: WindowBatch, angles, num: NumericParams, keys, **static):
    """Labels of the reference beams of a batch of windows (compiled once per shape).

    Args:
      batch: a :class:`WindowBatch` of C windows.
      angles: (B,) beam angles, radians.
      num: numeric parameters, float32 scalars (traced: changing them does not recompile).
      keys: (C, 2) PRNG keys, one per window.

    Returns:
      labels (C, B) int8, energy (C,), iterations (C,), status (C,), n_players (C,).
    """
    fn = partial(_classify_one, **static)
    return jax.vmap(fn, in_axes=(0, None, None, 0))(tuple(batch), angles, num, keys)


def _chunk_size(n_windows: int, chunk_windows: int) -> int:
    """Windows per compiled batch: the configured chunk, or the next power of two below it
    for short logs (a handful of shapes, never one per log length)."""
    size = 1
    while size < min(n_windows, chunk_windows):
        size *= 2
    return min(size, chunk_windows)


def classify_log(
    log: LaserLog,
    params: Params | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    seed: int = 0,
) -> Classification:
    """Classify every beam of every scan of ``log``.

    Windows are processed in chunks of ``params.chunk_windows`` (the last padded), so memory
    is bounded whatever the log's length and every chunk reuses one compiled program.
    ``progress(done, total)`` is called after each chunk, with scans as the unit.
    """
    params = params or Params()
    solver = REGISTRY[params.solver]
    if solver.max_n is not None and log.n_beams > solver.max_n:
        raise ConfigError(
            f"solver {params.solver!r} takes at most {solver.max_n} players; the log has {log.n_beams} beams"
        )
    ref, nbr = window_indices(log.n_scans, params.window)
    n = len(ref)
    chunk = _chunk_size(n, params.chunk_windows)
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    num = params.numeric()
    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    static = static_options(params)

    outs = []
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        batch = gather_windows(log, ref[start:stop], nbr[start:stop], pad_to=chunk)
        k = keys[start:stop]
        if stop - start < chunk:
            k = jnp.concatenate([k, jnp.zeros((chunk - (stop - start),) + k.shape[1:], k.dtype)])
        res = classify_windows(batch, angles, num, k, **static)
        outs.append(tuple(np.asarray(a)[: stop - start] for a in res))
        if progress is not None:
            progress(stop, n)
    labels, energy, iterations, status, n_players = (np.concatenate(x) for x in zip(*outs))
    return Classification(labels, energy, iterations, status, n_players, params)


def classify(log: LaserLog, params: Params | None = None, **overrides) -> np.ndarray:
    """(n_scans, n_beams) int8 labels of ``log``: 0 static, 1 dynamic, -1 no return.

    ``overrides`` are parameter names of :class:`~dynslam_jax.Params` (e.g. ``window=10``).
    """
    params = (params or Params()).replace(**overrides) if overrides else (params or Params())
    return classify_log(log, params).labels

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


def _classify_one(batch_row, angles, num: NumericParams, key, *, solver, max_iter, init, unmatched, nonempty):
    ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, travelled = batch_row
    feats = window_features(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, travelled, angles, num)
    J = couplings(feats.propensity, feats.sizes, feats.player)
    x0 = initial_labels(feats, init, num.init_threshold)
    res = solve_couplings(J, feats.player, x0, feats.sizes, key, method=solver, max_iter=max_iter,
                          nonempty=nonempty, d=feats.d)
    other = jnp.int8(1 if unmatched == "dynamic" else 0)
    labels = jnp.where(valid_ref, jnp.where(feats.player, res.labels, other), jnp.int8(-1))
    return labels.astype(jnp.int8), res.energy, res.iterations, res.status, jnp.sum(feats.player, dtype=jnp.int32)


@partial(jax.jit, static_argnames=("solver", "max_iter", "init", "unmatched", "nonempty"))
def classify_windows(
    batch: WindowBatch, angles, num: NumericParams, keys, *, solver, max_iter, init, unmatched, nonempty=False
):
    """Labels of the reference beams of a batch of windows (compiled once per shape).

    Args:
      batch: a :class:`WindowBatch` of C windows.
      angles: (B,) beam angles, radians.
      num: numeric parameters, float32 scalars (traced: changing them does not recompile).
      keys: (C, 2) PRNG keys, one per window.

    Returns:
      labels (C, B) int8, energy (C,), iterations (C,), status (C,), n_players (C,).
    """
    fn = partial(_classify_one, solver=solver, max_iter=max_iter, init=init, unmatched=unmatched, nonempty=nonempty)
    return jax.vmap(fn, in_axes=(0, None, None, 0))(tuple(batch), angles, num, keys)


def _max_iter(params: Params) -> int:
    """The solver's iteration bound: ``max_sweeps`` for the sweep-based descents (the
    default ICM's bound, unchanged), the method's own default for the others."""
    if params.solver in ("icm", "icm_random"):
        return params.max_sweeps
    return REGISTRY[params.solver].default_max_iter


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
    static = dict(solver=params.solver, max_iter=_max_iter(params), init=params.init,
                  unmatched=params.unmatched, nonempty=params.nonempty)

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

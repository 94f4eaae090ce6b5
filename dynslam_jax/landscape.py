"""The whole energy landscape of small windows, by enumeration (numpy, float64).

For a window cut down to n <= 20 players (:func:`small_window`), every one of the 2^n
labellings is scored (:func:`enumerate_energies`); on that table the local minima under single
flips, their basins under steepest single-flip descent, and Hamming distances are plain array
operations. These are the functions the notebooks in ``notebooks/`` plot; they are for study
and tests, not for the classifier.

The energy is the classifier's (:mod:`dynslam_jax.core.energy`): E(x) = sum_{i<j} J_ij
[x_i != x_j] + sum_i h_i x_i. A labelling is coded as an integer: bit i of ``code`` is the label
of player i. Without a field (h = 0: the paper's energy) E is invariant under swapping the two
groups, so labelling ``c`` and its complement ``c ^ (2^n - 1)`` have the same energy, and every
minimum appears twice; a *partition* is the pair of them. With a field every labelling is its
own state.
"""

from __future__ import annotations

import os
from functools import partial
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .classifier import initial_labels, player_evidence, window_features_for
from .config import Params
from .core.features import WindowFeatures
from .core.windows import gather_windows, window_indices
from .errors import ConfigError, InputError
from .log import LaserLog

__all__ = [
    "MAX_ENUM_N", "SmallWindow", "small_window", "stack_windows", "start_labels", "couplings_np",
    "energy_np", "enumerate_energies", "labels_to_code", "code_to_labels", "hamming", "local_minima",
    "descent_basins", "Landscape", "landscape", "solver_trajectory", "find_data",
]

MAX_ENUM_N = 20  #: largest number of players whose 2^n labellings are enumerated
_BLOCK = 1 << 14  # labellings scored per numpy step


# ------------------------------------------------------------------------------ small windows


class SmallWindow(NamedTuple):
    """One window of a scan, cut down to n chosen players (arrays of the players only)."""

    P: np.ndarray  # (n, n) float64 propensities p_ij
    sizes: np.ndarray  # (n,) float64 s_i > 0
    d: np.ndarray  # (t, n) float64 normalised displacements
    mean_d: np.ndarray  # (n,) float64 mean over the window of d
    J: np.ndarray  # (n, n) float64 couplings of the classifier's energy (pairwise + coherence)
    x0: np.ndarray  # (n,) int8 the classifier's initial labels (params.init, init_threshold)
    beams: np.ndarray  # (n,) int64 beam index of each player in the reference scan
    truth: np.ndarray  # (n,) int8 true labels (1 dynamic), -1 where no truth was given
    scan: int  # the reference scan
    n_players: int  # players of the whole window (before the cut)
    h: np.ndarray  # (n,) float64 the energy's field (zeros: the paper's energy)
    extra: np.ndarray  # (n, n) float64 J - couplings_np(P, sizes): pair weight and coherence (0: paper)


@partial(jax.jit, static_argnames=("association", "search_beams", "align_iterations"))
def _features(row, angles, num, *, association, search_beams, align_iterations):

    return window_features_for(row, angles, num, association=association, search_beams=search_beams,
                               align_iterations=align_iterations)


def small_window(
    log: LaserLog,
    scan: int,
    params: Params | None = None,
    *,
    n_players: int = 14,
    truth: np.ndarray | None = None,
    dynamic_share: float = 0.5,
    seed: int = 0,
) -> SmallWindow:
    """The window of reference scan ``scan`` (as :func:`~dynslam_jax.classify_log` forms it
    with ``params``), cut down to ``n_players`` of its players.

    The features are those of the whole window; the cut keeps the chosen players' rows and
    columns (propensities and sizes of a player depend only on its own displacements, so the
    energy of the cut problem is the window's energy restricted to those players). Players are
    drawn at random (``seed``); with ``truth`` (n_scans, n_beams) up to ``dynamic_share`` of
    them are drawn from the truly dynamic players, so that both classes appear.

    Raises:
      InputError: the window has fewer than ``n_players`` players, or ``scan`` is out of range.
      ConfigError: ``n_players`` is not in 1..MAX_ENUM_N.
    """
    params = params or Params()
    if not 1 <= n_players <= MAX_ENUM_N:
        raise ConfigError(f"n_players={n_players}: expected 1..{MAX_ENUM_N} (labellings are enumerated)")
    if not 0 <= scan < log.n_scans:
        raise InputError(f"{log.source}: scan {scan} out of range 0..{log.n_scans - 1}")
    ref, nbr = window_indices(log.n_scans, params.window, params.window_placement)
    batch = gather_windows(log, ref[scan:scan + 1], nbr[scan:scan + 1])
    row = tuple(jnp.asarray(a[0]) for a in batch)
    feats = _features(row, jnp.asarray(log.beam_angles_rad, jnp.float32), params.numeric(),
                      association=params.association, search_beams=params.search_beams,
                      align_iterations=params.align_iterations)
    player = np.asarray(feats.player)
    cand = np.flatnonzero(player)
    if len(cand) < n_players:
        raise InputError(f"{log.source}: scan {scan}'s window has {len(cand)} players, fewer than {n_players}")
    rng = np.random.default_rng(seed)
    lab = np.full(log.n_beams, -1, np.int8) if truth is None else np.asarray(truth[scan], np.int8)
    dyn = cand[lab[cand] == 1]
    k = min(len(dyn), int(round(dynamic_share * n_players))) if truth is not None else 0
    first = rng.choice(dyn, size=k, replace=False) if k else np.zeros(0, np.int64)
    rest = rng.choice(np.setdiff1d(cand, first), size=n_players - k, replace=False)
    beams = np.sort(np.concatenate([first, rest]).astype(np.int64))
    P = np.asarray(feats.propensity, np.float64)[np.ix_(beams, beams)]
    sizes = np.asarray(feats.sizes, np.float64)[beams]
    d = np.asarray(feats.d, np.float64)[:, beams]
    mean_d = np.asarray(feats.mean_d, np.float64)[beams]
    extra, h, own = _terms(feats, params)
    extra = extra[np.ix_(beams, beams)]
    w = SmallWindow(P=P, sizes=sizes, d=d, mean_d=mean_d, J=couplings_np(P, sizes) + extra,
                    x0=np.zeros(n_players, np.int8), beams=beams, truth=lab[beams], scan=int(scan),
                    n_players=int(len(cand)), h=h[beams], extra=extra)
    x0 = (own[beams] > params.init_threshold).astype(np.int8) if params.init == "threshold" else \
        start_labels(w, params.init_threshold, params.init)
    return w._replace(x0=x0)


def _terms(feats, params: Params):
    """(extra couplings, h, evidence) of a whole window as the classifier builds them, float64:
    the classifier's J is couplings_np(P, sizes) + extra, extra = (pair_weight - 1) times the
    pairwise couplings plus the coherence couplings (exactly 0 for the paper's energy)."""
    from .core.energy import couplings, energy_terms, scan_neighbours

    own = player_evidence(feats, params.evidence)
    t = energy_terms(feats, params.numeric(), ordered=True, span=params.smooth_span, evidence=own)
    Jp = np.asarray(couplings(feats.propensity, feats.sizes, feats.player), np.float64)
    A = np.asarray(scan_neighbours(feats.points, feats.player, params.smooth_radius_m, params.smooth_per_range,
                                   params.smooth_span), np.float64)
    e = np.asarray(own, np.float64)
    A = A * np.exp(-np.abs(e[:, None] - e[None, :]) / params.smooth_contrast)
    extra = (params.pair_weight - 1.0) * Jp + params.smooth_weight * float(t.scale) * A
    return extra, np.asarray(t.h, np.float64), np.asarray(own, np.float64)


def start_labels(w: SmallWindow, threshold: float, mode: str = "threshold") -> np.ndarray:
    """(n,) int8 the classifier's initial labels of ``w``'s players at ``threshold``
    (:func:`dynslam_jax.classifier.initial_labels`, ``mode`` 'threshold' or 'paper')."""

    n = len(w.sizes)
    f = WindowFeatures(player=jnp.ones(n, bool), d=jnp.asarray(w.d, jnp.float32),
                       mean_d=jnp.asarray(w.mean_d, jnp.float32), sizes=jnp.asarray(w.sizes, jnp.float32),
                       propensity=jnp.asarray(w.P, jnp.float32))
    return np.asarray(initial_labels(f, mode, jnp.float32(threshold)), np.int8)


def stack_windows(windows: list[SmallWindow]) -> SmallWindow:
    """Windows of the same n and t stacked along a leading axis (scan, n_players: (W,))."""
    shapes = {(w.d.shape) for w in windows}
    if len(shapes) != 1:
        raise ConfigError(f"windows of different (t, n) cannot be stacked: {sorted(shapes)}")
    return SmallWindow(*(np.stack([np.asarray(w[i]) for w in windows]) for i in range(len(SmallWindow._fields))))


# ------------------------------------------------------------------------------ energies


def couplings_np(P: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """(..., n, n) float64 pairwise couplings J_ij = s_j p_ij / s_i + s_i p_ji / s_j, zero
    diagonal (all n are players; leading axes a batch), as :func:`dynslam_jax.core.energy.couplings`."""
    P, s = np.asarray(P, np.float64), np.asarray(sizes, np.float64)
    w = P * s[..., None, :] / s[..., :, None]
    J = w + np.swapaxes(w, -1, -2)
    n = J.shape[-1]
    J[..., np.arange(n), np.arange(n)] = 0.0
    return J


def energy_np(J: np.ndarray, x: np.ndarray, h: np.ndarray | None = None) -> np.ndarray:
    """E(x) = sum_{i<j} J_ij [x_i != x_j] + sum_i h_i x_i for labels x (..., n) in {0, 1}:
    (...,) float64 (the energy of :func:`dynslam_jax.core.energy.energy`, in numpy float64)."""
    # A masked sum rather than x.(J 1) - x'Jx: no cancellation (the one-group labellings are 0).
    x = np.asarray(x)
    cut = x[..., :, None] != x[..., None, :]
    e = 0.5 * np.sum(np.where(cut, np.asarray(J, np.float64), 0.0), axis=(-2, -1))
    if h is not None:
        e = e + np.sum(np.where(x == 1, np.asarray(h, np.float64), 0.0), axis=-1)
    return e


def code_to_labels(codes, n: int) -> np.ndarray:
    """(..., n) int8 labels of integer codes (bit i is player i)."""
    codes = np.asarray(codes, np.int64)
    return ((codes[..., None] >> np.arange(n)) & 1).astype(np.int8)


def labels_to_code(x) -> np.ndarray:
    """Integer code(s) of labels x (..., n) in {0, 1}."""
    x = np.asarray(x, np.int64)
    return (x << np.arange(x.shape[-1])).sum(axis=-1)


def _check_n(n: int) -> None:
    if n > MAX_ENUM_N:
        raise ConfigError(f"{n} players: enumeration takes at most {MAX_ENUM_N}")


def enumerate_energies(J: np.ndarray, h: np.ndarray | None = None) -> np.ndarray:
    """(2^n,) float64 E of every labelling, indexed by its code; J (n, n) symmetric, h (n,) or None."""
    J = np.asarray(J, np.float64)
    n = J.shape[0]
    _check_n(n)
    total = 1 << n
    out = np.empty(total)
    for start in range(0, total, _BLOCK):
        out[start:start + _BLOCK] = energy_np(J, code_to_labels(np.arange(start, min(start + _BLOCK, total)), n), h)
    return out


def hamming(codes, ref, n: int, *, up_to_swap: bool = True) -> np.ndarray:
    """Hamming distance between labellings ``codes`` and ``ref`` (codes; broadcast).

    ``up_to_swap``: the distance between partitions, min(h, n - h), since without a field a
    labelling and its complement are the same partition (same energy).
    """
    h = np.bitwise_count(np.bitwise_xor(np.asarray(codes, np.int64), np.asarray(ref, np.int64))).astype(np.int64)
    return np.minimum(h, n - h) if up_to_swap else h


def _tol(E: np.ndarray, rtol: float) -> float:
    return rtol * max(float(np.max(np.abs(E))), 1e-300)


def local_minima(E: np.ndarray, n: int, *, rtol: float = 1e-9) -> np.ndarray:
    """(2^n,) bool: labellings no single flip lowers by more than ``rtol`` of max |E|."""
    tol = _tol(E, rtol)
    codes = np.arange(len(E))
    is_min = np.ones(len(E), bool)
    for i in range(n):
        is_min &= E[codes ^ (1 << i)] >= E - tol
    return is_min


def descent_basins(E: np.ndarray, n: int, *, rtol: float = 1e-9) -> np.ndarray:
    """(2^n,) int64: the local minimum (code) that steepest single-flip descent reaches from
    each labelling (each step takes the flip that lowers E most, ties to the lowest player;
    it stops where no flip lowers E by more than ``rtol`` of max |E|)."""
    tol = _tol(E, rtol)
    codes = np.arange(len(E))
    best_e, best_nb = np.full(len(E), np.inf), codes.copy()
    for i in range(n):  # the lowest neighbour; strict '<' keeps the lowest player on ties
        nb = codes ^ (1 << i)
        lower = E[nb] < best_e
        best_e = np.where(lower, E[nb], best_e)
        best_nb = np.where(lower, nb, best_nb)
    nxt = np.where(best_e < E - tol, best_nb, codes)
    while True:  # pointer jumping: every path halves in length per pass
        jumped = nxt[nxt]
        if np.array_equal(jumped, nxt):
            return nxt
        nxt = jumped


class Landscape(NamedTuple):
    """The enumerated landscape of one problem of n players."""

    n: int
    energies: np.ndarray  # (2^n,) float64 E by code
    minima: np.ndarray  # (m,) int64 codes of the local minima (without a field: bit n-1 clear, one per partition), by E
    minima_energy: np.ndarray  # (m,) float64
    basin_size: np.ndarray  # (m,) int64 labellings whose steepest descent ends in the minimum (partition)
    basin: np.ndarray  # (2^n,) int64 minimum reached from each labelling (without a field: bit n-1 cleared)
    ground: int  # code of the lowest labelling (without a field with bit n-1 clear; all static, 0, on ties)
    ground_energy: float
    trivial_wins: bool  # the all-static labelling (E = 0) is a global minimum
    symmetric: bool  # no field: a labelling and its complement are one partition


def _canonical(codes, n: int) -> np.ndarray:
    """The code of the same partition with bit n-1 clear."""
    codes = np.asarray(codes, np.int64)
    full = (1 << n) - 1
    return np.where(codes >> (n - 1) & 1, codes ^ full, codes)


def landscape(J: np.ndarray, h: np.ndarray | None = None, *, rtol: float = 1e-9) -> Landscape:
    """Enumerate the landscape of the energy (J (n, n), field h (n,) or None): energies, minima,
    basins, ground state. Without a field, labellings are grouped into partitions."""
    J = np.asarray(J, np.float64)
    n = J.shape[0]
    symmetric = h is None or not np.any(np.asarray(h))
    E = enumerate_energies(J, None if symmetric else h)
    tol = _tol(E, rtol)
    canon = (lambda c: _canonical(c, n)) if symmetric else (lambda c: np.asarray(c, np.int64))
    basin = canon(descent_basins(E, n, rtol=rtol))
    mins = np.flatnonzero(local_minima(E, n, rtol=rtol))
    mins = np.unique(canon(mins))
    mins = mins[np.argsort(E[mins], kind="stable")]
    sizes = np.array([np.sum(basin == m) for m in mins], np.int64)
    half = E[: 1 << (n - 1)] if symmetric else E  # code 0 (all static) first: argmin prefers it on ties
    g = int(np.flatnonzero(half <= half.min() + tol)[0])
    return Landscape(n=n, energies=E, minima=mins, minima_energy=E[mins], basin_size=sizes, basin=basin,
                     ground=g, ground_energy=float(E[g]), trivial_wins=bool(E[0] <= half.min() + tol),
                     symmetric=bool(symmetric))


# ------------------------------------------------------------------------------ solvers


def solver_trajectory(w: SmallWindow, method: str, bounds, *, nonempty: bool = False, seed: int = 0):
    """Energy of ``method``'s result on window(s) ``w`` (single or stacked) run with each
    iteration bound in ``bounds``, from the window's initial labels: the trajectory of a solver
    that does not report one, by re-running it (each bound compiles once for any number of
    windows). What a bound counts is the method's own (sweeps for icm and icm_random, polish
    sweeps after the expansion for seeded, steps for the others, which end with the polish).

    Bounds must be >= 1 (the start itself is ``energy_np(w.J, w.x0, w.h)``). The solvers see the
    window's whole energy: the pairwise couplings of (P, sizes), the coherence as extra
    couplings and the field.

    Returns (energies (K, ...) float32, iterations (K, ...) int32, status (K, ...) int32).
    """
    from .solvers import solve

    if any(int(b) < 1 for b in bounds):
        raise ConfigError(f"iteration bounds must be >= 1, got {list(bounds)}")

    extra = np.asarray(w.extra) if np.any(np.asarray(w.extra)) else None
    field = np.asarray(w.h) if np.any(np.asarray(w.h)) else None
    es, its, sts = [], [], []
    for b in bounds:
        r = solve(w.P, w.sizes, method=method, init=w.x0, max_iter=int(b), seed=seed, nonempty=nonempty, d=w.d,
                  field=field, extra_couplings=extra)
        es.append(np.asarray(r.energy))
        its.append(np.asarray(r.iterations))
        sts.append(np.asarray(r.status))
    return np.stack(es), np.stack(its), np.stack(sts)


# ------------------------------------------------------------------------------ data


def find_data(name: str, start: str | Path | None = None) -> Path:
    """Path of the real log ``name``: in ``$DYNSLAM_DATA`` if set, else in ``shared/data`` beside
    the first folder above ``start`` (default: the working directory) that has one, else beside
    a folder above this package.

    Raises:
      InputError: the log is in none of them.
    """
    if os.environ.get("DYNSLAM_DATA"):
        bases = [Path(os.environ["DYNSLAM_DATA"])]
    else:
        here = Path(start or Path.cwd()).resolve()
        pkg = Path(__file__).resolve().parent
        bases = [b / "shared" / "data" for b in [here, *here.parents, *pkg.parents]]
    for base in bases:
        if (base / name).is_file():
            return base / name
    raise InputError(f"{name}: not found in {bases[0]} or any shared/data folder above it (set DYNSLAM_DATA)")

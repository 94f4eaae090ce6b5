"""A differentiable surrogate of the classifier, and gradient tuning of its numeric parameters.

The hard classifier (``pipeline.py``) is piecewise constant in its parameters. The surrogate is
the same computation with only the solver replaced, so that it is smooth in the parameters:

* the association of every training window (projective: point-to-line distances and
  visibility; nearest: nearest-endpoint distances), on the poses ``prepare_log`` gives, does not
  depend on the tuned parameters and is computed once (:func:`dynslam_jax.training.prepare_windows`);
* the features -- d = min(dist, gate) / delta with delta growing with travel, range and turn,
  sizes, propensities, the players' evidence -- and the energy's terms -- the pairwise
  couplings, the field, the spatial coherence -- are the *same functions* the classifier runs
  (:func:`~dynslam_jax.core.projective.match_features`,
  :func:`~dynslam_jax.core.features.dist_features`,
  :func:`~dynslam_jax.core.energy.energy_terms`), differentiable almost everywhere;
* the solver becomes the mean-field marginals m (spins, in [-1, 1]) at the fixed point

      m = tanh(((J m) - h) / (T r) + mf_prior (2 x0 - 1)),   r_i = sum_j |J_ij| + |h_i|,

  T = ``mf_temperature``, x0 the soft initial labels sigmoid((e - init_threshold) / width) (e
  the players' evidence): -((J m) - h)_i is the energy's gradient in spin i, so at low T the
  fixed point is a local minimum of E near the threshold start. Its gradient comes from
  implicit differentiation (:func:`dynslam_jax._implicit.fixed_point`);
* P(dynamic) of a beam = (1 + m) / 2 for players, [unmatched == 'dynamic'] for the others. With
  the nearest association a beam's player weight is soft: the product over the companions of
  sigmoid((gate_radius_m - dist) / gate_softness_m), instead of all(dist <= gate).

Known differences from the hard classifier: the seeded expansion and its polish search more
widely than the mean-field descent from the threshold start; where there is no field the
static group of the hard classifier is chosen by a rule (``static_group``), which the surrogate
replaces by the sign the threshold prior gives. :func:`agreement` measures how often the two
agree, per beam, on given windows.

:func:`tune` minimises a class-balanced per-beam cross entropy with optax (Adam) over random
batches of windows, each batch vmapped, in unconstrained coordinates (logarithms of positive
parameters).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._implicit import fixed_point
from .classifier import label_map, label_window, map_options, player_evidence, static_options
from .config import NumericParams, Params
from .core.energy import energy_terms
from .core.features import dist_features
from .core.permanence import MapMatches, long_evidence, map_energy_terms
from .core.projective import WindowMatches, match_features
from .errors import ConfigError
from .training import TrainWindows, concat_windows, group_windows, prepare_windows, scene_windows

__all__ = [
    "TrainWindows", "Softness", "TUNABLE", "DEFAULT_TUNED", "TRAIN_SCENES", "PAPER_TUNED", "prepare_windows", "concat_windows",
    "soft_dynamic", "scene_windows", "write_params", "batch_loss", "tune", "TuneResult", "to_theta", "from_theta",
    "loss_surface", "agreement", "hard_labels", "tuned_names", "group_windows", "paper_start", "MAP_TUNED", "OBJECTIVES",
    "soft_permanence", "hard_map_labels",
]

LOG_FLOOR = 1e-3  # a non-negative parameter at 0 starts its tuning from this (log coordinates)

#: Parameters :func:`tune` may change, and their coordinate ('log': positive, 'id': any real).
TUNABLE: dict[str, str] = {
    "gate_radius_m": "log",
    "delta0_m": "log",
    "delta_per_m": "log",
    "delta_per_range": "log",
    "delta_per_turn": "log",
    "sigma_min": "log",
    "propensity_cap": "log",
    "init_threshold": "id",
    "pair_weight": "log",
    "field_weight": "log",
    "field_cap": "log",
    "smooth_weight": "log",
    "smooth_radius_m": "log",
    "smooth_per_range": "log",
    "smooth_contrast": "log",
    "mf_temperature": "log",
    "mf_prior": "log",
    "map_delta0_m": "log",
    "map_delta_per_range": "log",
    "map_delta_per_turn": "log",
    "map_through": "log",
    "map_hit_weight": "log",
    "map_min_incidence_rad": "log",
    "map_threshold": "id",
    "map_field_cap": "log",
    "map_smooth_weight": "log",
    "map_motion_weight": "log",
}
#: What ``dynslam tune`` changes by default (the projective pipeline): the uncertainty model,
#: the evidence's threshold and the weights of the energy's three terms.
DEFAULT_TUNED = ("delta0_m", "delta_per_range", "delta_per_turn", "gate_radius_m", "init_threshold",
                 "propensity_cap", "pair_weight", "field_weight", "smooth_weight", "smooth_radius_m")
#: The scene families ``dynslam tune`` (and ``experiments/make_defaults.py``) train on by default: the
#: families the shipped defaults were tuned on. Families added later (``furnished``,
#: ``furnished_static``: furniture legs and mixed pixels) stay out, so that the defaults can be
#: reproduced and those families score them on a kind of scene they never saw.
TRAIN_SCENES = ("corridor", "crowd", "street", "stop_and_go", "follow", "office", "rooms", "rooms_static", "turning",
                "turning_static", "hall")
#: ... and with the nearest-endpoint association (the paper's), whose other terms it lacks.
PAPER_TUNED = ("gate_radius_m", "delta0_m", "delta_per_m", "sigma_min", "init_threshold")
#: The map energy's numbers (``dynslam tune --objective map`` or ``both``): its uncertainty model,
#: what seeing through is, the long-horizon field's threshold and the weights of its terms.
MAP_TUNED = ("map_delta0_m", "map_delta_per_range", "map_delta_per_turn", "map_through", "map_hit_weight", "map_threshold",
             "map_smooth_weight", "map_motion_weight")
#: Objectives of :func:`tune`: the window labels against the instantaneous truth, the map labels
#: against the map truth, or the sum of the two losses.
OBJECTIVES = ("labels", "map", "both")


def paper_start(params: Params | None = None) -> Params:
    """The default pipeline (association, windows, poses, solver) with the paper's numeric
    values: delta 5 cm + 1 cm per metre travelled, no growth with range or turn, 1 m gate,
    threshold 1, the pairwise term alone (field and coherence at zero; the propensity keeps the
    structure's cap, which an uncapped start could not tune). ``dynslam tune --start paper``
    starts here."""
    base = params or Params()
    ref = Params.paper()
    return base.replace(delta0_m=ref.delta0_m, delta_per_m=ref.delta_per_m, delta_per_range=0.0, delta_per_turn=0.0,
                        gate_radius_m=ref.gate_radius_m, sigma_min=ref.sigma_min, init_threshold=ref.init_threshold,
                        pair_weight=1.0, field_weight=0.0, smooth_weight=0.0)


def tuned_names(params: Params) -> tuple[str, ...]:
    """The parameters tuned by default for ``params``' association."""
    return DEFAULT_TUNED if params.association == "projective" else PAPER_TUNED


class Softness(NamedTuple):
    """Widths of the smooth stand-ins for the hard decisions (surrogate settings, not Params)."""

    gate_m: float = 0.05  # metres: width of the gating sigmoid (nearest association)
    threshold: float = 0.1  # unitless: width of the initial-threshold sigmoid
    max_iter: int = 60  # mean-field iterations bound
    damping: float = 0.5
    map_through: float = 0.5  # map deltas: width of the seeing-through sigmoid (map labels)


# ------------------------------------------------------------------------------ parameters


def to_theta(params: Params, names: tuple[str, ...]) -> dict[str, jnp.ndarray]:
    """Unconstrained coordinates of the parameters ``names`` (a non-negative parameter at 0
    starts from ``LOG_FLOOR``)."""
    out = {}
    for n in names:
        if n not in TUNABLE:
            raise ConfigError(f"cannot tune {n}; tunable: {', '.join(TUNABLE)}")
        v = float(getattr(params, n))
        if TUNABLE[n] == "log":
            if v < 0 or not np.isfinite(v):
                raise ConfigError(f"parameter {n}={v} must be finite and >= 0 to be tuned")
            v = np.log(max(v, LOG_FLOOR))
        out[n] = jnp.float32(v)
    return out


def from_theta(theta: dict) -> dict[str, jnp.ndarray]:
    return {n: (jnp.exp(v) if TUNABLE[n] == "log" else v) for n, v in theta.items()}


def _numeric(params: Params, theta: dict) -> NumericParams:
    """The classifier's numeric parameters with the tuned ones from theta (traced)."""
    return params.numeric()._replace(**from_theta(theta))


# ------------------------------------------------------------------------------ surrogate


def _mean_field_map(m, args):
    J, h, inv_tr, prior = args
    return jnp.tanh((J @ m - h) * inv_tr + prior)


def _window_terms(row, num: NumericParams, params: Params, soft: Softness):
    """(features, energy terms, soft player weight, evidence) of one training window."""

    dist, observed, turned, points, valid, travelled = row
    if params.association == "projective":
        feats = match_features(WindowMatches(dist, observed, turned, points), valid, travelled, num)
        weight = feats.player.astype(dist.dtype)
    else:  # every valid beam a player, weighted by a soft gate
        feats = dist_features(dist, points, valid, travelled, num._replace(gate_radius_m=jnp.float32(jnp.inf)))
        logw = jnp.sum(jax.nn.log_sigmoid((num.gate_radius_m - dist) / soft.gate_m), axis=0)
        weight = jnp.where(valid, jnp.exp(logw), 0.0)
    own = player_evidence(feats, params.evidence)
    terms = energy_terms(feats, num, ordered=True, span=params.smooth_span, evidence=own,
                         pair_normalise=params.pair_normalise)
    return feats, terms, weight, own


def soft_dynamic(row, num: NumericParams, params: Params, soft: Softness, *, implicit: bool = True):
    """P(dynamic) (B,) of the reference beams of one training window (a tuple of one window's
    TrainWindows fields but the truth)."""
    feats, terms, w, own = _window_terms(row, num, params, soft)
    J = terms.J * (w[:, None] * w[None, :])
    h = terms.h * w
    r = jnp.sum(jnp.abs(J), axis=1) + jnp.abs(h)
    inv_tr = 1.0 / (num.mf_temperature * jnp.maximum(r, 1e-12))
    x0 = jax.nn.sigmoid((own - num.init_threshold) / soft.threshold)
    prior = num.mf_prior * (2.0 * x0 - 1.0)
    m = fixed_point(_mean_field_map, (2.0 * x0 - 1.0).astype(J.dtype), (J, h, inv_tr, prior),
                    max_iter=soft.max_iter, damping=soft.damping, implicit=implicit)
    other = 1.0 if params.unmatched == "dynamic" else 0.0
    return w * 0.5 * (1.0 + m) + (1.0 - w) * other


def _rows(batch):
    return batch[:6]


def _map_rows(batch):
    return batch[7:14]


def soft_permanence(row, map_row, motion, num: NumericParams, params: Params, soft: Softness, *,
                    implicit: bool = True):
    """P(not permanent) (B,) of the reference beams of one training window: the map energy
    (:func:`~dynslam_jax.core.permanence.map_energy_terms`) of its long-horizon association
    ``map_row`` (dist, observed, rho) with a soft seeing-through count, the window's P(dynamic)
    ``motion`` (B,) as its motion field, and the mean-field fixed point of :func:`soft_dynamic`
    in place of the solver."""
    points, valid = row[3], row[4]
    dist, point_dist, beyond, observed, rho, turn, facing = map_row
    m = MapMatches(dist, point_dist, beyond, observed, rho, turn, facing, points)
    evidence = long_evidence(m, num, softness=soft.map_through)
    terms = map_energy_terms(points, valid, evidence, motion, num, span=params.smooth_span)
    J, h = terms.J, terms.h
    r = jnp.sum(jnp.abs(J), axis=1) + jnp.abs(h)
    inv_tr = 1.0 / (num.mf_temperature * jnp.maximum(r, 1e-12))
    x0 = jax.nn.sigmoid(-h / soft.threshold)
    prior = num.mf_prior * (2.0 * x0 - 1.0)
    mf = fixed_point(_mean_field_map, (2.0 * x0 - 1.0).astype(J.dtype), (J, h, inv_tr, prior),
                     max_iter=soft.max_iter, damping=soft.damping, implicit=implicit)
    return jnp.where(valid, 0.5 * (1.0 + mf), 0.0)


def _balanced_bce(p, truth, static_weight: float = 1.0):
    """Cross entropy of P(class 1) ``p`` against ``truth`` (1, 0; others ignored), the two
    classes' means weighed 1 : ``static_weight``."""
    p = jnp.clip(p, 1e-6, 1.0 - 1e-6)
    dyn, sta = truth == 1, truth == 0
    l_dyn = jnp.sum(jnp.where(dyn, -jnp.log(p), 0.0)) / jnp.maximum(jnp.sum(dyn, dtype=p.dtype), 1.0)
    l_sta = jnp.sum(jnp.where(sta, -jnp.log1p(-p), 0.0)) / jnp.maximum(jnp.sum(sta, dtype=p.dtype), 1.0)
    has_dyn = jnp.any(dyn)
    return jnp.where(has_dyn, (l_dyn + static_weight * l_sta) / (1.0 + static_weight), l_sta)


def batch_loss(theta: dict, batch: tuple, params: Params, soft: Softness = Softness(), *, implicit: bool = True,
               objective: str = "labels", map_static_weight: float = 1.0):
    """Class-balanced binary cross entropy of the batch's beams with a return in the truth.

    batch: the fields of a :class:`TrainWindows` of C windows, as arrays. ``objective``
    (:data:`OBJECTIVES`): 'labels' scores the window's P(dynamic) against the truth, 'map' the
    map energy's P(not permanent) against the map truth (its motion field fed with the window's
    P(dynamic), so the gradient reaches the window's parameters too), 'both' the sum.
    ``map_static_weight`` weighs the map loss's permanent beams against its transient ones (a map
    keeps what it is sure of: a permanent beam wrongly removed is a hole in every map built).
    """
    truth = batch[6]
    num = _numeric(params, theta)
    p = jax.vmap(lambda *row: soft_dynamic(row, num, params, soft, implicit=implicit))(*_rows(batch))
    loss = _balanced_bce(p, truth)
    if objective == "labels":
        return loss
    q = jax.vmap(lambda row, mrow, mo: soft_permanence(row, mrow, mo, num, params, soft, implicit=implicit))(
        _rows(batch), _map_rows(batch), p)
    map_loss = _balanced_bce(q, batch[14], map_static_weight)
    return map_loss if objective == "map" else loss + map_loss


@partial(jax.jit, static_argnames=("params", "soft"))
def _soft_batch(batch, num, params: Params, soft: Softness):
    return jax.vmap(lambda *row: soft_dynamic(row, num, params, soft))(*_rows(batch))


@partial(jax.jit, static_argnames=("params",))
def _hard_batch(batch, num, params: Params):
    """The hard classifier's labels (C, B) of training windows (its solver on the same terms)."""

    static = static_options(params)
    for k in ("association", "search_beams", "align_iterations"):
        static.pop(k)

    def one(dist, observed, turned, points, valid, travelled):
        if params.association == "projective":
            feats = match_features(WindowMatches(dist, observed, turned, points), valid, travelled, num)
        else:
            feats = dist_features(dist, points, valid, travelled, num)
        return label_window(feats, valid, num, jax.random.PRNGKey(0), **static)[0]

    return jax.vmap(one)(*_rows(batch))


def _static_part(params: Params) -> Params:
    """``params`` with every numeric field at its default: the part that is compiled in (a jit
    static argument that does not change when only numeric values do)."""
    base = Params()
    return params.replace(**{n: getattr(base, n) for n in NumericParams._fields})


def _pad(batch: tuple, chunk: int) -> tuple:
    """The batch padded (repeating its last window) to ``chunk`` windows or, if it is smaller,
    to the next power of two (a few shapes, not one per size, and no wasted work)."""
    n = len(batch[0])
    size = chunk if n == chunk else min(chunk, 1 << max(n - 1, 0).bit_length())
    if n == size:
        return batch
    return tuple(np.concatenate([a, np.repeat(a[-1:], size - n, axis=0)]) for a in batch)


def hard_labels(train: TrainWindows, params: Params, *, chunk: int = 64) -> np.ndarray:
    """(W, B) labels the classifier gives the reference beams of the training windows (one
    compilation per window shape and static configuration, whatever the numeric values)."""
    num = params.numeric()
    static = _static_part(params)
    out = []
    for s in range(0, len(train.dist), chunk):
        part = tuple(a[s:s + chunk] for a in train)
        b = tuple(jnp.asarray(a) for a in _pad(part, chunk))
        out.append(np.asarray(_hard_batch(b, num, static))[: len(part[0])])
    return np.concatenate(out)


@partial(jax.jit, static_argnames=("params",))
def _hard_map_batch(batch, window_labels, num, params: Params):
    """The hard classifier's map labels (C, B) of training windows (its map energy and solver on
    their long-horizon association, its window labels as the motion field)."""

    opts = map_options(params)
    opts.pop("search_beams")

    def one(points, valid, mdist, mpd, mbey, mobs, mrho, mturn, mface, lab):
        m = MapMatches(mdist, mpd, mbey, mobs, mrho, mturn, mface, points)
        return label_map(m, valid, (lab == 1).astype(points.dtype), num, jax.random.PRNGKey(0), **opts)[0]

    return jax.vmap(one)(batch[3], batch[4], *batch[7:14], window_labels)


def hard_map_labels(train: TrainWindows, params: Params, *, chunk: int = 64, window_labels=None) -> np.ndarray:
    """(W, B) map labels the classifier gives the reference beams of the training windows
    (``window_labels`` (W, B): their window labels; default :func:`hard_labels`)."""
    if train.map_dist.shape[1] == 0:
        raise ConfigError("these training windows have no long-horizon association (prepare_windows without map_truth)")
    lab = hard_labels(train, params, chunk=chunk) if window_labels is None else window_labels
    num = params.numeric()
    static = _static_part(params)
    out = []
    for s in range(0, len(train.dist), chunk):
        part = tuple(a[s:s + chunk] for a in train)
        padded = _pad(part + (lab[s:s + chunk],), chunk)
        b = tuple(jnp.asarray(a) for a in padded[:-1])
        out.append(np.asarray(_hard_map_batch(b, jnp.asarray(padded[-1]), num, static))[: len(part[0])])
    return np.concatenate(out)


def agreement(train: TrainWindows, params: Params, soft: Softness = Softness(), *, chunk: int = 64) -> float:
    """Share of the players (beams with a return) where the surrogate's rounded P(dynamic) and the
    hard classifier's label agree, over the windows of ``train``."""
    hard = hard_labels(train, params, chunk=chunk)
    num, static = params.numeric(), _static_part(params)
    soft_p = np.concatenate([
        np.asarray(_soft_batch(tuple(jnp.asarray(a) for a in _pad(tuple(x[s:s + chunk] for x in train), chunk)),
                               num, static, soft))[: min(chunk, len(train.dist) - s)]
        for s in range(0, len(train.dist), chunk)])
    valid = train.valid
    return float(np.mean((soft_p[valid] > 0.5) == (hard[valid] == 1)))


def loss_surface(train: TrainWindows, params: Params, names: tuple[str, str], values_a, values_b,
                 soft: Softness = Softness()) -> np.ndarray:
    """(len(values_a), len(values_b)) :func:`batch_loss` over all of ``train`` with the two
    parameters ``names`` set to each pair of values (the others from ``params``): the surface
    :func:`tune` descends when its batch is the whole training set. One compiled program; the
    grid points are evaluated one after another (bounded memory).
    """
    if len(names) != 2 or set(names) - set(TUNABLE):
        raise ConfigError(f"expected two of the tunable parameters {', '.join(TUNABLE)}; got {names}")
    a, b = np.meshgrid(np.asarray(values_a, np.float64), np.asarray(values_b, np.float64), indexing="ij")
    grid = {}
    for name, v in zip(names, (a.ravel(), b.ravel())):
        if TUNABLE[name] == "log" and np.any(v <= 0):
            raise ConfigError(f"parameter {name}: values must be > 0")
        grid[name] = jnp.asarray(np.log(v) if TUNABLE[name] == "log" else v, jnp.float32)
    batch = tuple(jnp.asarray(x) for x in train)
    # the batch is an argument, not a constant of the program (XLA would fold its sorts)
    losses = jax.jit(lambda g, b: jax.lax.map(lambda th: batch_loss(th, b, params, soft), g))(grid, batch)
    return np.asarray(losses).reshape(a.shape)


# ------------------------------------------------------------------------------ tuning


class TuneResult(NamedTuple):
    params: Params  # the start with the tuned values
    losses: np.ndarray  # (steps,) batch loss before each step
    values: dict  # name -> (steps + 1,) parameter values along the way


def tune(
    train: TrainWindows | list[TrainWindows],
    params: Params | None = None,
    *,
    names: tuple[str, ...] | None = None,
    steps: int = 60,
    batch: int = 16,
    lr: float = 0.05,
    seed: int = 0,
    soft: Softness = Softness(),
    callback=None,
    average: float = 0.2,
    objective: str = "labels",
    map_static_weight: float = 1.0,
) -> TuneResult:
    """Adam on the surrogate's loss over random batches of ``batch`` training windows.

    ``objective`` (:data:`OBJECTIVES`): what the loss scores (:func:`batch_loss`, with
    ``map_static_weight``); 'map' and 'both' need windows prepared with a map truth.

    ``train`` must come from :func:`prepare_windows` with the same association options as
    ``params`` (default: the defaults); a list holds groups of windows of different shapes
    (sensors with other beam counts, other window lengths): each step draws its batch from one
    group, at random with probability proportional to the group's size. ``batch`` counts
    windows of 180 beams; a group of B beams takes batch * (180 / B)^2 (at least 2), the same
    (n x n) work per step. ``names`` default to
    :func:`tuned_names`. ``callback(step, loss, values)`` is called after each step (for
    progress). Returns the parameters averaged (in the tuner's coordinates) over the last
    ``average`` share of the steps (Polyak averaging: the batches are small and varied, so single
    steps jitter); ``average=0`` returns the last step's.
    """
    params = params or Params()
    names = tuple(tuned_names(params) if names is None else names)
    unknown = set(names) - set(TUNABLE)
    if unknown:
        raise ConfigError(f"cannot tune {', '.join(sorted(unknown))}; tunable: {', '.join(TUNABLE)}")
    # judged at the start the tuner actually uses (a weight at 0 starts from LOG_FLOOR, so what
    # it switches on is not inert)
    start = params.replace(**{n: float(v) for n, v in from_theta(to_theta(params, names)).items()})
    inert = {n: why for n, why in start.inert().items() if n in names and n not in ("mf_temperature", "mf_prior")}
    if inert:
        raise ConfigError("cannot tune what changes nothing in this configuration: "
                          + "; ".join(f"{n} ({why})" for n, why in inert.items()))
    groups = [train] if isinstance(train, TrainWindows) else list(train)
    groups = [g for g in groups if len(g.dist)]
    if not groups:
        raise ConfigError("no training windows")
    if objective not in OBJECTIVES:
        raise ConfigError(f"objective {objective!r}: expected one of {', '.join(OBJECTIVES)}")
    if objective != "labels" and any(g.map_dist.shape[1] == 0 for g in groups):
        raise ConfigError(f"objective {objective!r} needs windows prepared with their map truth")
    theta = to_theta(params, names)
    opt = optax.adam(lr)
    state = opt.init(theta)

    @jax.jit
    def step(theta, state, b):
        loss, grad = jax.value_and_grad(batch_loss)(theta, b, params, soft, objective=objective,
                                                    map_static_weight=map_static_weight)
        grad = jax.tree.map(lambda g: jnp.where(jnp.isfinite(g), g, 0.0), grad)
        with jax.numpy_dtype_promotion("standard"):  # optax mixes Python floats and int32 counts
            updates, state = opt.update(grad, state, theta)
        return optax.apply_updates(theta, updates), state, loss

    rng = np.random.default_rng(seed)
    sizes = np.array([len(g.dist) for g in groups], np.float64)
    losses = []
    history = {k: [float(v)] for k, v in from_theta(theta).items()}
    for k in range(steps):
        g = groups[int(rng.choice(len(groups), p=sizes / sizes.sum()))]
        per = max(2, int(round(batch * (180.0 / g.dist.shape[2]) ** 2))) if g.dist.shape[2] > 180 else batch
        idx = rng.choice(len(g.dist), size=min(per, len(g.dist)), replace=False)
        b = tuple(jnp.asarray(a[idx]) for a in g)
        theta, state, loss = step(theta, state, b)
        losses.append(float(loss))
        for name, v in from_theta(theta).items():
            history[name].append(float(v))
        if callback is not None:
            callback(k, float(loss), {name: v[-1] for name, v in history.items()})
    tail = max(1, int(round(average * steps))) if average > 0 else 1
    final = {}
    for name, v in history.items():
        v = np.asarray(v[-tail:], np.float64)
        final[name] = float(np.exp(np.mean(np.log(v)))) if TUNABLE[name] == "log" else float(np.mean(v))
    return TuneResult(params.replace(**final), np.array(losses), {k: np.array(v) for k, v in history.items()})


def write_params(path, params: Params) -> None:
    """Write ``params`` as a JSON config file (atomically) that ``Params.from_file`` reads."""
    import json

    from .io.atomic import atomic_path

    with atomic_path(path, suffix=".json") as tmp:
        with open(tmp, "w") as fh:
            json.dump(params.to_dict(), fh, indent=2, sort_keys=True)
            fh.write("\n")

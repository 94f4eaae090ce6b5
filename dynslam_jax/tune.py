"""A differentiable surrogate of the classifier, and gradient tuning of its numeric parameters.

The hard classifier (``pipeline.py``) is piecewise constant in its parameters. The surrogate
replaces each hard decision by a smooth one, reusing the same feature pieces
(:func:`core.features.associate`, :func:`core.features.propensity`, :func:`core.energy.couplings`):

* association: the nearest-neighbour distances do not depend on the parameters and are computed
  once per window (:func:`prepare_windows`); a beam's *player weight* is the product over the
  companions of sigmoid((gate_radius_m - dist) / gate_softness_m), instead of all(dist <= gate);
* sizes: 1 / smoothmax(sigma, sigma_min), a softplus of width ``size_softness`` * sigma_min;
* initial labels: sigmoid((mean_d - init_threshold) / threshold_softness);
* the solver: mean-field marginals m (spins, in [-1, 1]) at the fixed point
  m = tanh((J_hat m + mf_prior (2 x0 - 1)) / mf_temperature), J_hat the couplings with each
  row divided by its absolute sum (the sign of (J m)_i is what single-flip descent follows),
  x0 the soft initial labels. Its gradient comes from implicit differentiation
  (:func:`dynslam_jax._implicit.fixed_point`);
* P(dynamic) of a beam = w (1 + m) / 2 + (1 - w) [unmatched == 'dynamic'].

Known difference: the hard solver's rule that the group of larger mean size is static is not
modelled; the threshold field anchors the sign of m instead.

:func:`tune` minimises a class-balanced per-beam cross entropy with optax (Adam) over random
batches of windows, each batch vmapped, in unconstrained coordinates (log of positive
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
from .config import Params
from .core.energy import couplings
from .core.features import associate, endpoints, propensity
from .core.windows import gather_windows, window_indices
from .errors import ConfigError
from .log import LaserLog

__all__ = [
    "TrainWindows", "Softness", "TUNABLE", "prepare_windows", "concat_windows", "soft_dynamic",
    "soft_features", "SoftFeatures", "scene_windows", "write_params", "DEFAULT_TUNED",
    "batch_loss", "tune", "TuneResult", "to_theta", "from_theta", "loss_surface",
]

DIST_CLIP_M = 10.0  # distances beyond this are "no match" whatever the gate (keeps d finite)

#: Parameters :func:`tune` may change, and their coordinate ('log': positive, 'id': any real).
TUNABLE: dict[str, str] = {
    "gate_radius_m": "log",
    "delta0_m": "log",
    "delta_per_m": "log",
    "sigma_min": "log",
    "init_threshold": "id",
    "mf_temperature": "log",
    "mf_prior": "log",
}
#: What ``dynslam tune`` changes unless told otherwise: the parameters the hard classifier uses.
DEFAULT_TUNED = ("gate_radius_m", "delta0_m", "delta_per_m", "sigma_min", "init_threshold")


class Softness(NamedTuple):
    """Widths of the smooth stand-ins for the hard decisions (surrogate settings, not Params)."""

    gate_m: float = 0.05  # metres: width of the gating sigmoid
    threshold: float = 0.1  # unitless: width of the initial-threshold sigmoid
    size: float = 0.1  # fraction of sigma_min: width of the softplus guard
    max_iter: int = 60  # mean-field iterations bound
    damping: float = 0.5


class TrainWindows(NamedTuple):
    """Windows with their parameter-free part precomputed, and the truth of their reference scan."""

    dist: np.ndarray  # (W, t, B) float32 nearest-neighbour distances, metres (clipped)
    valid: np.ndarray  # (W, B) bool reference beams with a return
    travelled_m: np.ndarray  # (W, t) float32
    truth: np.ndarray  # (W, B) int8 true labels of the reference scan


@jax.jit
def _associate_batch(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, angles):
    def one(r, v, rn, vn, rel):
        q = endpoints(r, angles, jnp.zeros((3,), r.dtype))
        p = endpoints(rn, angles, rel)
        d = associate(q, p, vn)
        return jnp.minimum(d, DIST_CLIP_M)

    return jax.vmap(one)(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose)


def prepare_windows(log: LaserLog, truth: np.ndarray, window: int, *, chunk: int = 64) -> TrainWindows:
    """Every window of ``log`` (as the classifier forms them) with its truth (n_scans, n_beams)."""
    if truth.shape != log.ranges_m.shape:
        raise ConfigError(f"truth has shape {truth.shape}, the log {log.ranges_m.shape}")
    ref, nbr = window_indices(log.n_scans, window)
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    dists, travelled = [], []
    for start in range(0, len(ref), chunk):
        stop = min(start + chunk, len(ref))
        b = gather_windows(log, ref[start:stop], nbr[start:stop], pad_to=chunk)
        d = _associate_batch(b.ranges_ref, b.valid_ref, b.ranges_nbr, b.valid_nbr, b.rel_pose, angles)
        dists.append(np.asarray(d)[: stop - start])
        travelled.append(b.travelled_m[: stop - start])
    return TrainWindows(np.concatenate(dists), log.valid[ref], np.concatenate(travelled), truth[ref].astype(np.int8))


def concat_windows(parts: list[TrainWindows]) -> TrainWindows:
    shapes = {p.dist.shape[1:] for p in parts}
    if len(shapes) != 1:
        raise ConfigError(f"windows of different shapes (window, beams) cannot be batched together: {sorted(shapes)}")
    return TrainWindows(*(np.concatenate(x) for x in zip(*parts)))


# ------------------------------------------------------------------------------ parameters


def to_theta(params: Params, names: tuple[str, ...]) -> dict[str, jnp.ndarray]:
    """Unconstrained coordinates of the parameters ``names``."""
    out = {}
    for n in names:
        v = float(getattr(params, n))
        if TUNABLE[n] == "log" and v <= 0:
            raise ConfigError(f"parameter {n}={v} must be > 0 to be tuned")
        out[n] = jnp.float32(np.log(v) if TUNABLE[n] == "log" else v)
    return out


def from_theta(theta: dict) -> dict[str, jnp.ndarray]:
    return {n: (jnp.exp(v) if TUNABLE[n] == "log" else v) for n, v in theta.items()}


def _values(params: Params, theta: dict) -> dict:
    """Every numeric value the surrogate needs: tuned ones from theta, the rest from params."""
    vals = {n: jnp.float32(getattr(params, n)) for n in TUNABLE}
    vals.update(from_theta(theta))
    return vals


# ------------------------------------------------------------------------------ surrogate


def _mean_field_map(m, args):
    jhat, field, inv_t = args
    return jnp.tanh((jhat @ m + field) * inv_t)


class SoftFeatures(NamedTuple):
    weight: jnp.ndarray  # (B,) player weight in [0, 1] (soft all(dist <= gate))
    d: jnp.ndarray  # (t, B) normalised displacements
    mean_d: jnp.ndarray  # (B,)
    sizes: jnp.ndarray  # (B,) 1 / smoothmax(sigma, sigma_min)
    couplings: jnp.ndarray  # (B, B) J weighted by the player weights of both ends


def soft_features(dist, valid, travelled_m, vals: dict, soft: Softness) -> SoftFeatures:
    """The soft counterpart of :func:`core.features.point_features` for one window.

    Args:
      dist: (t, B) nearest-neighbour distances (metres); valid: (B,) bool; travelled_m: (t,).
      vals: numeric parameter values by Params name (traced scalars).
    """
    logw = jnp.sum(jax.nn.log_sigmoid((vals["gate_radius_m"] - dist) / soft.gate_m), axis=0)
    w = jnp.where(valid, jnp.exp(logw), 0.0)
    delta = vals["delta0_m"] + vals["delta_per_m"] * travelled_m
    d = dist / delta[:, None]
    mean_d = jnp.mean(d, axis=0)
    sigma = jnp.sqrt(jnp.mean((d - mean_d[None, :]) ** 2, axis=0) + 1e-12)
    smin = vals["sigma_min"]
    width = soft.size * smin
    sizes = 1.0 / (smin + width * jax.nn.softplus((sigma - smin) / width))
    J = couplings(propensity(d), sizes, jnp.ones(d.shape[1], bool)) * (w[:, None] * w[None, :])
    return SoftFeatures(w, d, mean_d, sizes, J)


def soft_dynamic(dist, valid, travelled_m, vals: dict, unmatched_dynamic: bool, soft: Softness, *, implicit: bool = True):
    """P(dynamic) (B,) of the reference beams of one window (arguments as :func:`soft_features`)."""
    f = soft_features(dist, valid, travelled_m, vals, soft)
    jhat = f.couplings / (jnp.sum(jnp.abs(f.couplings), axis=1, keepdims=True) + 1e-12)
    x0 = jax.nn.sigmoid((f.mean_d - vals["init_threshold"]) / soft.threshold)
    field = vals["mf_prior"] * (2.0 * x0 - 1.0)
    args = (jhat, field, 1.0 / vals["mf_temperature"])
    m = fixed_point(_mean_field_map, (2.0 * x0 - 1.0).astype(dist.dtype), args,
                    max_iter=soft.max_iter, damping=soft.damping, implicit=implicit)
    other = 1.0 if unmatched_dynamic else 0.0
    return f.weight * 0.5 * (1.0 + m) + (1.0 - f.weight) * other


def batch_loss(theta: dict, batch: tuple, params: Params, soft: Softness, *, implicit: bool = True):
    """Class-balanced binary cross entropy of the batch's beams with a return in the truth.

    batch: (dist (C, t, B), valid (C, B), travelled_m (C, t), truth (C, B)).
    """
    dist, valid, travelled, truth = batch
    vals = _values(params, theta)
    fn = partial(soft_dynamic, vals=vals, unmatched_dynamic=params.unmatched == "dynamic", soft=soft, implicit=implicit)
    p = jax.vmap(fn)(dist, valid, travelled)
    p = jnp.clip(p, 1e-6, 1.0 - 1e-6)
    dyn, sta = truth == 1, truth == 0
    l_dyn = jnp.sum(jnp.where(dyn, -jnp.log(p), 0.0)) / jnp.maximum(jnp.sum(dyn, dtype=p.dtype), 1.0)
    l_sta = jnp.sum(jnp.where(sta, -jnp.log1p(-p), 0.0)) / jnp.maximum(jnp.sum(sta, dtype=p.dtype), 1.0)
    has_dyn = jnp.any(dyn)
    return jnp.where(has_dyn, 0.5 * (l_dyn + l_sta), l_sta)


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
    losses = jax.jit(lambda g: jax.lax.map(lambda th: batch_loss(th, batch, params, soft), g))(grid)
    return np.asarray(losses).reshape(a.shape)


# ------------------------------------------------------------------------------ tuning


class TuneResult(NamedTuple):
    params: Params  # the start with the tuned values
    losses: np.ndarray  # (steps,) batch loss before each step
    values: dict  # name -> (steps + 1,) parameter values along the way


def tune(
    train: TrainWindows,
    params: Params | None = None,
    *,
    names: tuple[str, ...] = DEFAULT_TUNED,
    steps: int = 60,
    batch: int = 16,
    lr: float = 0.05,
    seed: int = 0,
    soft: Softness = Softness(),
    callback=None,
) -> TuneResult:
    """Adam on the surrogate's loss over random batches of ``batch`` training windows.

    ``callback(step, loss, values)`` is called after each step (for progress). Returns the
    parameters of the last step (clipped into their valid ranges by :class:`Params`). The
    surrogate models the nearest-endpoint association, so the default start is
    :meth:`Params.paper`.
    """
    params = params or Params.paper()
    unknown = set(names) - set(TUNABLE)
    if unknown:
        raise ConfigError(f"cannot tune {', '.join(sorted(unknown))}; tunable: {', '.join(TUNABLE)}")
    theta = to_theta(params, tuple(names))
    opt = optax.adam(lr)
    state = opt.init(theta)

    @jax.jit
    def step(theta, state, b):
        loss, grad = jax.value_and_grad(batch_loss)(theta, b, params, soft)
        with jax.numpy_dtype_promotion("standard"):  # optax mixes Python floats and int32 counts
            updates, state = opt.update(grad, state, theta)
        return optax.apply_updates(theta, updates), state, loss

    rng = np.random.default_rng(seed)
    n = len(train.dist)
    losses = []
    history = {k: [float(v)] for k, v in from_theta(theta).items()}
    for k in range(steps):
        idx = rng.choice(n, size=min(batch, n), replace=False)
        b = tuple(jnp.asarray(a[idx]) for a in train)
        theta, state, loss = step(theta, state, b)
        losses.append(float(loss))
        for name, v in from_theta(theta).items():
            history[name].append(float(v))
        if callback is not None:
            callback(k, float(loss), {name: v[-1] for name, v in history.items()})
    final = {name: v[-1] for name, v in history.items()}
    return TuneResult(params.replace(**final), np.array(losses), {k: np.array(v) for k, v in history.items()})


def scene_windows(scenes: list[str], seeds: list[int], window: int) -> TrainWindows:
    """Training windows of the simulated scene families ``scenes`` with each of ``seeds``."""
    from .sim import make_scene

    parts = []
    for name in scenes:
        for seed in seeds:
            sc = make_scene(name, seed)
            parts.append(prepare_windows(sc.log, sc.truth, window))
    return concat_windows(parts)


def write_params(path, params: Params) -> None:
    """Write ``params`` as a JSON config file (atomically) that ``Params.from_file`` reads."""
    import json

    from .io.atomic import atomic_path

    with atomic_path(path, suffix=".json") as tmp:
        with open(tmp, "w") as fh:
            json.dump(params.to_dict(), fh, indent=2, sort_keys=True)
            fh.write("\n")

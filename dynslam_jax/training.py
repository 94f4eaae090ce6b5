"""The tuner's training data: every window of a labelled log with the parameter-free part of
its association precomputed (:class:`TrainWindows`), by :func:`prepare_windows`, for the
simulated families by :func:`scene_windows` (:mod:`dynslam_jax.tune` fits the numeric
parameters on them)."""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .config import Params
from .core.features import associate, endpoints
from .core.permanence import FAR_M, map_matches
from .core.projective import projective_matches
from .core.windows import gather_map_windows, gather_windows, turn_per_scan, window_indices
from .errors import ConfigError
from .log import LaserLog

__all__ = ["TrainWindows", "prepare_windows", "concat_windows", "group_windows", "scene_windows", "DIST_CLIP_M"]

DIST_CLIP_M = 10.0  # distances beyond this are "no match" whatever the gate (keeps d finite)


class TrainWindows(NamedTuple):
    """Windows with their parameter-free part precomputed, and the truth of their reference scan.

    The map fields hold the reference scan's long-horizon association (M companions; M = 0 and
    a map truth of -1 where :func:`prepare_windows` was given no map truth)."""

    dist: np.ndarray  # (W, t, B) float32 distances to each companion, metres (clipped)
    observed: np.ndarray  # (W, t, B) bool companions that observe each beam (nearest: all)
    turned: np.ndarray  # (W, t) float32 |rotation| of each companion, radians
    points: np.ndarray  # (W, B, 2) float32 reference endpoints, metres
    valid: np.ndarray  # (W, B) bool reference beams with a return
    travelled_m: np.ndarray  # (W, t) float32
    truth: np.ndarray  # (W, B) int8 true labels of the reference scan
    map_dist: np.ndarray  # (W, M, B) float32 metres to each long-horizon companion's surface (clipped)
    map_point_dist: np.ndarray  # (W, M, B) float32 metres to its nearest endpoint (clipped)
    map_beyond: np.ndarray  # (W, M, B) float32 metres its beams reach past the endpoint (clipped)
    map_observed: np.ndarray  # (W, M, B) bool
    map_rho: np.ndarray  # (W, M, B) float32 metres from each long-horizon companion's laser
    map_turn: np.ndarray  # (W, M) float32 radians per scan the scan and each companion turn, summed
    map_facing: np.ndarray  # (W, M, B) float32 |cos| of each companion's ray to the endpoint's surface normal
    map_truth: np.ndarray  # (W, B) int8 map truth of the reference scan (1 not permanent)


@partial(jax.jit, static_argnames=("association", "search_beams", "align_iterations"))
def _match_batch(batch, angles, num, *, association, search_beams, align_iterations):
    def one(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, travelled):
        if association == "projective":
            m = projective_matches(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, angles, num,
                                   search_beams=search_beams, align_iterations=align_iterations)
            return jnp.minimum(m.dist, DIST_CLIP_M), m.observed, m.turned, m.points
        q = endpoints(ranges_ref, angles, jnp.zeros((3,), ranges_ref.dtype))
        p = endpoints(ranges_nbr, angles, rel_pose)
        dist = jnp.minimum(associate(q, p, valid_nbr), DIST_CLIP_M)
        return dist, jnp.ones(dist.shape, bool), jnp.abs(rel_pose[:, 2]), q

    return jax.vmap(one)(*batch)


@partial(jax.jit, static_argnames=("search_beams",))
def _map_match_batch(batch, angles, reach_m, num, *, search_beams):
    def one(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, present, motion, turn_ref, turn_nbr):
        m = map_matches(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, present, angles, reach_m, num,
                        turn_ref, turn_nbr, search_beams=search_beams)
        far = jnp.float32(FAR_M)
        return (jnp.minimum(m.dist, far), jnp.minimum(m.point_dist, far), jnp.clip(m.beyond, -far, far), m.observed,
                m.rho, m.turn, m.facing)

    return jax.vmap(one)(*batch)


def _map_matches(log: LaserLog, params: Params, chunk: int) -> tuple[np.ndarray, ...]:
    """The long-horizon association of every scan of a prepared ``log`` (map poses, companions),
    as the classifier's map pass forms it: (dist, point_dist, beyond, observed, rho) (n_scans, M, B)
    each, turn (n_scans, M) and facing (n_scans, M, B)."""
    from .horizon import long_companions, map_poses, with_poses
    from .pipeline import map_reach

    mlog = with_poses(log, map_poses(log, params).poses)
    comp = long_companions(mlog, mlog.laser_poses, params)
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    reach = np.float32(map_reach(log, params))
    ref = np.arange(log.n_scans)
    parts = []
    none = np.zeros(log.ranges_m.shape, np.int8)
    turn = turn_per_scan(log.laser_poses)
    for start in range(0, len(ref), chunk):
        stop = min(start + chunk, len(ref))
        b = gather_map_windows(mlog, ref[start:stop], comp[start:stop], none, pad_to=chunk, turn=turn)
        out = _map_match_batch(tuple(b), angles, reach, params.numeric(), search_beams=params.search_beams)
        parts.append([np.asarray(a)[: stop - start] for a in out])
    return tuple(np.concatenate(x) for x in zip(*parts))


def prepare_windows(log: LaserLog, truth: np.ndarray, params: Params | int | None = None, *, chunk: int = 64,
                    map_truth: np.ndarray | None = None) -> TrainWindows:
    """Every window of ``log`` as the classifier forms them with ``params`` (poses prepared,
    windows placed, association computed), with the truth (n_scans, n_beams) of each reference
    scan. An int ``params`` is a window length with the default parameters otherwise. With
    ``map_truth`` (n_scans, n_beams), each reference scan's long-horizon association too (the
    map labels' training data)."""
    from .poses import prepare_log

    if params is None or isinstance(params, int):
        params = Params() if params is None else Params(window=params)
    if truth.shape != log.ranges_m.shape:
        raise ConfigError(f"truth has shape {truth.shape}, the log {log.ranges_m.shape}")
    log = prepare_log(log, params)
    ref, nbr = window_indices(log.n_scans, params.window, params.window_placement)
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    parts = []
    for start in range(0, len(ref), chunk):
        stop = min(start + chunk, len(ref))
        b = gather_windows(log, ref[start:stop], nbr[start:stop], pad_to=chunk)
        out = _match_batch(tuple(b), angles, params.numeric(), association=params.association,
                           search_beams=params.search_beams, align_iterations=params.align_iterations)
        parts.append([np.asarray(a)[: stop - start] for a in out] + [b.travelled_m[: stop - start]])
    dist, observed, turned, points, travelled = (np.concatenate(x) for x in zip(*parts))
    if map_truth is not None:
        if map_truth.shape != log.ranges_m.shape:
            raise ConfigError(f"map truth has shape {map_truth.shape}, the log {log.ranges_m.shape}")
        mdist, mpd, mbey, mobs, mrho, mturn, mface = (a[ref] for a in _map_matches(log, params, chunk))
        mtruth = map_truth[ref].astype(np.int8)
    else:
        shape = (len(ref), 0, log.n_beams)
        mdist, mpd, mbey, mrho = (np.zeros(shape, np.float32) for _ in range(4))
        mobs = np.zeros(shape, bool)
        mturn = np.zeros(shape[:2], np.float32)
        mface = np.zeros(shape, np.float32)
        mtruth = np.full((len(ref), log.n_beams), -1, np.int8)
    return TrainWindows(dist.astype(np.float32), observed, turned.astype(np.float32), points.astype(np.float32),
                        log.valid[ref], travelled.astype(np.float32), truth[ref].astype(np.int8),
                        mdist.astype(np.float32), mpd.astype(np.float32), mbey.astype(np.float32), mobs,
                        mrho.astype(np.float32), mturn.astype(np.float32), mface.astype(np.float32), mtruth)


def concat_windows(parts: list[TrainWindows]) -> TrainWindows:
    shapes = {(p.dist.shape[1:], p.map_dist.shape[1:]) for p in parts}
    if len(shapes) != 1:
        raise ConfigError(f"windows of different shapes (window, beams) cannot be batched together: {sorted(shapes)}")
    return TrainWindows(*(np.concatenate(x) for x in zip(*parts)))


def group_windows(parts: list[TrainWindows]) -> list[TrainWindows]:
    """Windows grouped by shape (window length, beams, long-horizon companions): one
    :class:`TrainWindows` per shape."""
    by_shape: dict = {}
    for p in parts:
        by_shape.setdefault((p.dist.shape[1:], p.map_dist.shape[1:]), []).append(p)
    return [concat_windows(v) for _, v in sorted(by_shape.items())]


def scene_windows(scenes: list[str], seeds: list[int], params: Params | int | None = None, *,
                  every: int = 1, map_truth: bool = False) -> list[TrainWindows]:
    """Training windows of the simulated scene families ``scenes`` with each of ``seeds``, as
    :func:`prepare_windows` forms them with ``params`` (every ``every``-th window; with
    ``map_truth``, their long-horizon association and map truth too), grouped by shape
    (:func:`group_windows`)."""
    from .sim import make_scene

    parts = []
    for name in scenes:
        for seed in seeds:
            sc = make_scene(name, seed)
            w = prepare_windows(sc.log, sc.truth, params, map_truth=sc.map_truth if map_truth else None)
            parts.append(TrainWindows(*(a[::every] for a in w)))
    return group_windows(parts)

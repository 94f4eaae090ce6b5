"""Map labels of a point-cloud log: the 2D map pass (:mod:`dynslam_jax.core.permanence`) on the
range images of the whole log (:func:`~dynslam_jax.core.range_image.cloud_map_matches`), each scan
against long-horizon companions outside its window (:func:`~dynslam_jax.horizon.cloud_companions`).
"""

from __future__ import annotations

from functools import partial
from typing import Callable

import jax
import numpy as np

from . import executables
from .classifier import label_map, map_options
from .config import NumericParams, Params
from .core.range_image import cloud_map_matches
from .log import CloudLog

__all__ = ["classify_cloud_map_windows", "cloud_map_pass"]


@partial(jax.jit, static_argnames=("columns", "search_cols", "solver", "max_iter", "smooth_span"))
def classify_cloud_map_windows(q, q_valid, scans, rel, present, motion, slab, elevations, reach_m, num: NumericParams,
                               keys, *, columns, search_cols, solver, max_iter, smooth_span):
    """Map labels of a batch of C cloud scans: each scan's players (q (C, n, 3), q_valid) against
    its M long-horizon companions' range images in ``slab`` (``scans`` (C, M) int32 into it,
    ``rel`` (C, M, 4, 4) transforms to them, ``present`` (C, M)), the window labels ``motion``
    (C, n) 0/1: :func:`~dynslam_jax.core.range_image.cloud_map_matches`, then the 2D map
    energy and solver (:func:`~dynslam_jax.classifier.label_map`, coherence by distance).
    Returns labels (C, n) int8, energy (C,), iterations (C,), status (C,)."""
    def one(q, v, sc, r, pr, mo, key):
        m = cloud_map_matches(q, v, slab, sc, r, pr, elevations, reach_m, columns=columns, search_cols=search_cols,
                              occlusion_margin_m=num.occlusion_margin_m)
        return label_map(m, v, mo, num, key, solver=solver, max_iter=max_iter, smooth_span=smooth_span, ordered=False)

    return jax.vmap(one)(q, q_valid, scans, rel, present, motion, keys)


def cloud_map_pass(log: CloudLog, labels: np.ndarray, params: Params, *, chunk: int = 8, seed: int = 0,
                   progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """(n_scans, n_players) int8 map labels of a cloud log (its poses the classifier's, refined
    scan to scan) given its window ``labels``: each scan against up to ``map_companions`` scans
    of the whole log outside its window (:func:`~dynslam_jax.horizon.cloud_companions`), in
    batches of ``chunk`` scans whose companions' range images travel as one slab."""
    from .horizon import cloud_companions

    players, valid = log.players()
    comp = cloud_companions(players, valid, log.poses, log.stamps, params)
    cells = log.images.cells
    S, M = comp.shape
    chunk = max(1, min(chunk, S))
    slots = min(S, chunk * M) if M else 1
    elev = np.asarray(log.images.elevations_rad, np.float32)
    reach = np.float32(params.map_reach_m)
    num, opts = params.numeric(), map_options(params)
    search = opts.pop("search_beams")
    motion = (labels == 1).astype(np.float32)
    keys = executables.window_keys(seed + 2, S)
    out = np.full((S, players.shape[1]), -1, np.int8)
    eye = np.eye(4)
    for start in range(0, S, chunk):
        stop = min(start + chunk, S)
        idx = np.arange(start, stop)
        c = comp[idx]
        uniq = np.unique(c[c >= 0])
        slab = np.zeros((slots,) + cells.shape[1:], np.float32)
        slab[:len(uniq)] = cells[uniq]
        present = c >= 0
        scans = np.where(present, np.searchsorted(uniq, np.maximum(c, 0)), 0).astype(np.int32)
        to = np.where(present[..., None, None], log.poses[np.maximum(c, 0)], eye)
        rel = (np.linalg.inv(to) @ log.poses[idx][:, None]).astype(np.float32)
        pad = chunk - len(idx)

        def padded(a):
            return np.concatenate([a, np.zeros((pad,) + a.shape[1:], a.dtype)]) if pad else a

        res = classify_cloud_map_windows(
            padded(players[idx].astype(np.float32)), padded(valid[idx] & (labels[idx] >= 0)), padded(scans),
            padded(rel), padded(present), padded(motion[idx]), slab.reshape(-1, 8), elev, reach, num,
            padded(np.asarray(keys[start:stop])), columns=cells.shape[2], search_cols=search, **opts)
        out[idx] = np.asarray(res[0])[: len(idx)]
        if progress is not None:
            progress(stop, S)
    return out

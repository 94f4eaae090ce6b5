"""A naive moving-beam baseline: a beam whose endpoint finds no neighbour in the next scans moves.

Used by ``experiments/compare_peers.py`` as the floor any method should beat. No energy, no
windows of players: each beam endpoint is looked up in the endpoints of the next ``k`` scans
(the scans before it near the log's end, as the forward windows of
:func:`dynslam_jax.core.windows.window_indices` do), all in the odometry frame.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .core.windows import window_indices
from .errors import InputError
from .log import LaserLog

__all__ = ["naive_labels"]


def naive_labels(log: LaserLog, *, radius_m: float = 0.2, next_scans: int = 5,
                 min_missing: float = 0.5) -> np.ndarray:
    """(n_scans, n_beams) int8 labels: 1 if a beam's endpoint has no endpoint of a companion scan
    within ``radius_m`` (metres, odometry frame) in more than ``min_missing`` (a fraction) of
    its ``next_scans`` companions, else 0; -1 for beams without a return.

    Raises:
      InputError: if the log has no more than ``next_scans`` scans, or the radius or the
        fraction is out of range.
    """
    if not (np.isfinite(radius_m) and radius_m > 0) or not (0 <= min_missing < 1) or next_scans < 1:
        raise InputError(
            f"naive baseline: expected radius_m > 0, 0 <= min_missing < 1, next_scans >= 1; "
            f"got {radius_m}, {min_missing}, {next_scans}"
        )
    _, nbr = window_indices(log.n_scans, next_scans)  # (S, k)
    pts = log.endpoints_world()  # (S, B, 2), NaN where no return
    trees = [cKDTree(p[v]) for p, v in zip(pts, log.valid)]
    labels = np.full(log.valid.shape, -1, np.int8)
    for s in range(log.n_scans):
        v = log.valid[s]
        q = pts[s][v]
        missing = np.zeros(len(q), np.int64)
        for c in nbr[s]:
            if trees[c].n == 0:
                missing += 1
                continue
            # the bound is exclusive; a neighbour at exactly radius_m counts as found
            dist, _ = trees[c].query(q, k=1, distance_upper_bound=np.nextafter(radius_m, np.inf))
            missing += ~np.isfinite(dist)
        labels[s, v] = (missing > min_missing * next_scans).astype(np.int8)
    return labels

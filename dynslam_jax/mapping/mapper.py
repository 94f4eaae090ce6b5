"""Log + labels -> trajectory and occupancy grid (no files; see :mod:`.writers`)."""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from ..config import Params
from ..errors import InputError
from ..log import LaserLog
from .grid import OccupancyGrid, beam_use, occupancy_grid
from .odometry import BACKENDS, OdometryResult

__all__ = ["MapResult", "build_map", "registration_mask"]


class MapResult(NamedTuple):
    odometry: OdometryResult  # poses (n_scans, 3) and per-scan ICP figures
    grid: OccupancyGrid
    use: np.ndarray  # (n_scans, n_beams) bool: the beams registered and marked in the grid
    labels: np.ndarray | None  # (n_scans, n_beams) int8 labels used (None: none given)
    backend: str
    filtered: bool


def registration_mask(log: LaserLog, labels: np.ndarray | None, filtered: bool) -> np.ndarray:
    """(n_scans, n_beams) bool: the static returns (labels == 0) when ``filtered``, else every return."""
    if not filtered:
        return log.valid.copy()
    if labels is None:
        raise InputError("filtered mapping needs labels")
    labels = np.asarray(labels)
    if labels.shape != (log.n_scans, log.n_beams):
        raise InputError(
            f"labels have shape {labels.shape}; the log {log.source} has {log.n_scans} scans x {log.n_beams} beams"
        )
    return (labels == 0) & log.valid


def build_map(
    log: LaserLog,
    labels: np.ndarray | None = None,
    *,
    filtered: bool = True,
    backend: str = "numpy-icp",
    params: Params | None = None,
    progress: Callable[[int, int], None] | None = None,
    phase: Callable[[str], None] | None = None,
) -> MapResult:
    """Register the scans with ``backend`` and cast them into an occupancy grid.

    With ``filtered`` only static beams (labels == 0) are registered and marked occupied; the
    others still clear the free space in front of them (see :func:`.grid.beam_use`). Without
    it every return is used like a static one.

    Args:
      log: the scans and their odometry.
      labels: (n_scans, n_beams) int8, 0 static, 1 dynamic, -1 no return; needed when filtered.
      backend: a key of :data:`.odometry.BACKENDS`.
      progress: called with (scans registered, n_scans) every few scans.
      phase: told 'registering', then 'building the grid', as they start.
    """
    p = params or Params()
    if backend not in BACKENDS:
        raise InputError(f"unknown odometry backend {backend!r}; expected one of {', '.join(BACKENDS)}")
    use = registration_mask(log, labels, filtered)
    phase = phase or (lambda name: None)
    phase("registering")
    odo = BACKENDS[backend](log, use, p, progress=progress)
    phase("building the grid")
    grid = occupancy_grid(odo.poses, log.ranges_m, log.beam_angles_rad, beam_use(log.ranges_m, log.valid, use, p), p)
    return MapResult(odo, grid, use, None if labels is None else np.asarray(labels), backend, filtered)

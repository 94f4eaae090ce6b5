"""Occupancy grid by vectorised ray casting (log-odds).

Every beam adds ``grid_hit_log_odds`` to the cell of its endpoint and removes
``grid_miss_log_odds`` from each cell it passes through before it. The updates are summed
(order-free, so all beams of a chunk are cast at once with ``np.bincount``); the grid is not
clamped during the updates.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.special import expit

from ..config import Params
from ..errors import InputError

__all__ = [
    "OccupancyGrid", "BeamUse", "beam_use", "occupancy_grid", "probabilities", "cell_states",
    "map_quality", "OCCUPIED_THRESH", "FREE_THRESH",
]

#: map_server's thresholds on the occupancy probability, as map_saver writes them.
OCCUPIED_THRESH, FREE_THRESH = 0.65, 0.196


class OccupancyGrid(NamedTuple):
    """A 2D grid; cell (i, j) covers x in origin_x + [j, j+1) * res, y in origin_y + [i, i+1) * res
    (row 0 is the lowest y, unlike an image)."""

    log_odds: np.ndarray  # (H, W) float32 summed log-odds, 0 = unknown
    hits: np.ndarray  # (H, W) int32 beam endpoints in the cell
    misses: np.ndarray  # (H, W) int32 beams that passed through the cell
    origin_xy_m: np.ndarray  # (2,) world position of the lower-left corner of cell (0, 0), metres
    resolution_m: float  # cell side, metres


class BeamUse(NamedTuple):
    """Which beams do what in the grid."""

    hit: np.ndarray  # (n_scans, n_beams) bool: the endpoint marks a cell occupied
    free: np.ndarray  # (n_scans, n_beams) bool: the beam clears the cells before its end
    free_range_m: np.ndarray  # (n_scans, n_beams) float64 length cleared, metres


def beam_use(ranges_m: np.ndarray, valid: np.ndarray, static: np.ndarray, params: Params) -> BeamUse:
    """The grid's use of each beam.

    Static returns (``static`` True) within ``map_max_range_m`` mark their endpoint and clear the
    way to it; returns beyond that range only clear up to it. Returns that are not static (the
    moving objects) clear the way up to one cell before the object, never mark it: the space in
    front of a person is free, the person is not part of the map. No-return beams are not used
    (no return can also mean glass or a black surface).

    Args:
      ranges_m: (S, B) ranges, metres; valid: (S, B) bool; static: (S, B) bool.
    """
    r = ranges_m.astype(np.float64)
    valid = np.asarray(valid, bool)
    static = np.asarray(static, bool) & valid
    near = r <= params.map_max_range_m
    hit = static & near
    free_range = np.where(hit, r, np.where(~near, params.map_max_range_m, r - params.grid_resolution_m))
    free = valid & (free_range > 0)
    return BeamUse(hit, free, np.where(free, free_range, 0.0))


def _extent(poses: np.ndarray, ends: np.ndarray, res: float, margin_m: float = 1.0, max_cells: int | None = None):
    pts = np.concatenate([poses[:, :2], ends.reshape(-1, 2)])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if not len(pts):
        raise InputError("no finite pose or beam endpoint to build a map from")
    lo = np.floor((pts.min(axis=0) - margin_m) / res) * res
    hi = pts.max(axis=0) + margin_m
    cells = np.ceil((hi - lo) / res)  # float: a huge extent must not overflow an int cast
    if max_cells is not None and float(cells[0]) * float(cells[1]) > max_cells:
        span = hi - lo
        raise InputError(
            f"the map would be {cells[0]:.3g} x {cells[1]:.3g} cells of {res} m ({span[0]:.4g} m x {span[1]:.4g} m); "
            f"expected at most grid_max_cells={max_cells} (raise grid_resolution_m or check the odometry)"
        )
    shape = cells.astype(int)
    return lo, (int(shape[1]), int(shape[0]))  # (H, W)


def occupancy_grid(
    poses: np.ndarray,
    ranges_m: np.ndarray,
    beam_angles_rad: np.ndarray,
    use: BeamUse,
    params: Params | None = None,
    *,
    chunk_samples: int = 4_000_000,
) -> OccupancyGrid:
    """Cast every beam into a grid that covers the path and every beam.

    Each beam is sampled every half cell from the laser to its free range; consecutive samples
    in one cell count once (a straight ray never comes back to a cell it left), the endpoint's
    cell is not cleared by its own beam. Beams are processed in chunks of about
    ``chunk_samples`` samples, so memory stays bounded on long logs.

    Args:
      poses: (S, 3) laser poses (x_m, y_m, theta_rad) the scans are drawn from.
      ranges_m: (S, B) ranges, metres.
      beam_angles_rad: (B,) beam directions in the laser frame.
      use: from :func:`beam_use`.
      params: ``grid_resolution_m``, ``grid_hit_log_odds``, ``grid_miss_log_odds``.
    """
    p = params or Params()
    res = p.grid_resolution_m
    ang = poses[:, 2:3] + beam_angles_rad[None, :]  # (S, B)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (S, B, 2)
    origin = np.broadcast_to(poses[:, None, :2], dirs.shape)
    r = ranges_m.astype(np.float64)
    any_beam = use.free | use.hit
    reach = np.where(use.hit, r, use.free_range_m)
    ends = np.where(any_beam[..., None], origin + reach[..., None] * dirs, np.nan)
    lo, (H, W) = _extent(poses, ends, res, max_cells=p.grid_max_cells)

    def cell(xy: np.ndarray) -> np.ndarray:
        ij = np.floor((xy - lo) / res).astype(np.int64)
        return np.clip(ij[..., 1], 0, H - 1) * W + np.clip(ij[..., 0], 0, W - 1)

    hit_cells = cell(ends[use.hit])
    hits = np.bincount(hit_cells, minlength=H * W)
    end_cell = np.where(use.hit, cell(np.nan_to_num(ends)), -1)  # (S, B)

    sel = np.flatnonzero(use.free.ravel())
    o, d = origin.reshape(-1, 2)[sel], dirs.reshape(-1, 2)[sel]
    length, own_end = use.free_range_m.ravel()[sel], end_cell.ravel()[sel]
    step = 0.5 * res
    counts = np.ceil(length / step).astype(np.int64)
    misses = np.zeros(H * W, np.int64)
    cum = np.cumsum(counts)
    total = int(cum[-1]) if len(cum) else 0
    n_chunks = -(-total // chunk_samples)
    cuts = np.searchsorted(cum, np.arange(1, n_chunks) * chunk_samples, side="right")
    edges = np.unique(np.concatenate([[0], cuts, [len(sel)]]))
    for start, stop in zip(edges[:-1], edges[1:]):
        c = counts[start:stop]
        ray = np.repeat(np.arange(stop - start), c)
        first = np.repeat(np.cumsum(c) - c, c)
        t = (np.arange(len(ray)) - first) * step
        cells = cell(o[start:stop][ray] + t[:, None] * d[start:stop][ray])
        new = np.ones(len(cells), bool)
        new[1:] = (cells[1:] != cells[:-1]) | (ray[1:] != ray[:-1])
        new &= cells != own_end[start:stop][ray]
        misses += np.bincount(cells[new], minlength=H * W)
    log_odds = hits * p.grid_hit_log_odds - misses * p.grid_miss_log_odds
    return OccupancyGrid(
        log_odds.reshape(H, W).astype(np.float32),
        hits.reshape(H, W).astype(np.int32),
        misses.reshape(H, W).astype(np.int32),
        lo,
        float(res),
    )


def probabilities(grid: OccupancyGrid) -> np.ndarray:
    """(H, W) occupancy probability of each cell (0.5 where never observed)."""
    return expit(grid.log_odds.astype(np.float64))


def cell_states(grid: OccupancyGrid, occupied_thresh: float = OCCUPIED_THRESH, free_thresh: float = FREE_THRESH) -> np.ndarray:
    """(H, W) int8: 1 occupied (p > occupied_thresh), 0 free (p < free_thresh), -1 unknown --
    the rule map_server applies to the image."""
    prob = probabilities(grid)
    return np.where(prob > occupied_thresh, 1, np.where(prob < free_thresh, 0, -1)).astype(np.int8)


def map_quality(grid: OccupancyGrid) -> dict[str, float]:
    """Numbers for a map without ground truth.

    ``uncertain_share``: of the cells observed at least once, the share that are neither
    occupied nor free (conflicting evidence: something was there and then was not).
    ``contested_share``: of the cells ever hit, the share that beams also passed through at
    least as often as they were hit (ghosts of moving objects, or misregistration).
    ``occupied_cells``: cells that are occupied.
    """
    seen = (grid.hits + grid.misses) > 0
    states = cell_states(grid)
    hit = grid.hits > 0
    return {
        "uncertain_share": float(((states == -1) & seen).sum() / max(seen.sum(), 1)),
        "contested_share": float((hit & (grid.misses >= grid.hits)).sum() / max(hit.sum(), 1)),
        "occupied_cells": int((states == 1).sum()),
    }

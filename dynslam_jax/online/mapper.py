"""An online mapper: each labelled scan's static beams registered by the numpy ICP of
:mod:`dynslam_jax.mapping` and cast into a growing occupancy grid. Arrays in, arrays out.

The poses are :class:`~dynslam_jax.mapping.odometry.IcpTracker`'s, the one that
``numpy_icp_odometry`` (``dynslam map``) runs over a log, so the online trajectory is the
batch mapper's. The grid adds each scan's counts (cast by ``mapping.grid.occupancy_grid`` on
that scan alone) into a grid that grows as the robot goes; cell counts equal the batch grid's
of the same poses up to samples that fall on a cell boundary (the two grids' origins differ
by whole cells, computed in floating point).
"""

from __future__ import annotations

import numpy as np

from ..config import Params
from ..errors import InputError
from ..mapping.grid import OccupancyGrid, beam_use, occupancy_grid
from ..mapping.odometry import IcpTracker

__all__ = ["OnlineGrid", "OnlineMapper"]

_GROW_M = 10.0  # a growing grid gets this much room beyond the new scan, so it rarely reallocates


class OnlineGrid:
    """Log-odds counts of the scans cast so far, on cells aligned to ``grid_resolution_m``."""

    def __init__(self, params: Params | None = None):
        self.params = p = params or Params()
        self.res = p.grid_resolution_m
        self.hits = np.zeros((0, 0), np.int64)
        self.misses = np.zeros((0, 0), np.int64)
        self.origin_cells = np.zeros(2, np.int64)  # (x, y) of cell (0, 0) in whole cells

    def add(self, pose: np.ndarray, ranges_m: np.ndarray, beam_angles_rad: np.ndarray, valid: np.ndarray,
            static: np.ndarray) -> None:
        """Cast one scan: ``pose`` (3,), ``ranges_m``, ``valid``, ``static`` (n_beams,)."""
        use = beam_use(ranges_m[None], valid[None], static[None], self.params)
        g = occupancy_grid(np.asarray(pose, np.float64)[None], ranges_m[None], beam_angles_rad, use, self.params)
        lo = np.round(g.origin_xy_m / self.res).astype(np.int64)  # the scan's origin, whole cells
        h, w = g.hits.shape
        self._fit(lo, lo + np.array([w, h]))
        j, i = lo - self.origin_cells
        self.hits[i:i + h, j:j + w] += g.hits
        self.misses[i:i + h, j:j + w] += g.misses

    def _fit(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Grow the arrays to cover cells lo .. hi (x, y), with room to spare."""
        H, W = self.hits.shape
        cur_lo, cur_hi = self.origin_cells, self.origin_cells + np.array([W, H])
        if H and np.all(lo >= cur_lo) and np.all(hi <= cur_hi):
            return
        room = int(np.ceil(_GROW_M / self.res))
        new_lo = np.minimum(cur_lo, lo - room) if H else lo - room
        new_hi = np.maximum(cur_hi, hi + room) if H else hi + room
        nw, nh = (new_hi - new_lo).tolist()
        if nw * nh > self.params.grid_max_cells:
            raise InputError(f"the online map would be {nw} x {nh} cells of {self.res} m; expected at most "
                             f"grid_max_cells={self.params.grid_max_cells} (raise grid_resolution_m or check the odometry)")
        hits, misses = np.zeros((nh, nw), np.int64), np.zeros((nh, nw), np.int64)
        if H:
            j, i = cur_lo - new_lo
            hits[i:i + H, j:j + W], misses[i:i + H, j:j + W] = self.hits, self.misses
        self.hits, self.misses, self.origin_cells = hits, misses, new_lo

    def grid(self) -> OccupancyGrid:
        """The counts so far as an :class:`~dynslam_jax.mapping.grid.OccupancyGrid`."""
        p = self.params
        log_odds = self.hits * p.grid_hit_log_odds - self.misses * p.grid_miss_log_odds
        return OccupancyGrid(log_odds.astype(np.float32), self.hits.astype(np.int32), self.misses.astype(np.int32),
                             self.origin_cells * self.res, float(self.res))


class OnlineMapper:
    """ICP on each scan's static beams (from its odometry pose), then the grid.

    ``add(ranges, valid, labels, odom_pose)`` returns the registered laser pose (3,).
    """

    def __init__(self, beam_angles_rad: np.ndarray, params: Params | None = None):
        self.params = params or Params()
        self.angles = np.asarray(beam_angles_rad, np.float64)
        self.tracker = IcpTracker(self.params)
        self.grid = OnlineGrid(self.params)
        self.last_pose: np.ndarray | None = None

    def add(self, ranges_m: np.ndarray, valid: np.ndarray, labels: np.ndarray, odom_pose: np.ndarray) -> np.ndarray:
        static = (np.asarray(labels) == 0) & np.asarray(valid, bool)
        r = np.asarray(ranges_m, np.float64)
        keep = static & (r <= self.params.map_max_range_m)
        r = np.where(keep, r, np.nan)
        points = np.stack([r * np.cos(self.angles), r * np.sin(self.angles)], axis=-1)  # mapping.scan_points
        pose, _res, _n, _ok = self.tracker.add(points, odom_pose)
        self.grid.add(pose, np.asarray(ranges_m, np.float32), self.angles, np.asarray(valid, bool), static)
        self.last_pose = pose
        return pose

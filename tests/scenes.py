"""Generated laser logs of any beam geometry for the reader and geometry tests.

The simulator (``dynslam_jax.sim``) draws 180-degree scans; these tests also need 0.5- and
0.25-degree lasers, a 270-degree field of view and beams with no return, so this casts its own
room with the simulator's ray caster.
"""

from __future__ import annotations

import math

import numpy as np

from dynslam_jax import LaserLog
from dynslam_jax.sim.raycast import cast_circles, cast_segments

NO_RETURN_M = 81.83  # what the CMU robots report for no return (8183 cm)


def _walls() -> np.ndarray:
    """A 16 m x 8 m room whose top wall has a 3 m doorway (beams through it do not return)."""
    x0, y0, x1, y1 = -2.0, -4.0, 14.0, 4.0
    segs = [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, 7.0, y1), (4.0, y1, x0, y1), (x0, y1, x0, y0),
            (4.0, 1.5, 4.6, 1.5), (4.6, 1.5, 4.6, 2.1), (4.6, 2.1, 4.0, 2.1), (4.0, 2.1, 4.0, 1.5)]
    return np.array(segs, np.float64)


def room_log(angles: np.ndarray, *, n_scans: int = 30, seed: int = 0, dt_s: float = 0.2,
             max_range_m: float = 30.0) -> tuple[LaserLog, np.ndarray]:
    """A robot driving along the room while a person crosses in front of it, scanned at beam
    ``angles`` (n,) radians (ascending). Returns the log (odometry = true poses, ranges with
    1 cm noise, no return = ``NO_RETURN_M``) and the (n_scans, n) int8 truth (1 person, 0
    walls, -1 no return)."""
    rng = np.random.default_rng(seed)
    angles = np.asarray(angles, np.float64)
    n = len(angles)
    walls = _walls()
    t = np.arange(n_scans) * dt_s
    poses = np.stack([0.3 * t, 0.05 * np.sin(0.3 * t), 0.02 * np.sin(0.2 * t)], axis=1)
    ranges = np.empty((n_scans, n), np.float32)
    truth = np.empty((n_scans, n), np.int8)
    for k in range(n_scans):
        y = -3.0 + 6.0 * ((t[k] / 6.0) % 1.0)
        centre = np.array([poses[k, 0] + 3.5, y])
        legs = np.array([centre + [0.1, 0.12], centre + [-0.1, -0.12]])
        origin = np.repeat(poses[k : k + 1, :2], n, axis=0)
        ang = poses[k, 2] + angles
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        d_wall = cast_segments(origin, dirs, walls)
        d_leg, _ = cast_circles(origin, dirs, legs, np.full(2, 0.08))
        d = np.minimum(d_wall, d_leg)
        hit = np.isfinite(d) & (d < max_range_m)
        ranges[k] = np.where(hit, d + rng.normal(0, 0.01, n), NO_RETURN_M)
        truth[k] = np.where(hit, (d_leg < d_wall).astype(np.int8), -1)
    log = LaserLog(ranges_m=ranges, valid=truth >= 0, beam_angles_rad=angles, laser_poses=poses,
                   stamps=t.copy(), source=f"<room seed={seed}>")
    return log, truth


def fan(n: int, fov_rad: float = math.pi, *, start_rad: float | None = None, closed: bool = True) -> np.ndarray:
    """(n,) evenly spaced ascending beam angles over ``fov_rad``, centred on 0 unless
    ``start_rad`` is given; ``closed``: the first and last beam at the two ends."""
    start = -fov_rad / 2 if start_rad is None else start_rad
    step = fov_rad / (n - 1) if closed else fov_rad / n
    return start + np.arange(n) * step

"""A small labelled scene for ``dynslam demo`` and the tests: a room and a walking person.

The full simulator (scene families, cars, stop-and-go, drift models) builds on the same ray
caster; this scene is deliberately simple and fully deterministic per seed.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..io.text import beam_angles
from ..log import LaserLog
from .raycast import cast_circles, cast_segments

__all__ = ["Scene", "demo_scene"]


class Scene(NamedTuple):
    log: LaserLog  # what the robot records: odometry poses, noisy ranges
    truth: np.ndarray  # (n_scans, n_beams) int8: 1 beam hits a moving object, 0 static, -1 none
    true_poses: np.ndarray  # (n_scans, 3) true laser poses
    # (n_scans, n_beams) int8: 1 the surface hit is not a permanent part of the world (a mover,
    # moving at that instant or not; a fixture there for part of the log), 0 permanent, -1 none
    map_truth: np.ndarray | None = None


def _box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float, float, float]]:
    return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]


def demo_scene(
    n_scans: int = 80,
    n_beams: int = 180,
    *,
    seed: int = 0,
    dt_s: float = 0.2,
    robot_speed_mps: float = 0.3,
    person_speed_mps: float = 1.0,
    range_noise_m: float = 0.01,
    odom_noise: float = 0.002,
    max_range_m: float = 80.0,
) -> Scene:
    """A 16 m x 8 m room with two pillars; the robot drives along it while a person (two legs,
    8 cm radius, swinging) crosses in front of it and back.

    Odometry: the true increments with Gaussian noise of ``odom_noise`` (m per m and rad per
    m travelled), integrated, so it drifts.
    """
    rng = np.random.default_rng(seed)
    walls = np.array(
        _box(-2.0, -4.0, 14.0, 4.0) + _box(4.0, 1.5, 4.6, 2.1) + _box(9.0, -2.6, 9.6, -2.0),
        dtype=np.float64,
    )
    t = np.arange(n_scans) * dt_s
    true = np.stack([robot_speed_mps * t, 0.05 * np.sin(0.3 * t), 0.02 * np.sin(0.2 * t)], axis=1)

    # Odometry: noisy increments in the robot frame, integrated.
    odom = np.zeros_like(true)
    odom[0] = true[0]
    for k in range(1, n_scans):
        c, s = math.cos(true[k - 1, 2]), math.sin(true[k - 1, 2])
        dxw, dyw = true[k, :2] - true[k - 1, :2]
        dx, dy, dth = c * dxw + s * dyw, -s * dxw + c * dyw, true[k, 2] - true[k - 1, 2]
        step = math.hypot(dx, dy)
        dx, dy = dx + rng.normal(0, odom_noise) * step, dy + rng.normal(0, odom_noise) * step
        dth = dth + rng.normal(0, odom_noise) * step
        c, s = math.cos(odom[k - 1, 2]), math.sin(odom[k - 1, 2])
        odom[k] = odom[k - 1] + [c * dx - s * dy, s * dx + c * dy, dth]

    angles = beam_angles(n_beams)
    ranges = np.empty((n_scans, n_beams), np.float32)
    truth = np.empty((n_scans, n_beams), np.int8)
    period = 2 * 6.0 / person_speed_mps  # crosses 6 m and back
    for k in range(n_scans):
        phase = (t[k] % period) / period
        y = -3.0 + 6.0 * (2 * phase if phase < 0.5 else 2 - 2 * phase)
        centre = np.array([true[k, 0] + 3.5, y])
        swing = 0.15 * math.sin(2 * math.pi * t[k] / 0.8)
        legs = np.array([centre + [swing, 0.12], centre + [-swing, -0.12]])
        origin = np.repeat(true[k : k + 1, :2], n_beams, axis=0)
        ang = true[k, 2] + angles
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        d_wall = cast_segments(origin, dirs, walls)
        d_leg, _ = cast_circles(origin, dirs, legs, np.full(2, 0.08))
        d = np.minimum(d_wall, d_leg)
        hit = np.isfinite(d) & (d < max_range_m)
        noisy = d + rng.normal(0, range_noise_m, n_beams)
        ranges[k] = np.where(hit, noisy, max_range_m + 1.83)
        truth[k] = np.where(hit, (d_leg < d_wall).astype(np.int8), -1)

    log = LaserLog(
        ranges_m=ranges,
        valid=truth >= 0,
        beam_angles_rad=angles,
        laser_poses=odom,
        stamps=t.copy(),
        source=f"<demo scene seed={seed}>",
    )
    return Scene(log, truth, true, truth.copy())  # the one person never stands still

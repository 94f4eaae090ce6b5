"""A small labelled 3D scene: a lidar moving through a room with pillars while a box drives by.

Ray casting against axis-aligned boxes (numpy, the slab method). Deterministic per seed.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["Scene3D", "box_scene_3d", "cast_boxes"]


class Scene3D(NamedTuple):
    clouds: list  # per scan, (m_k, 3) float32 points in the sensor frame, metres
    truth: list  # per scan, (m_k,) int8: 1 on the moving box, 0 static
    poses: np.ndarray  # (n_scans, 4, 4) true sensor poses in the world frame
    stamps: np.ndarray  # (n_scans,) seconds


def cast_boxes(origin: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, inside: bool) -> np.ndarray:
    """Distance along each ray (R, 3) from ``origin`` (3,) to boxes [lo, hi] (K, 3) each.

    ``inside=False``: the first entry into any box (+inf: none). ``inside=True``: the exit from
    the (single, enclosing) box -- the walls, floor and ceiling of a room around the origin.
    Returns (R,).
    """
    d = np.where(np.abs(dirs) < 1e-12, 1e-12, dirs)[:, None, :]  # (R, 1, 3)
    t1 = (lo[None] - origin) / d
    t2 = (hi[None] - origin) / d
    near = np.max(np.minimum(t1, t2), axis=-1)  # (R, K)
    far = np.min(np.maximum(t1, t2), axis=-1)
    if inside:
        return np.min(far, axis=1)
    hit = (near <= far) & (near > 1e-9)
    return np.min(np.where(hit, near, np.inf), axis=1)


def _rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def box_scene_3d(
    n_scans: int = 10,
    *,
    seed: int = 0,
    dt_s: float = 0.1,
    rings: int = 32,
    elevation_deg: tuple[float, float] = (-15.0, 15.0),
    azimuths: int = 360,
    sensor_speed_mps: float = 0.5,
    box_speed_mps: float = 2.0,
    range_noise_m: float = 0.01,
) -> Scene3D:
    """A 16 m x 12 m x 4 m room with eight pillars; the lidar (``rings`` rings over
    ``elevation_deg``, 1.2 m up) drives along +x, turning slowly, while a 1.5 m x 1.5 m x 1.8 m box
    comes towards it along -x at ``box_speed_mps``, from 7 m ahead.
    """
    rng = np.random.default_rng(seed)
    room_lo, room_hi = np.array([[-8.0, -6.0, 0.0]]), np.array([[8.0, 6.0, 4.0]])
    pillars_lo = np.array([
        [-6.0, 3.0, 0.0], [-4.0, -3.5, 0.0], [-1.0, 2.5, 0.0], [0.5, -2.8, 0.0],
        [2.5, 3.2, 0.0], [4.0, -4.0, 0.0], [6.0, 2.0, 0.0], [-5.5, -1.5, 0.0],
    ])
    pillars_hi = pillars_lo + np.array([0.5, 0.5, 4.0])
    elev = np.deg2rad(np.linspace(elevation_deg[0], elevation_deg[1], rings))
    azim = np.linspace(-math.pi, math.pi, azimuths, endpoint=False)
    e, a = np.meshgrid(elev, azim, indexing="ij")
    dirs_s = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)

    stamps = np.arange(n_scans) * dt_s
    poses = np.tile(np.eye(4), (n_scans, 1, 1))
    clouds, truth = [], []
    for k, t in enumerate(stamps):
        yaw = 0.05 * t
        R = _rot_z(yaw)
        origin = np.array([-2.0 + sensor_speed_mps * t, 0.0, 1.2])
        poses[k, :3, :3], poses[k, :3, 3] = R, origin
        box_lo = np.array([[5.0 - box_speed_mps * t, -1.2, 0.0]])
        box_hi = box_lo + np.array([1.5, 1.5, 1.8])
        dirs_w = dirs_s @ R.T
        d_room = cast_boxes(origin, dirs_w, room_lo, room_hi, inside=True)
        d_pillar = cast_boxes(origin, dirs_w, pillars_lo, pillars_hi, inside=False)
        d_box = cast_boxes(origin, dirs_w, box_lo, box_hi, inside=False)
        d = np.minimum(np.minimum(d_room, d_pillar), d_box)
        ok = np.isfinite(d)
        noisy = d + rng.normal(0.0, range_noise_m, d.shape)
        clouds.append((dirs_s[ok] * noisy[ok, None]).astype(np.float32))
        truth.append((d_box[ok] <= d[ok]).astype(np.int8))
    return Scene3D(clouds, truth, poses, stamps)

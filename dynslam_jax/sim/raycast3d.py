"""Ray casting against the 3D simulator's shapes: horizontal planes, solid boxes, vertical
cylinders and wedge ramps, many rays at once (numpy)."""

from __future__ import annotations

import numpy as np

__all__ = ["cast_planes", "cast_solid_boxes", "cast_cylinders", "cast_ramps", "EPS"]

EPS = 1e-6  # a hit must lie this far (m) in front of the origin

def _safe(d: np.ndarray) -> np.ndarray:
    return np.where(np.abs(d) < 1e-12, 1e-12, d)


def _nearest(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest of t (R, C) over C and its index (-1 where all are inf)."""
    if t.shape[1] == 0:
        return np.full(t.shape[0], np.inf), np.full(t.shape[0], -1)
    which = np.argmin(t, axis=1)
    dist = t[np.arange(len(t)), which]
    return dist, np.where(np.isfinite(dist), which, -1)


def cast_planes(origin: np.ndarray, dirs: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each ray to the nearest horizontal plane, and which plane.

    Args:
      origin: (3,) ray origin, m.
      dirs: (R, 3) unit directions.
      z: (P,) plane heights, m.

    Returns:
      (R,) distances (+inf: no hit) and (R,) plane index (-1: none).
    """
    t = (np.asarray(z, np.float64)[None, :] - origin[2]) / _safe(dirs[:, 2])[:, None]
    return _nearest(np.where(t > EPS, t, np.inf))


def cast_solid_boxes(origin: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray, *,
                     max_dist: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each ray to the nearest solid axis-aligned box, and which box (slab method).

    Boxes holding the origin are not seen. Each box is tested only against the rays inside
    the cone of its bounding sphere, so many small far boxes cost little.

    Args:
      origin: (3,) ray origin, m.
      dirs: (R, 3) unit directions.
      lo, hi: (K, 3) box corners, m.
      max_dist: boxes entirely farther than this (m) are skipped.

    Returns:
      (R,) distances (+inf: no hit) and (R,) box index (-1: none).
    """
    n = len(dirs)
    best, which = np.full(n, np.inf), np.full(n, -1)
    centre = 0.5 * (lo + hi) - origin
    radius = 0.5 * np.linalg.norm(hi - lo, axis=1)
    dist = np.linalg.norm(centre, axis=1)
    keep = np.nonzero(dist - radius <= max_dist)[0]
    if len(keep) == 0:
        return best, which
    centre, radius, dist = centre[keep], radius[keep], dist[keep]
    cos_lim = np.where(dist > radius, np.sqrt(np.maximum(1.0 - (radius / np.maximum(dist, 1e-12)) ** 2, 0.0)), -2.0)
    cos_ray = dirs @ np.ascontiguousarray((centre / np.maximum(dist, 1e-12)[:, None]).T)  # (R, K)
    ri, kk = np.nonzero(cos_ray >= cos_lim[None, :] - 1e-9)
    ki = keep[kk]
    inv = (1.0 / _safe(dirs)).T  # (3, R)
    near, far = np.full(len(ri), -np.inf), np.full(len(ri), np.inf)
    for j in range(3):
        s = inv[j][ri]
        t1, t2 = (lo[:, j] - origin[j])[ki] * s, (hi[:, j] - origin[j])[ki] * s
        near, far = np.maximum(near, np.minimum(t1, t2)), np.minimum(far, np.maximum(t1, t2))
    t = np.where((near <= far) & (near > EPS), near, np.inf)
    np.minimum.at(best, ri, t)
    win = np.isfinite(t) & (t == best[ri])
    which[ri[win]] = ki[win]
    return best, which


def cast_cylinders(origin: np.ndarray, dirs: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                   heights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each ray to the nearest vertical cylinder standing on z = 0 (its side
    for 0 <= z <= height, and its top cap), and which cylinder.

    Cylinders holding the origin are not seen. Each cylinder is tested only against the rays
    whose horizontal direction points into its circle.

    Args:
      origin: (3,) ray origin, m.
      dirs: (R, 3) unit directions.
      centres: (C, 2) axis positions, m; radii, heights: (C,), m.

    Returns:
      (R,) distances (+inf: no hit) and (R,) cylinder index (-1: none).
    """
    centres = np.asarray(centres, np.float64).reshape(-1, 2)
    radii, heights = np.asarray(radii, np.float64), np.asarray(heights, np.float64)
    n = len(dirs)
    best, which = np.full(n, np.inf), np.full(n, -1)
    w = centres - origin[None, :2]  # (C, 2) origin to axis
    d_xy = np.linalg.norm(w, axis=1)
    inside = (d_xy < radii) & (origin[2] >= 0) & (origin[2] <= heights)
    keep = np.nonzero(~inside)[0]
    if len(keep) == 0:
        return best, which
    w, d_xy, r, h = w[keep], d_xy[keep], radii[keep], heights[keep]
    cos_lim = np.where(d_xy > r, np.sqrt(np.maximum(1.0 - (r / np.maximum(d_xy, 1e-12)) ** 2, 0.0)), -2.0)
    flat = np.linalg.norm(dirs[:, :2], axis=1)
    cos_ray = (dirs[:, :2] / np.maximum(flat, 1e-12)[:, None]) @ np.ascontiguousarray((w / np.maximum(d_xy, 1e-12)[:, None]).T)
    ri, kk = np.nonzero(cos_ray >= cos_lim[None, :] - 1e-9)
    dx, dy, dz = dirs[ri, 0], dirs[ri, 1], dirs[ri, 2]
    wx, wy, rr, hh = w[kk, 0], w[kk, 1], r[kk], h[kk]
    a = np.maximum(dx * dx + dy * dy, 1e-18)
    b = dx * wx + dy * wy  # half the linear coefficient, sign flipped
    disc = b * b - a * (wx * wx + wy * wy - rr * rr)
    t = (b - np.sqrt(np.maximum(disc, 0.0))) / a  # entry through the side
    z = origin[2] + t * dz
    side = np.where((disc >= 0) & (t > EPS) & (z >= 0) & (z <= hh), t, np.inf)
    tc = (hh - origin[2]) / _safe(dz)  # the top cap
    px, py = tc * dx - wx, tc * dy - wy
    cap = np.where((tc > EPS) & (px * px + py * py <= rr * rr), tc, np.inf)
    t = np.minimum(side, cap)
    np.minimum.at(best, ri, t)
    win = np.isfinite(t) & (t == best[ri])
    which[ri[win]] = keep[kk[win]]
    return best, which


def cast_ramps(origin: np.ndarray, dirs: np.ndarray, ramps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance to the nearest wedge ramp (see :class:`~dynslam_jax.sim.lidar3d.RingWorld`), which ramp, and whether
    its slope (True) or a side or end face (False) was hit."""
    n = len(dirs)
    if len(ramps) == 0:
        return np.full(n, np.inf), np.full(n, -1), np.zeros(n, bool)
    x0, x1, y0, y1, h = (ramps[:, i][None, :] for i in range(5))
    lo_x, hi_x = np.minimum(x0, x1), np.maximum(x0, x1)
    s = h / (x1 - x0)  # slope dz/dx
    o, d = origin, dirs
    dx, dy, dz = d[:, 0:1], d[:, 1:2], d[:, 2:3]

    def at(t):
        return o[0] + t * dx, o[1] + t * dy, o[2] + t * dz

    def ahead(t, ok):
        return np.where(ok & (t > EPS), t, np.inf)

    t_slope = (s * (o[0] - x0) - o[2]) / _safe(dz - s * dx)
    px, py, _ = at(t_slope)
    slope = ahead(t_slope, (px >= lo_x) & (px <= hi_x) & (py >= y0) & (py <= y1))
    faces = []
    for y_side in (y0, y1):
        t = (y_side - o[1]) / _safe(dy)
        px, _, pz = at(t)
        faces.append(ahead(t, (px >= lo_x) & (px <= hi_x) & (pz >= 0) & (pz <= s * (px - x0))))
    t = (x1 - o[0]) / _safe(dx)
    _, py, pz = at(t)
    faces.append(ahead(t, (py >= y0) & (py <= y1) & (pz >= 0) & (pz <= h)))
    side = np.minimum.reduce(faces)
    dist, which = _nearest(np.minimum(slope, side))
    on_slope = np.zeros(n, bool)
    hit = which >= 0
    on_slope[hit] = slope[hit, which[hit]] <= side[hit, which[hit]]
    return dist, which, on_slope



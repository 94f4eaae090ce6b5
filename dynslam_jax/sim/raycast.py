"""Vectorised 2D ray casting against segments, circles and oriented boxes (numpy).

Moving shapes (circles, boxes) may carry a leading batch axis shared with the rays, so a whole
log is cast in one call: rays (N, R, 2) against shapes (N, C, ...) of the same N scans.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cast_segments", "cast_circles", "cast_boxes", "box_segments"]

_EPS = 1e-9  # a hit must lie this far (metres) in front of the origin


def cast_segments(origins: np.ndarray, dirs: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance along each ray to the nearest segment.

    Args:
      origins: (R, 2) ray origins, metres.
      dirs: (R, 2) unit directions.
      segments: (S, 4) segments (x0, y0, x1, y1), metres.

    Returns:
      (R,) distances; +inf where a ray hits nothing.
    """
    if len(segments) == 0:
        return np.full(len(origins), np.inf)
    a = segments[None, :, :2]
    e = segments[None, :, 2:] - a  # (1, S, 2)
    o = origins[:, None, :]
    v = dirs[:, None, :]
    w = a - o  # (R, S, 2)
    den = v[..., 0] * e[..., 1] - v[..., 1] * e[..., 0]  # cross(v, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / den  # along the ray
        u = (w[..., 0] * v[..., 1] - w[..., 1] * v[..., 0]) / den  # along the segment
    hit = (np.abs(den) > 1e-12) & (t > _EPS) & (u >= 0.0) & (u <= 1.0)
    return np.where(hit, t, np.inf).min(axis=1)


def _nearest(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest of t (..., R, C) over C and its index (-1 where all are inf)."""
    which = np.argmin(t, axis=-1)
    dist = np.take_along_axis(t, which[..., None], axis=-1)[..., 0]
    return dist, np.where(np.isfinite(dist), which, -1)


def cast_circles(origins: np.ndarray, dirs: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each ray to the nearest circle, and which circle.

    Args:
      origins, dirs: (..., R, 2) ray origins (metres) and unit directions.
      centres: (..., C, 2) metres (the same leading axes as the rays, or none); radii: (C,).

    Returns:
      (..., R) distances (+inf: no hit) and (..., R) index of the circle hit (-1: none).
    """
    if centres.shape[-2] == 0:
        shape = np.broadcast_shapes(origins.shape[:-1], centres.shape[:-2] + (1,))
        return np.full(shape, np.inf), np.full(shape, -1)
    w = centres[..., None, :, :] - origins[..., :, None, :]  # (..., R, C, 2)
    b = np.einsum("...rck,...rk->...rc", w, dirs)
    c = np.einsum("...rck,...rck->...rc", w, w) - np.asarray(radii) ** 2
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    t = np.where(b - root > _EPS, b - root, b + root)  # origin inside a circle: far side
    t = np.where((disc >= 0) & (t > _EPS), t, np.inf)
    return _nearest(t)


def cast_boxes(
    origins: np.ndarray, dirs: np.ndarray, centres: np.ndarray, headings: np.ndarray, half_sizes: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each ray to the nearest oriented box, and which box (slab method).

    Args:
      origins, dirs: (..., R, 2) ray origins (metres) and unit directions.
      centres: (..., K, 2) box centres, metres (the rays' leading axes, or none).
      headings: (..., K) box orientations, radians (the box's x axis in the world).
      half_sizes: (K, 2) half length and half width, metres.

    Returns:
      (..., R) distances (+inf: no hit) and (..., R) index of the box hit (-1: none).
    """
    if centres.shape[-2] == 0:
        shape = np.broadcast_shapes(origins.shape[:-1], centres.shape[:-2] + (1,))
        return np.full(shape, np.inf), np.full(shape, -1)
    c, s = np.cos(headings)[..., None, :], np.sin(headings)[..., None, :]  # (..., 1, K)
    w = origins[..., :, None, :] - centres[..., None, :, :]  # (..., R, K, 2) box -> origin
    ox = c * w[..., 0] + s * w[..., 1]  # origin in the box frame
    oy = -s * w[..., 0] + c * w[..., 1]
    dx = c * dirs[..., :, None, 0] + s * dirs[..., :, None, 1]
    dy = -s * dirs[..., :, None, 0] + c * dirs[..., :, None, 1]
    # A direction parallel to a slab: a tiny component of the same sign keeps the slab
    # arithmetic finite (the ray is then inside the slab for ever or never).
    dx = np.where(np.abs(dx) < 1e-12, np.copysign(1e-12, dx), dx)
    dy = np.where(np.abs(dy) < 1e-12, np.copysign(1e-12, dy), dy)
    hx, hy = half_sizes[:, 0], half_sizes[:, 1]
    tx1, tx2 = (-hx - ox) / dx, (hx - ox) / dx
    ty1, ty2 = (-hy - oy) / dy, (hy - oy) / dy
    t_in = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
    t_out = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
    t = np.where(t_in > _EPS, t_in, t_out)  # origin inside a box: its far side
    t = np.where((t_out >= t_in) & (t > _EPS), t, np.inf)
    return _nearest(t)


def box_segments(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float, float, float]]:
    """The four walls (x0, y0, x1, y1) of the axis-aligned rectangle with corners (x0, y0), (x1, y1)."""
    return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]

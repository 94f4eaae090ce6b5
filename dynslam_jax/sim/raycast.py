"""Vectorised 2D ray casting against segments and circles (numpy)."""

from __future__ import annotations

import numpy as np

__all__ = ["cast_segments", "cast_circles"]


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
    hit = (np.abs(den) > 1e-12) & (t > 1e-9) & (u >= 0.0) & (u <= 1.0)
    return np.where(hit, t, np.inf).min(axis=1)


def cast_circles(origins: np.ndarray, dirs: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each ray to the nearest circle, and which circle.

    Args:
      origins, dirs: (R, 2).
      centres: (C, 2) metres; radii: (C,) metres.

    Returns:
      (R,) distances (+inf: no hit) and (R,) index of the circle hit (-1: none).
    """
    if len(centres) == 0:
        return np.full(len(origins), np.inf), np.full(len(origins), -1)
    w = centres[None, :, :] - origins[:, None, :]  # (R, C, 2)
    b = np.einsum("rck,rk->rc", w, dirs)
    c = np.einsum("rck,rck->rc", w, w) - radii[None, :] ** 2
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    t = np.where(b - root > 1e-9, b - root, b + root)  # origin inside a circle: far side
    t = np.where((disc >= 0) & (t > 1e-9), t, np.inf)
    which = np.argmin(t, axis=1)
    dist = t[np.arange(len(origins)), which]
    return dist, np.where(np.isfinite(dist), which, -1)

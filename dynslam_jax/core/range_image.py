"""Projective association of 3D players with a companion's range image (pure jnp; one window,
vmap for batches).

The 3D analogue of :mod:`.projective`: a reference player is expressed in a companion's
sensor frame, looked up in the companion's ring x azimuth image
(:class:`~dynslam_jax.log.RangeImages`), and compared with the returns in the rows and columns
around it:

* **point-to-plane**: where a return lies on a plane (its image neighbourhood is one surface),
  the distance is measured along that plane's normal, for points up to the plane's reach
  beyond it; so a floor or a wall that the moving sensor samples at other places is still
  where it was, which the distance to the nearest sample is not (a ring's footprint slides
  over a floor by the distance travelled);
* **visibility**: a companion whose return at the player's direction lies clearly in front
  of it (and no surface near it) cannot see it (occlusion), nor one whose rings do not reach
  its elevation; one that
  looks through where the player was (a return behind it, or none) and finds no surface near
  is evidence of motion: the distance is +inf, which saturates at the gate.

The output is the :class:`~dynslam_jax.core.projective.WindowMatches` of the 2D association,
so the features, the energy and the solvers are the same.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .projective import WindowMatches

__all__ = ["cloud_matches", "image_lookup"]


def image_lookup(qc: jnp.ndarray, flat: jnp.ndarray, scan, elevations: jnp.ndarray, *, columns: int,
                 search_cols: int, occlusion_margin_m) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Distances of points to one companion's surfaces, and whether it can see them.

    Args:
      qc: (n, 3) points in the companion's sensor frame, metres.
      flat: (L * H * W, 8) range image cells of L scans (see RangeImages), flattened; the
        companion is scan ``scan`` (int32 scalar) of them.
      columns: W (static).
      elevations: (H,) its ring elevations, radians, ascending.
      search_cols: columns examined on either side of the point's azimuth (static); the rows
        are the nearest ring and the one on either side.
      occlusion_margin_m: a return this much in front of the point hides it.

    Returns:
      dist (n,) metres to the nearest surface among the candidates (+inf: none), and
      visible (n,) bool.
    """
    H, W = elevations.shape[0], columns
    rho = jnp.sqrt(jnp.sum(qc * qc, axis=-1))
    el = jnp.arcsin(jnp.clip(qc[:, 2] / jnp.maximum(rho, 1e-9), -1.0, 1.0))
    az = jnp.arctan2(qc[:, 1], qc[:, 0])
    mid = 0.5 * (elevations[1:] + elevations[:-1])
    row = jnp.searchsorted(mid, el).astype(jnp.int32)
    # the half-gap beyond the outermost rings (the gap to their neighbour; 1 degree for one ring)
    gap_lo = elevations[1] - elevations[0] if H > 1 else jnp.deg2rad(1.0)
    gap_hi = elevations[-1] - elevations[-2] if H > 1 else jnp.deg2rad(1.0)
    in_fov = (el >= elevations[0] - 0.5 * gap_lo) & (el <= elevations[-1] + 0.5 * gap_hi)
    col = jnp.floor((az + jnp.pi) * (W / (2 * jnp.pi)) + 0.5).astype(jnp.int32) % W
    base = scan * (H * W)
    best = jnp.full(rho.shape, jnp.inf, qc.dtype)
    near = jnp.full(rho.shape, jnp.inf, qc.dtype)  # range of the nearest return around the direction
    for di in (-1, 0, 1):
        r = row + di
        r_ok = (r >= 0) & (r < H)
        r = jnp.clip(r, 0, H - 1)
        for dj in range(-search_cols, search_cols + 1):
            c = (col + dj) % W
            cell = flat[base + r * W + c]  # (n, 8)
            p, nrm, reach, kind = cell[:, 0:3], cell[:, 3:6], cell[:, 6], cell[:, 7]
            ok = r_ok & (kind > 0.5)
            diff = qc - p
            de = jnp.sqrt(jnp.sum(diff * diff, axis=-1))
            dpl = jnp.abs(jnp.sum(diff * nrm, axis=-1))
            d = jnp.where(kind > 1.5, jnp.maximum(dpl, de - reach), de)
            best = jnp.minimum(best, jnp.where(ok, d, jnp.inf))
            if di == 0 and abs(dj) <= 1:
                near = jnp.minimum(near, jnp.where(ok, jnp.sqrt(jnp.sum(p * p, axis=-1)), jnp.inf))
    # a return in front hides the point unless the point lies on a surface there: between two
    # rings that graze a floor, the nearer ring's return is the floor itself, in front of it
    occluded = (near < rho - occlusion_margin_m) & (best > occlusion_margin_m)
    return best, in_fov & ~occluded


def cloud_matches(q: jnp.ndarray, q_valid: jnp.ndarray, flat: jnp.ndarray, scans: jnp.ndarray, rel: jnp.ndarray,
                  elevations: jnp.ndarray, *, columns: int, search_cols: int, occlusion_margin_m) -> WindowMatches:
    """The association of one 3D window.

    Args:
      q: (n, 3) reference players in the reference sensor frame; q_valid (n,) bool.
      flat: (L * H * W, 8) the range images of L scans, flattened; scans (t,) int32: which of
        them are the window's companions.
      rel: (t, 4, 4) float32 transforms from the reference frame to each companion's frame.
      elevations: (H,) ring elevations.

    Returns:
      :class:`WindowMatches` (dist (t, n), observed (t, n), turned (t,), points q).
    """
    qc = jnp.einsum("tij,nj->tni", rel[:, :3, :3], q) + rel[:, None, :3, 3]

    def one(qc_a, scan):
        return image_lookup(qc_a, flat, scan, elevations, columns=columns, search_cols=search_cols,
                            occlusion_margin_m=occlusion_margin_m)

    dist, visible = jax.vmap(one)(qc, scans)
    dist = jnp.where(q_valid[None, :], dist, jnp.inf)
    # the rotation angle of each companion relative to the reference
    cos = jnp.clip(0.5 * (rel[:, 0, 0] + rel[:, 1, 1] + rel[:, 2, 2] - 1.0), -1.0, 1.0)
    return WindowMatches(dist, visible & q_valid[None, :], jnp.arccos(cos), q)

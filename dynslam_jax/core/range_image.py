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

from .permanence import MapMatches
from .projective import WindowMatches

__all__ = ["cloud_matches", "cloud_map_matches", "image_lookup", "align_to_image"]


def _candidates(qc: jnp.ndarray, flat: jnp.ndarray, scan, elevations: jnp.ndarray, *, columns: int,
                search_cols: int, bracket: bool = False):
    """The companion returns around each point's direction, reduced as they are read: the
    nearest surface (distance, its foot point, its normal and whether it is a plane), the
    range of the nearest return around the direction (the nearest ring, the column and one
    either side; ``bracket``: and the ring on the other side of the direction's elevation, 0
    where there is none, so that the range is beyond the point only where the rings above and
    below it both pass it), and whether the direction lies within the rings. (See
    :func:`image_lookup` for the arguments.)"""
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
    side = jnp.where(el >= elevations[jnp.clip(row, 0, H - 1)], 1, -1)  # the other ring bracketing el
    best = jnp.full(rho.shape, jnp.inf, qc.dtype)
    foot = jnp.zeros_like(qc)
    normal = jnp.zeros_like(qc)
    plane = jnp.zeros(rho.shape, bool)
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
            is_plane = kind > 1.5
            d = jnp.where(ok, jnp.where(is_plane, jnp.maximum(dpl, de - reach), de), jnp.inf)
            take = d < best
            best = jnp.where(take, d, best)
            foot = jnp.where(take[:, None], p, foot)
            normal = jnp.where(take[:, None], nrm, normal)
            plane = jnp.where(take, is_plane, plane)
            if di == 0 and abs(dj) <= 1:
                near = jnp.minimum(near, jnp.where(ok, jnp.sqrt(jnp.sum(p * p, axis=-1)), jnp.inf))
            elif bracket and abs(dj) <= 1:
                there = jnp.where(r_ok, jnp.where(ok, jnp.sqrt(jnp.sum(p * p, axis=-1)), jnp.inf), 0.0)
                near = jnp.where(side == di, jnp.minimum(near, there), near)
    return best, foot, normal, plane, near, rho, in_fov


def image_lookup(qc: jnp.ndarray, flat: jnp.ndarray, scan, elevations: jnp.ndarray, *, columns: int,
                 search_cols: int, occlusion_margin_m) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Distances of points to one companion's surfaces, and whether it can see them.

    Args:
      qc: (n, 3) points in the companion's sensor frame, metres.
      flat: (L * H * W, 8) range image cells of L scans (see RangeImages), flattened; the
        companion is scan ``scan`` (int32 scalar) of them.
      elevations: (H,) its ring elevations, radians, ascending.
      columns: W (static).
      search_cols: columns examined on either side of the point's azimuth (static); the rows
        are the nearest ring and the one on either side.
      occlusion_margin_m: a return this much in front of the point hides it.

    Returns:
      dist (n,) metres to the nearest surface among the candidates (+inf: none), and
      visible (n,) bool.
    """
    best, _, _, _, near, rho, in_fov = _candidates(qc, flat, scan, elevations, columns=columns,
                                                   search_cols=search_cols)
    # a return in front hides the point unless the point lies on a surface there: between two
    # rings that graze a floor, the nearer ring's return is the floor itself, in front of it
    occluded = (near < rho - occlusion_margin_m) & (best > occlusion_margin_m)
    return best, in_fov & ~occluded


def _rotation(w: jnp.ndarray) -> jnp.ndarray:
    """(3, 3) rotation exp([w]x) (Rodrigues), w (3,) radians."""
    th = jnp.sqrt(jnp.sum(w * w) + 1e-24)
    k = w / th
    K = jnp.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]], w.dtype)
    return jnp.eye(3, dtype=w.dtype) + jnp.sin(th) * K + (1.0 - jnp.cos(th)) * (K @ K)


def align_to_image(q: jnp.ndarray, q_valid: jnp.ndarray, flat: jnp.ndarray, scan, T0: jnp.ndarray,
                   elevations: jnp.ndarray, *, columns: int, search_cols: int, iterations: int, kernel_m,
                   gate_m) -> jnp.ndarray:
    """(4, 4) the transform T0 refined so that T q lies on the planes of scan ``scan``'s image.

    Gauss-Newton steps of robust point-to-plane ICP (a Geman-McClure kernel of scale
    ``kernel_m``, so that movers do not pull the fit), each re-associating the points by
    :func:`_candidates`; only matches to planes within ``gate_m`` count. A step with fewer
    than 12 such matches, or not finite, is not taken.

    Args:
      q: (n, 3) points (the players of one scan, its own frame); q_valid (n,) bool.
      T0: (4, 4) the start (odometry): from q's frame to the image scan's frame.
    """
    def step(T, _):
        qc = q @ T[:3, :3].T + T[None, :3, 3]
        best, foot, normal, plane, _, _, _ = _candidates(qc, flat, scan, elevations, columns=columns,
                                                         search_cols=search_cols)
        use = q_valid & plane & (best < gate_m)
        r = jnp.where(use, jnp.sum(normal * (qc - foot), axis=-1), 0.0)
        k2 = kernel_m * kernel_m
        w = jnp.where(use, (k2 / (k2 + r * r)) ** 2, 0.0)
        J = jnp.concatenate([jnp.cross(qc, normal), normal], axis=-1)  # (n, 6): d r / d (rotation, translation)
        H = (J * w[:, None]).T @ J + 1e-6 * jnp.eye(6, dtype=q.dtype)
        g = (J * w[:, None]).T @ r
        xi = -jnp.linalg.solve(H, g)
        R = _rotation(xi[:3])
        new = jnp.eye(4, dtype=q.dtype).at[:3, :3].set(R @ T[:3, :3]).at[:3, 3].set(R @ T[:3, 3] + xi[3:])
        ok = jnp.all(jnp.isfinite(new)) & (jnp.sum(use) >= 12)
        return jnp.where(ok, new, T), None

    T, _ = jax.lax.scan(step, T0, None, length=iterations)
    return T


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


def cloud_map_matches(q: jnp.ndarray, q_valid: jnp.ndarray, flat: jnp.ndarray, scans: jnp.ndarray, rel: jnp.ndarray,
                      present: jnp.ndarray, elevations: jnp.ndarray, reach_m, *, columns: int, search_cols: int,
                      occlusion_margin_m) -> MapMatches:
    """The long-horizon association of one 3D scan's players with its M companions' range
    images: the :class:`~dynslam_jax.core.permanence.MapMatches` of the 2D map pass, so the
    evidence, the map energy and the solvers are the same.

    For a player p and companion a (p expressed in a's frame, looked up as
    :func:`image_lookup` does): ``dist`` (and ``point_dist``) the distance to a's nearest
    surface around p's direction (point-to-plane on planes); ``beyond`` how far a's nearest
    return around that direction lies past p (0 where a has none there: no return says
    nothing); ``observed`` where p is in a's rings, within ``reach_m`` of it and not behind a
    return with no surface near p. A companion whose rays there end past p with no surface near
    it saw through p's place. There is no grazing test (``facing`` 1): a ray towards a point of a
    surface meets that surface.

    Args:
      q: (n, 3) players in the scan's sensor frame; q_valid (n,) bool.
      flat: (L * H * W, 8) range images of L scans; scans (M,) int32 the companions among them.
      rel: (M, 4, 4) transforms from the scan's frame to each companion's; present (M,) bool.
      elevations: (H,) ring elevations; reach_m: () farthest range a companion judges at.
    """
    qc = jnp.einsum("mij,nj->mni", rel[:, :3, :3], q) + rel[:, None, :3, 3]

    def one(qc_a, scan, here):
        best, _, _, _, near, rho, in_fov = _candidates(qc_a, flat, scan, elevations, columns=columns,
                                                       search_cols=search_cols, bracket=True)
        occluded = (near < rho - occlusion_margin_m) & (best > occlusion_margin_m)
        observed = here & q_valid & in_fov & ~occluded & (rho <= reach_m)
        beyond = jnp.where(jnp.isfinite(near), near - rho, 0.0)
        return best, beyond, observed, rho

    dist, beyond, observed, rho = jax.vmap(one)(qc, scans, present)
    return MapMatches(dist=dist, point_dist=dist, beyond=beyond, observed=observed, rho=rho,
                      turn=jnp.zeros(scans.shape, q.dtype), facing=jnp.ones_like(dist), points=q)

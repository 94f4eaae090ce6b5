"""Map labels of one scan: what other times of the log see where its beams ended, through the
landscape energy (pure jnp; one scan, vmap for batches).

The window energy (:mod:`dynslam_jax.core.energy`) labels what *moves within its window*. A map
built from the beams it calls static still keeps what stood still for the window and was gone
(or not yet there) at other times: furniture moved, people who stood and left, a door that
shut, a car that parked. Those are *not a permanent part of the world*, the map-cleaning meaning
of dynamic. The scan's **long-horizon companions** (keyframes spread over the whole log, in time
order, :func:`dynslam_jax.horizon.long_companions`, on poses that agree across revisits) tell
them apart. For every endpoint p of the scan and companion a:

* **association** as in the window (:func:`~dynslam_jax.core.projective.local_match`): p is
  expressed in the companion's laser frame and compared with its beams around p's bearing;
  the companion *observes* p when p lies in its field of view, within ``reach`` of it and not
  behind one of its returns;
* it **sees through** p when the two beams either side of p's bearing both reach more than
  mu = ``map_through`` map deltas past p and none of the endpoints of those two and of the next
  beam out on either side (for an isolated p, a post or a leg whose return moves between beams
  with the poses' error: of any beam searched) lies within mu of p: the place was free then (a ray test, as an occupancy grid's, but per pair of scans:
  delta = ``map_delta0_m`` + (``map_delta_per_range`` + ``map_delta_per_turn`` * the rotation per
  scan of the two scans) * the companion's range to p, the map poses' error and a skewed sweep);
* a ray that meets p's surface (its neighbours in the scan) at less than ``map_min_incidence_rad``
  passes beside p within the poses' error: it does not see through p, whatever it reaches;
* it **hits** p when it does not see through it and its surface near the bearing lies within mu.

A permanent surface is hit whenever it is seen; a grazing beam, a mixed pixel or a thin leg
between two beams sees through it now and then, scattered among the hits. What was there for a
while is hit in one stretch of time and seen through outside it. So the **long-horizon evidence**
of p is the number of companions that see through it *outside the stretch of time that best
explains its hits*: with w_a = kappa * hit_a - through_a over the companions in time order
(kappa = ``map_hit_weight``), e = sum_a (through_a - kappa hit_a) + max over stretches [a, b) of
sum_{a..b-1} w (a maximum subarray, empty allowed): 0 for a surface hit throughout, the count of
the throughs before and after a stay.

The map energy is the same energy, E(x) = sum_{i<j} J_ij [x_i != x_j] + sum_i h_i x_i, over the
scan's beams (x = 1: not permanent), with

* the **long-horizon field** clip(``map_threshold`` - e_i, +-``map_field_cap``);
* the **motion field** -``map_motion_weight`` * m_i, m_i the window's label (1: moving within its
  window, so not permanent either);
* the **spatial coherence** of the window energy (the same neighbours: beams at most
  ``smooth_span`` apart on one surface), weighted ``map_smooth_weight``: a standing person's
  beams change label together, and one beam seen through by error needs its neighbours' support;

solved by the same solvers (:func:`dynslam_jax.solvers.solve_couplings`) from the threshold
start (h_i < 0). The weights are in companions of long-horizon evidence (there is no pairwise
term whose coupling scale they would be measured in).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..config import NumericParams
from .energy import EnergyTerms, band_matrix, radius_neighbours, scan_neighbour_bands
from ._materialise import materialise
from .projective import local_match, own_endpoints, to_companion

__all__ = ["MapMatches", "map_matches", "surface_tangents", "sightings", "long_evidence", "map_energy_terms", "MAP_FIELD_SCALE",
           "FAR_M"]

#: The unit of the map energy's weights: one companion of long-horizon evidence.
MAP_FIELD_SCALE = 1.0
#: Distances beyond this (metres) are as far as it gets (no return, nothing near): keeps them finite.
FAR_M = 1e3
#: The patch of surface an endpoint's tangent is fitted to: returns within this radius (metres,
#: growing per metre of range) among the beams this many either side.
TANGENT_RADIUS_M, TANGENT_PER_RANGE, TANGENT_SPAN = 0.15, 0.03, 24
#: ... sampled at these offsets (beams), denser near the endpoint: a patch's direction, at a fifth of the passes
TANGENT_OFFSETS = tuple(s * k for k in (1, 2, 3, 4, 6, 8, 11, 15, 20, 24) for s in (-1, 1))


class MapMatches(NamedTuple):
    """The parameter-free part of one scan's long-horizon association (the tuner caches it).
    Companions are in time order."""

    dist: jnp.ndarray  # (M, n) metres from each endpoint to each companion's surface near its bearing (+inf: none)
    point_dist: jnp.ndarray  # (M, n) metres to the nearest endpoint of the companion's two beams either side of the
    #   bearing and the next one out on each side (+inf: none); for an isolated endpoint (no surface around it in
    #   its own scan: a post, a leg) ``dist``, what lies nearest over all the beams searched
    beyond: jnp.ndarray  # (M, n) metres the companion's two beams either side of the bearing reach past it
    observed: jnp.ndarray  # (M, n) bool: the companion sees the endpoint's place (field of view, reach, occlusion)
    rho: jnp.ndarray  # (M, n) metres from each companion's laser to the endpoint
    turn: jnp.ndarray  # (M,) radians per scan the scan and the companion turn, summed (their sweeps' skew)
    facing: jnp.ndarray  # (M, n) |cos| of the angle between the companion's ray to the endpoint and the normal of
    #   the endpoint's surface (its neighbours in the scan); 1 where it has none (a post, a leg: seen head-on)
    points: jnp.ndarray  # (n, 2) the endpoints in the scan's own frame, metres


def map_matches(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, present, angles, reach_m, num: NumericParams,
                turn_ref=0.0, turn_nbr=None, *, search_beams: int) -> MapMatches:
    """Association of one scan's endpoints with its M long-horizon companions.

    Args:
      ranges_ref, valid_ref: (n,) the scan.
      ranges_nbr, valid_nbr: (M, n) its companions, in time order (any content where ``present``
        is False).
      rel_pose: (M, 3) companion laser poses in the scan's frame (map poses).
      present: (M,) bool, the companion exists (a scan may have fewer than M).
      angles: (n,) beam angles, radians; reach_m: () farthest range a companion judges at.
      turn_ref, turn_nbr: () and (M,) radians per scan the scan and each companion turn.
    """
    q = own_endpoints(ranges_ref, angles)
    q = jnp.where(valid_ref[:, None], q, 0.0)
    opts = dict(search_beams=search_beams, edge_max_m=num.edge_max_m, occlusion_margin_m=num.occlusion_margin_m,
                edge_per_range=num.edge_per_range)
    tangent = surface_tangents(q, valid_ref)
    isolated = ~jnp.any(tangent != 0.0, axis=1)  # no surface around it in its own scan: a post, a leg

    def one(r, v, pose, here):
        qc = to_companion(q, pose)
        mt = local_match(qc, valid_ref, jnp.where(v, r, 0.0), v, angles, **opts)
        # a thin object's return moves between beams with the poses' error: an isolated endpoint is
        # apart from a companion only when nothing of it lies near, over all the beams searched
        point_dist = jnp.where(isolated, mt.dist, mt.point_dist)
        rho = jnp.sqrt(qc[:, 0] ** 2 + qc[:, 1] ** 2)
        ray = (q - pose[None, :2]) / jnp.maximum(rho, 1e-6)[:, None]  # companion -> endpoint, the scan's frame
        facing = jnp.abs(ray[:, 0] * tangent[:, 1] - ray[:, 1] * tangent[:, 0])  # |cos(ray, normal)|
        facing = jnp.where(isolated, 1.0, facing)
        return mt.dist, point_dist, mt.beyond, mt.visible & here & (rho <= reach_m), rho, facing

    dist, point_dist, beyond, observed, rho, facing = jax.vmap(one)(ranges_nbr, valid_nbr, rel_pose, present)
    turn = turn_ref + (jnp.zeros(present.shape, q.dtype) if turn_nbr is None else turn_nbr)
    return MapMatches(dist, point_dist, beyond, observed, rho, turn.astype(q.dtype), facing, q)


def surface_tangents(q, valid, *, radius_m: float = None, per_range: float = None, span: int = None):
    """(n, 2) unit tangent of each endpoint's surface in an ordered scan: the principal direction
    of the returns among the ``span`` beams either side (at :data:`TANGENT_OFFSETS`) that lie within ``radius_m`` +
    ``per_range`` * range of it (a patch of surface tens of centimetres across, so that range
    noise between beams a few millimetres apart does not turn it); zeros where no other return
    is (an isolated one: a post, a leg)."""
    radius_m = TANGENT_RADIUS_M if radius_m is None else radius_m
    per_range = TANGENT_PER_RANGE if per_range is None else per_range
    span = TANGENT_SPAN if span is None else span
    n = q.shape[0]
    rng = jnp.sqrt(jnp.sum(q * q, axis=-1))
    lim2 = (radius_m + per_range * rng) ** 2
    qx, qy = q[:, 0], q[:, 1]
    sw = jnp.zeros((n,), q.dtype)
    sx = sy = sxx = sxy = syy = sw

    def shifted(a, k, fill):  # a[i + k], ``fill`` past the ends (slices: no gather)
        pad = jnp.full((abs(k),), fill, a.dtype)
        return jnp.concatenate([a[k:], pad]) if k > 0 else jnp.concatenate([pad, a[:k]])

    for k in TANGENT_OFFSETS:
        if abs(k) > span or abs(k) >= n:
            continue
        dx, dy = shifted(qx, k, 0.0) - qx, shifted(qy, k, 0.0) - qy
        w = (valid & shifted(valid, k, False) & (dx * dx + dy * dy <= lim2)).astype(q.dtype)
        sw, sx, sy = sw + w, sx + w * dx, sy + w * dy
        sxx, sxy, syy = sxx + w * dx * dx, sxy + w * dx * dy, syy + w * dy * dy
    # the scatter about the patch's mean (the endpoint itself at offset 0 included)
    m = sw + 1.0
    cx, cy = sx / m, sy / m
    cxx, cxy, cyy = sxx / m - cx * cx, sxy / m - cx * cy, syy / m - cy * cy
    ang = 0.5 * jnp.arctan2(2.0 * cxy, cxx - cyy)
    t = jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1)
    # computed once: XLA would otherwise fuse it into, and repeat it for, every companion
    return materialise(jnp.where((valid & (sw >= 2))[:, None], t, 0.0))


def sightings(m: MapMatches, num: NumericParams, *, softness: float | None = None):
    """(through, hit), (M, n) each: the companions that see through each endpoint and that hit
    it (module docstring), as 0/1, or with ``softness`` (map deltas) as sigmoids of that width
    in place of the steps at ``map_through`` (the differentiable classifier of ``tune``)."""
    delta = num.map_delta0_m + (num.map_delta_per_range + num.map_delta_per_turn * m.turn[:, None]) * m.rho
    far = jnp.asarray(FAR_M, delta.dtype)
    past = jnp.clip(jnp.where(m.observed, m.beyond, 0.0), -far, far) / delta
    apart = jnp.minimum(jnp.where(m.observed, m.point_dist, 0.0), far) / delta
    near = jnp.minimum(jnp.where(m.observed, m.dist, far), far) / delta
    obs = m.observed.astype(delta.dtype)
    # a ray nearly along the endpoint's surface passes beside it within the poses' error: it
    # tells nothing of whether the surface is there
    face = m.facing - jnp.sin(num.map_min_incidence_rad)
    if softness is None:
        through = obs * ((past > num.map_through) & (apart > num.map_through) & (face > 0)).astype(delta.dtype)
        hit = obs * (1.0 - through) * (near <= num.map_through).astype(delta.dtype)
    else:
        def step(z):
            return jax.nn.sigmoid(z / softness)

        through = obs * step(past - num.map_through) * step(apart - num.map_through) * jax.nn.sigmoid(face / 0.02)
        hit = obs * (1.0 - through) * step(num.map_through - near)
    return through, hit


def long_evidence(m: MapMatches, num: NumericParams, *, softness: float | None = None) -> jnp.ndarray:
    """(n,) each endpoint's long-horizon evidence e (module docstring): the companions that see
    through it outside the stretch of time that best explains its hits."""
    through, hit = sightings(m, num, softness=softness)
    w = num.map_hit_weight * hit - through
    run = jnp.zeros(w.shape[1:], w.dtype)
    best = run
    for a in range(w.shape[0]):  # Kadane's maximum subarray over the (few, static) companions
        run = jnp.maximum(run + w[a], 0.0)
        best = jnp.maximum(best, run)
    return -jnp.sum(w, axis=0) + best


def map_energy_terms(points, valid, evidence, motion, num: NumericParams, *, span: int, ordered: bool = True
                     ) -> EnergyTerms:
    """J and h of one scan's map energy (module docstring).

    Args:
      points: (n, 2) endpoints in the scan's frame (or (n, 3) players of a cloud); valid: (n,)
        bool players (the returns).
      evidence: (n,) :func:`long_evidence`.
      motion: (n,) the window's labels as 0/1 (or P(dynamic) in [0, 1]) of the players.
      span: static, beams apart that can be neighbours (``smooth_span``).
      ordered: the beams of one ordered 2D scan (neighbours along it); else unordered points
        (3D: neighbours within ``smooth_radius_m``, as the window energy's).
    """
    h = (jnp.clip(num.map_threshold - evidence, -num.map_field_cap, num.map_field_cap)
         - num.map_motion_weight * motion)
    h = jnp.where(valid, h, 0.0) * MAP_FIELD_SCALE
    if ordered:
        A = band_matrix(scan_neighbour_bands(points, valid, num.smooth_radius_m, num.smooth_per_range, span))
    else:
        A = radius_neighbours(points, valid, num.smooth_radius_m, num.smooth_per_range)
    J = (num.map_smooth_weight * MAP_FIELD_SCALE) * A
    return EnergyTerms(J=J, h=h.astype(J.dtype), scale=jnp.asarray(MAP_FIELD_SCALE, J.dtype))

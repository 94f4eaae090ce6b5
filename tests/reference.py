"""Straightforward numpy implementations of the paper's formulas and of the README's
description of the default path, for the tests to compare with.

Written independently of the package's JAX code: float64, one point at a time, brute force:
endpoints in the odometry frame, a nearest neighbour and the formulas of Section 3.2 as
printed (``window_reference``); the projective association, visibility and features of the
README's "How a log is classified", steps 3-4 (``projective_reference``).
"""

from __future__ import annotations

import itertools

import numpy as np


def endpoints_world(log):
    x, y, th = log.laser_poses[:, 0:1], log.laser_poses[:, 1:2], log.laser_poses[:, 2:3]
    ang = th + log.beam_angles_rad[None, :]
    r = log.ranges_m.astype(np.float64)
    return np.stack([x + r * np.cos(ang), y + r * np.sin(ang)], axis=-1)


def window_reference(log, k, companions, *, gate, delta0, delta_per_m, sigma_min):
    """(player, d, sizes, P) of scan k's window, as the paper defines them."""
    pts = endpoints_world(log)
    travelled = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(log.laser_poses[:, :2], axis=0), axis=1))])
    n, t = log.n_beams, len(companions)
    dist = np.full((t, n), np.inf)
    for a, j in enumerate(companions):
        cand = pts[j][log.valid[j]]
        for i in range(n):
            if log.valid[k, i] and len(cand):
                dist[a, i] = np.sqrt(((cand - pts[k, i]) ** 2).sum(axis=1)).min()
    player = log.valid[k] & np.all(dist <= gate, axis=0)
    delta = delta0 + delta_per_m * np.abs(travelled[companions] - travelled[k])
    d = np.where(player[None, :], dist / delta[:, None], 0.0)
    sigma = d.std(axis=0)
    sizes = np.where(player, 1.0 / np.maximum(sigma, sigma_min), 0.0)
    P = np.zeros((n, n))
    for i in np.flatnonzero(player):
        for j in np.flatnonzero(player):
            P[i, j] = 1.0 - np.mean(np.abs(d[:, i] - d[:, j]))
    return player, d, sizes, P


# ------------------------------------------------------------------------------ energy and minimisers
# The one numpy reference of the energy, its minimum and the report's optimiser, for every test.


def paper_energy(P, s, mask, x):
    """The paper's Eq. 12 with two groups, straight from its definition:
    sum_{i != j} (s_j p_ij / s_i) [x_i != x_j] over players."""
    e = 0.0
    for i in range(len(s)):
        for j in range(len(s)):
            if i != j and mask[i] and mask[j] and x[i] != x[j]:
                e += s[j] * P[i, j] / s[i]
    return e


def paper_couplings(P, s, mask):
    """(n, n) float64 J with sum_{i<j} J_ij [x_i != x_j] = paper_energy (loops, as defined)."""
    n = len(s)
    J = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if i != j and mask[i] and mask[j]:
                J[i, j] = s[j] * P[i, j] / s[i] + s[i] * P[j, i] / s[j]
    return J


def energy_np(J, x, h=None):
    """E(x) = sum_{i<j} J_ij [x_i != x_j] + sum_i h_i x_i, float64 (J zero for non-players)."""
    x = np.asarray(x)
    J = np.asarray(J, np.float64)
    e = 0.0
    for i in range(len(x)):
        for j in range(i + 1, len(x)):
            if x[i] != x[j]:
                e += J[i, j]
    if h is not None:
        e += float(np.sum(np.where(x == 1, np.asarray(h, np.float64), 0.0)))
    return e


def brute_force(J, mask, h=None, nonempty=False):
    """The lowest E over every labelling of the players (non-players 0), float64."""
    players = np.flatnonzero(mask)
    best = np.inf
    for bits in itertools.product((0, 1), repeat=len(players)):
        if nonempty and len(players) >= 2 and len(set(bits)) < 2:
            continue
        x = np.zeros(len(mask), np.int8)
        x[players] = bits
        best = min(best, energy_np(J, x, h))
    return 0.0 if best == np.inf else best


def icm_reference(J, mask, x0, h=None, *, max_sweeps=10, rtol=1e-6):
    """The report's optimiser as a plain loop: index-order sweeps of single flips that lower E
    by more than rtol of the player's coupling (and field) mass. Returns labels (not oriented)."""
    J = np.asarray(J, np.float32)
    h = np.zeros(len(x0), np.float32) if h is None else np.where(mask, h, 0.0).astype(np.float32)
    x = np.where(mask, x0, 0).astype(np.int8)
    sigma = np.where(mask, 2.0 * x - 1.0, -1.0).astype(np.float32)
    tol = rtol * (np.abs(J).sum(1) + np.abs(h))
    for _ in range(max_sweeps):
        flipped = False
        for i in range(len(x)):
            if mask[i] and sigma[i] * (J[i] @ sigma - h[i]) < -tol[i]:
                sigma[i] = -sigma[i]
                flipped = True
        if not flipped:
            break
    return (sigma > 0).astype(np.int8)


def orient(x, mask, score):
    """The orientation rule without a field: the group of larger mean ``score`` is static (0)."""
    x = np.where(mask, x, 0)
    m1 = score[mask & (x == 1)].mean() if np.any(mask & (x == 1)) else -np.inf
    m0 = score[mask & (x == 0)].mean() if np.any(mask & (x == 0)) else -np.inf
    return np.where(mask & (m1 > m0), 1 - x, x)


def projective_reference(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, travelled_m, angles, *,
                         search_beams, gate, delta0, delta_per_m, delta_per_range, edge_max, edge_per_range,
                         occlusion_margin, sigma_min, min_observed):
    """Features of one window by the default (projective) association, as the README states it
    ("How a log is classified", steps 3 and 4), one point and one companion at a time.

    Args: ranges_ref, valid_ref (n,); ranges_nbr, valid_nbr (t, m); rel_pose (t, 3) each
    companion's laser pose (x, y, theta) in the reference laser frame; travelled_m (t,);
    angles (m,) the beam angles, evenly spaced and ascending.

    Returns a dict: player (n,), observed (t, n) (players only), dist (t, n) metres to the
    companion's surface (inf: none), d (t, n) where observed (NaN elsewhere), mean_d, sizes
    (n,), propensity (n, n), and bearing (t, n), each point's bearing in the companion's
    beams (fractional index; NaN for beams without a return).
    """
    ranges_ref = np.asarray(ranges_ref, np.float64)
    ranges_nbr = np.asarray(ranges_nbr, np.float64)
    angles = np.asarray(angles, np.float64)
    t, m = ranges_nbr.shape
    n = len(ranges_ref)
    step = (angles[-1] - angles[0]) / (m - 1)
    q = np.stack([ranges_ref * np.cos(angles), ranges_ref * np.sin(angles)], axis=1)
    dist = np.full((t, n), np.inf)
    seen = np.zeros((t, n), bool)
    bearing_beams = np.full((t, n), np.nan)
    for a in range(t):
        x, y, th = (float(v) for v in rel_pose[a])
        r, ok = ranges_nbr[a], valid_nbr[a]
        ends = np.stack([r * np.cos(angles), r * np.sin(angles)], axis=1)  # companion frame
        for i in range(n):
            if not valid_ref[i]:
                continue
            # the reference endpoint in the companion's laser frame
            dx, dy = q[i, 0] - x, q[i, 1] - y
            p = np.array([np.cos(th) * dx + np.sin(th) * dy, -np.sin(th) * dx + np.cos(th) * dy])
            rho, bearing = float(np.hypot(*p)), float(np.arctan2(p[1], p[0]))
            pos = (bearing - angles[0]) / step  # the bearing in (fractional) beams
            bearing_beams[a, i] = pos
            if pos < -0.5 or pos > m - 0.5:
                continue  # outside the companion's field of view: not observed
            nearest = min(max(int(np.floor(pos + 0.5)), 0), m - 1)  # the beam nearest in angle
            if ok[nearest] and r[nearest] < rho - occlusion_margin:
                continue  # a return clearly in front of the point hides it: not observed
            seen[a, i] = True
            # the companion beams around the bearing, search_beams either side, counted as
            # core/projective.py counts them: from the beam b at or left of the bearing,
            # search_beams + 1 further on each side (b - K - 1 ... b + K + 1)
            b = int(np.floor(pos))
            span = [j for j in range(b - search_beams - 1, b + search_beams + 2) if 0 <= j < m]
            best = np.inf
            for j in span:
                if ok[j]:
                    best = min(best, float(np.linalg.norm(p - ends[j])))
                if j + 1 in span and ok[j] and ok[j + 1]:  # the polyline edge j -> j + 1
                    e = ends[j + 1] - ends[j]
                    longest = edge_max + edge_per_range * 0.5 * (r[j] + r[j + 1])
                    if 0 < e @ e <= longest * longest:
                        u = min(max(float((p - ends[j]) @ e / (e @ e)), 0.0), 1.0)
                        best = min(best, float(np.linalg.norm(p - ends[j] - u * e)))
            dist[a, i] = best
    count = seen.sum(axis=0)
    player = np.asarray(valid_ref, bool) & (count >= min_observed)
    observed = seen & player[None, :]
    delta = delta0 + delta_per_m * np.asarray(travelled_m, np.float64)[:, None] + delta_per_range * ranges_ref[None, :]
    d = np.where(observed, np.minimum(dist, gate) / delta, np.nan)  # saturated at the gate
    mean_d = np.zeros(n)
    sizes = np.zeros(n)
    for i in np.flatnonzero(player):
        di = d[observed[:, i], i]
        mean_d[i] = di.mean()
        sizes[i] = 1.0 / max(di.std(), sigma_min)
    P = np.zeros((n, n))
    for i in np.flatnonzero(player):
        for j in np.flatnonzero(player):
            both = observed[:, i] & observed[:, j]
            if both.any():
                P[i, j] = 1.0 - np.mean(np.abs(d[both, i] - d[both, j]))
    return {"player": player, "observed": observed, "dist": dist, "d": d, "mean_d": mean_d, "sizes": sizes,
            "propensity": P, "bearing": bearing_beams}

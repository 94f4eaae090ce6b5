"""A straightforward numpy implementation of the paper's formulas, for the tests to compare with.

Written independently of the package's JAX code: endpoints in the odometry frame (float64), a
brute-force nearest neighbour, and the formulas of Section 3.2 as printed.
"""

from __future__ import annotations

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


def icm_reference(P, s, mask, x, *, max_sweeps, rtol=1e-6):
    """The report's optimiser: sequential single flips in index order, from labels x."""
    n = len(s)
    W = np.zeros((n, n))
    for i in np.flatnonzero(mask):
        for j in np.flatnonzero(mask):
            if i != j:
                W[i, j] = s[j] * P[i, j] / s[i]
    J = W + W.T
    x = x.copy()
    for _ in range(max_sweeps):
        flipped = False
        for i in np.flatnonzero(mask):
            sigma = 2.0 * x - 1.0
            gain = sigma[i] * (J[i] @ sigma)
            if gain < -rtol * np.abs(J[i]).sum():
                x[i] = 1 - x[i]
                flipped = True
        if not flipped:
            break
    # the static group is the one with the larger mean size
    g0, g1 = mask & (x == 0), mask & (x == 1)
    m0 = s[g0].mean() if g0.any() else -np.inf
    m1 = s[g1].mean() if g1.any() else -np.inf
    if m1 > m0:
        x = np.where(mask, 1 - x, x)
    return np.where(mask, x, 0)

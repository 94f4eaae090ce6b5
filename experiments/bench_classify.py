"""Time ``classify`` on robotdata1.log end to end (features + solve, after ``read_log``).

Prints cold (with compilation) and warm times, scans per second and peak memory of the
paper-faithful configuration (``Params.paper()``) beside a plain numpy version of the same
pipeline (written here: what a user gets by hand), measured in the same run, and then the same
figures for the defaults (scan-aware association, seeded solver). Usage:

    python experiments/bench_classify.py [--log ../shared/data/robotdata1.log] [--repeats 5]
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def numpy_classify(log, params):
    """The same pipeline in plain numpy, vectorised within each window, one window at a time."""
    from dynslam_jax.core.windows import path_length, relative_poses, window_indices

    ref, nbr = window_indices(log.n_scans, params.window)
    rel = relative_poses(log.laser_poses, ref, nbr)
    cum = path_length(log.laser_poses)
    ang = log.beam_angles_rad
    unit = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    labels = np.full(log.ranges_m.shape, -1, np.int8)
    for k in range(log.n_scans):
        q = log.ranges_m[k, :, None] * unit  # (n, 2)
        th = rel[k, :, 2:3]
        pl = log.ranges_m[nbr[k], :, None] * unit  # (t, n, 2) in each companion's frame
        c, s = np.cos(th), np.sin(th)
        p = np.stack([c * pl[..., 0] - s * pl[..., 1], s * pl[..., 0] + c * pl[..., 1]], -1) + rel[k, :, None, :2]
        d2 = ((q[None, :, None, :] - p[:, None, :, :]) ** 2).sum(-1)
        d2 = np.where(log.valid[nbr[k]][:, None, :], d2, np.inf)
        dist = np.sqrt(d2.min(-1))  # (t, n)
        player = log.valid[k] & (dist <= params.gate_radius_m).all(0)
        delta = params.delta0_m + params.delta_per_m * np.abs(cum[nbr[k]] - cum[k])
        d = np.where(player, dist / delta[:, None], 0.0)
        sizes = np.where(player, 1.0 / np.maximum(d.std(0), params.sigma_min), 0.0)
        P = 1.0 - np.abs(d[:, :, None] - d[:, None, :]).mean(0)
        pair = player[:, None] & player[None, :]
        np.fill_diagonal(pair, False)
        safe = np.where(player, sizes, 1.0)
        W = np.where(pair, P * safe[None, :] / safe[:, None], 0.0)
        J = W + W.T
        tol = 1e-6 * np.abs(J).sum(1)
        sigma = np.where(d.mean(0) > params.init_threshold, 1.0, -1.0)
        h = J @ sigma
        for _ in range(params.max_sweeps):
            flips = 0
            for i in np.flatnonzero(player):
                if sigma[i] * h[i] < -tol[i]:
                    sigma[i] = -sigma[i]
                    h += 2.0 * sigma[i] * J[i]
                    flips += 1
            if flips == 0:
                break
        x = sigma > 0
        m1 = sizes[player & x].mean() if (player & x).any() else -np.inf
        m0 = sizes[player & ~x].mean() if (player & ~x).any() else -np.inf
        if m1 > m0:
            x = ~x
        lab = np.where(player, x, params.unmatched == "dynamic")
        labels[k] = np.where(log.valid[k], lab, -1)
    return labels


def timed(fn, repeats: int):
    """(result, cold seconds, warm seconds of each repeat) of ``fn()``: the first call compiles."""
    t0 = time.perf_counter()
    fn()
    cold = time.perf_counter() - t0
    warm = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        warm.append(time.perf_counter() - t0)
    return out, cold, warm


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", type=Path, default=None,
                    help="the log (default: robotdata1.log in $DYNSLAM_DATA, else in a shared/data folder above)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip-numpy", action="store_true")
    args = ap.parse_args()
    if args.log is None:
        from dynslam_jax.landscape import find_data

        args.log = find_data("robotdata1.log", ROOT)

    import jax

    from dynslam_jax import Params, classify_log, read_log

    log = read_log(args.log)
    params = Params.paper()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    res, t_cold, warm = timed(lambda: classify_log(log, params), args.repeats)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t_warm = float(np.median(warm))
    print(f"log: {args.log.name}, {log.n_scans} scans x {log.n_beams} beams; paper-faithful: window {params.window}, "
          f"solver {params.solver}, JAX {jax.__version__} on {jax.devices()[0].platform} ({jax.device_count()} device)")
    print(f"jax cold (with compilation): {t_cold:.2f} s")
    print(f"jax warm (median of {args.repeats}): {t_warm:.3f} s = {log.n_scans / t_warm:,.0f} scans/s "
          f"(min {min(warm):.3f} s, max {max(warm):.3f} s)")
    print(f"compilation (cold - warm): {t_cold - t_warm:.2f} s")
    print(f"peak RSS: {rss1:.0f} MiB (after reading the log and importing: {rss0:.0f} MiB)")
    dyn = (res.labels == 1).sum() / (res.labels >= 0).sum()
    print(f"dynamic share of returns: {dyn:.4f}")
    if not args.skip_numpy:
        t0 = time.perf_counter()
        ref = numpy_classify(log, params)
        t_np = time.perf_counter() - t0
        agree = (ref == res.labels).mean()
        print(f"numpy (one window at a time): {t_np:.2f} s = {log.n_scans / t_np:,.0f} scans/s")
        print(f"speed-up jax warm vs numpy: {t_np / t_warm:.0f}x; labels agree on {agree:.5f} of beams")
    defaults = Params()
    dres, d_cold, d_warm = timed(lambda: classify_log(log, defaults), args.repeats)
    dw = float(np.median(d_warm))
    ddyn = (dres.labels == 1).sum() / (dres.labels >= 0).sum()
    print(f"defaults (association {defaults.association}, solver {defaults.solver}): cold {d_cold:.2f} s, "
          f"warm {dw:.3f} s = {log.n_scans / dw:,.0f} scans/s; dynamic share {ddyn:.4f}; "
          f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()

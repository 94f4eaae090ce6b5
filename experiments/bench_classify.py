"""Time ``classify`` on robotdata1.log end to end and stage by stage (issue 15).

For each configuration -- the defaults (``Params()``), the issue's TARGET (scan-to-scan poses,
normalised pairs, field 3, coherence 1; while the defaults differ from it) and the
paper-faithful one (``Params.paper()``) -- it prints the cold time (the first call in this
process, with its compilation), the warm end-to-end time of ``classify_log`` (best and
median of ``--repeats``), scans per second, and a per-stage profile: each stage of the
pipeline run as its own jitted function on the same inputs (every chunk of the log), timed
with ``block_until_ready``, best of ``--repeats``:

  pose refinement   prepare_log (scan-to-scan alignment of consecutive scans; 0 for odometry)
  window gathering  gather_windows on the host (numpy), every chunk
  to device         the gathered batches put on the device
  association       projective search (or the nearest endpoint), vmapped over the windows
  features          displacements, sizes, propensities (match_features / dist_features)
  energy terms      couplings, coupling scale, field, coherence; the start labels
  solver            the configured solver on those terms
  to host           the labels and per-window figures copied back

The stages compiled apart are not the fused program ``classify_windows`` (XLA fuses across
them), so their sum is printed beside the fused program's time. The defaults include the map
labels (the map pass after the windows); the configuration ``nomap`` is the defaults without
them (``map_labels=False``), and a second profile splits the map pass: map poses (the keyframe
pose graph), long-horizon companions, gathering, the compiled map program
(``pipeline.classify_map_windows``). Then a plain numpy version of
the paper-faithful pipeline (written here: what a user gets by hand), measured in the same
run. CPU seconds (process time) are printed beside wall seconds: on a shared machine they are
the steadier figure. Usage:

    python experiments/bench_classify.py [--log ../shared/data/robotdata1.log] [--repeats 5]
        [--configs defaults,target,paper] [--skip-numpy]
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

TARGET = dict(pose_refinement="scan_to_scan", pair_normalise=True, field_weight=3.0, smooth_weight=1.0)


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
    """(result, cold seconds, warm wall seconds of each repeat, warm CPU seconds of each) of
    ``fn()``: the first call compiles."""
    t0 = time.perf_counter()
    out = fn()
    cold = time.perf_counter() - t0
    warm, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        warm.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return out, cold, warm, cpu


def best_of(fn, repeats: int) -> tuple[float, float]:
    """(best wall, best CPU) seconds of ``fn()`` after one call that compiles."""
    fn()
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def stage_profile(log0, params, repeats: int) -> list[tuple[str, float, float]]:
    """(stage, best wall s, best CPU s) of each stage of ``classify_log(log0, params)``, run
    apart on the same inputs (module docstring), then the fused program and the sum."""
    import jax
    import jax.numpy as jnp

    from dynslam_jax import pipeline as pl
    from dynslam_jax import classifier as cl
    from dynslam_jax.core.energy import energy_terms
    from dynslam_jax.core.features import associate, dist_features, endpoints
    from dynslam_jax.core.projective import match_features, projective_matches
    from dynslam_jax.core.windows import gather_windows
    from dynslam_jax.poses import prepare_log
    from dynslam_jax.solvers import solve_couplings

    rows = [("pose refinement", *best_of(lambda: prepare_log(log0, params), repeats))]
    log = prepare_log(log0, params)
    ref, nbr, _, _, chunk = pl._plan(log.n_scans, log.n_beams, params, log.source)
    starts = range(0, len(ref), chunk)

    def gather():
        return [gather_windows(log, ref[s:s + chunk], nbr[s:s + chunk], pad_to=chunk) for s in starts]

    rows.append(("window gathering", *best_of(gather, repeats)))
    host = gather()
    rows.append(("to device", *best_of(lambda: jax.block_until_ready([jax.device_put(tuple(b)) for b in host]),
                                       repeats)))
    batches = [jax.device_put(tuple(b)) for b in host]
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    num, static = params.numeric(), pl.static_options(params)
    keys = jax.random.split(jax.random.PRNGKey(0), chunk)
    solve_opts = {k: v for k, v in static.items() if k not in pl.ASSOC_OPTIONS}

    if params.association == "projective":
        assoc = jax.jit(jax.vmap(lambda b: projective_matches(
            b[0], b[1], b[2], b[3], b[4], angles, num, search_beams=params.search_beams,
            align_iterations=params.align_iterations)))
        feats_of = jax.jit(jax.vmap(lambda m, b: match_features(m, b[1], b[5], num)))
    else:
        def nearest(b):
            q = endpoints(b[0], angles, jnp.zeros((3,), b[0].dtype))
            return associate(q, endpoints(b[2], angles, b[4]), b[3]), q

        assoc = jax.jit(jax.vmap(nearest))
        feats_of = jax.jit(jax.vmap(lambda m, b: dist_features(m[0], m[1], b[1], b[5], num)))

    def terms_of(f):
        own = cl.player_evidence(f, params.evidence)
        t = energy_terms(f, num, ordered=True, span=params.smooth_span, evidence=own,
                         pair_normalise=params.pair_normalise)
        x0 = cl.initial_labels(f, params.init, num.init_threshold, own)
        return t, x0, own

    terms_j = jax.jit(jax.vmap(terms_of))

    def solve_one(f, t, x0, own, key):
        staticness = f.sizes if params.static_group == "size" else -own
        return solve_couplings(t.J, f.player, x0, f.sizes, key, method=params.solver,
                               max_iter=solve_opts["max_iter"], nonempty=params.nonempty, d=f.d,
                               staticness=staticness, h=t.h)

    solve_j = jax.jit(jax.vmap(solve_one))
    ready = jax.block_until_ready
    rows.append(("association", *best_of(lambda: [ready(assoc(b)) for b in batches], repeats)))
    matches = [assoc(b) for b in batches]
    rows.append(("features", *best_of(lambda: [ready(feats_of(m, b)) for m, b in zip(matches, batches)], repeats)))
    feats = [feats_of(m, b) for m, b in zip(matches, batches)]
    rows.append(("energy terms", *best_of(lambda: [ready(terms_j(f)) for f in feats], repeats)))
    terms = [terms_j(f) for f in feats]
    rows.append(("solver", *best_of(lambda: [ready(solve_j(f, *t, keys)) for f, t in zip(feats, terms)], repeats)))
    outs = [pl.classify_windows(pl.WindowBatch(*b), angles, num, keys, **static) for b in batches]
    rows.append(("to host", *best_of(lambda: [tuple(np.asarray(a) for a in o) for o in outs], repeats)))
    total = (sum(r[1] for r in rows), sum(r[2] for r in rows))
    fused = best_of(lambda: [ready(pl.classify_windows(pl.WindowBatch(*b), angles, num, keys, **static))
                             for b in batches], repeats)
    return rows + [("sum of the stages", *total), ("fused program (classify_windows, all chunks)", *fused)]


def map_profile(log0, params, repeats: int) -> list[tuple[str, float, float]]:
    """(stage, best wall s, best CPU s) of the map pass of ``classify_log(log0, params)``."""
    import jax
    import jax.numpy as jnp

    from dynslam_jax import pipeline as pl
    from dynslam_jax.core.windows import gather_map_windows, turn_per_scan
    from dynslam_jax.horizon import long_companions, map_poses, with_poses
    from dynslam_jax.poses import prepare_log

    log = prepare_log(log0, params)
    labels = pl.classify_log(log0, params.replace(map_labels=False)).labels
    rows = [("map poses (keyframe pose graph)", *best_of(lambda: map_poses(log, params), repeats))]
    mlog = with_poses(log, map_poses(log, params).poses)
    rows.append(("long-horizon companions", *best_of(lambda: long_companions(mlog, mlog.laser_poses, params), repeats)))
    comp = long_companions(mlog, mlog.laser_poses, params)
    ref = np.arange(log.n_scans)
    chunk = pl._chunk_size(len(ref), pl.chunk_for(log.n_beams, params), 1)
    turn = turn_per_scan(log.laser_poses)

    def gather():
        return [gather_map_windows(mlog, ref[s:s + chunk], comp[s:s + chunk], labels, pad_to=chunk, turn=turn)
                for s in range(0, len(ref), chunk)]

    rows.append(("gathering", *best_of(gather, repeats)))
    batches = [jax.device_put(tuple(b)) for b in gather()]
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    reach = np.float32(pl.map_reach(log, params))
    keys = jax.random.split(jax.random.PRNGKey(1), chunk)
    num, opts = params.numeric(), pl.map_options(params)
    program = best_of(lambda: [jax.block_until_ready(pl.classify_map_windows(pl.MapBatch(*b), angles, reach, num, keys,
                                                                             **opts)) for b in batches], repeats)
    rows.append(("map program (classify_map_windows, all chunks)", *program))
    rows.append(("whole map pass (pipeline.map_pass)", *best_of(lambda: pl.map_pass(log, labels, params), repeats)))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", type=Path, default=None,
                    help="the log (default: robotdata1.log in $DYNSLAM_DATA, else in a shared/data folder above)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--configs", default="defaults,nomap,target,paper",
                    help="comma-separated: defaults, nomap (without map labels), target, paper (target is skipped "
                         "where it equals the defaults)")
    ap.add_argument("--skip-numpy", action="store_true")
    args = ap.parse_args()
    if args.log is None:
        from dynslam_jax.landscape import find_data

        args.log = find_data("robotdata1.log", ROOT)

    import jax

    from dynslam_jax import Params, classify_log, read_log

    log = read_log(args.log)
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"log: {args.log.name}, {log.n_scans} scans x {log.n_beams} beams; JAX {jax.__version__} on "
          f"{jax.devices()[0].platform} ({jax.device_count()} device), {os.cpu_count()} CPU cores, "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    configs = {"defaults": Params(), "nomap": Params(map_labels=False), "target": Params(**TARGET),
               "paper": Params.paper()}
    chosen = [c.strip() for c in args.configs.split(",") if c.strip()]
    if "target" in chosen and "defaults" in chosen and configs["target"] == configs["defaults"]:
        chosen.remove("target")
    results = {}
    for name in chosen:
        params = configs[name]
        res, cold, warm, cpu = timed(lambda: classify_log(log, params), args.repeats)
        results[name] = res
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        dyn = (res.labels == 1).sum() / (res.labels >= 0).sum()
        print(f"\n== {name}: association {params.association}, poses {params.pose_refinement}, solver "
              f"{params.solver}, window {params.window} {params.window_placement}, chunk {params.chunk_windows}")
        print(f"cold (first call, with compilation): {cold:.2f} s")
        print(f"warm: best {min(warm):.3f} s, median {np.median(warm):.3f} s = {log.n_scans / min(warm):,.0f} scans/s; "
              f"CPU best {min(cpu):.3f} s")
        print(f"dynamic share of returns {dyn:.4f}; peak RSS so far {rss:.0f} MiB")
        results[name + " warm"] = (min(warm), min(cpu))
        print(f"{'stage':46s} {'wall s':>8s} {'CPU s':>8s}")
        for stage, wall, c in stage_profile(log, params.replace(map_labels=False), args.repeats):
            print(f"{stage:46s} {wall:8.3f} {c:8.3f}")
        if params.map_labels:
            print("map pass:")
            for stage, wall, c in map_profile(log, params, args.repeats):
                print(f"{stage:46s} {wall:8.3f} {c:8.3f}")
    if "defaults warm" in results and "nomap warm" in results:
        (w1, c1), (w0, c0) = results["defaults warm"], results["nomap warm"]
        print(f"\nmap labels add {w1 / w0 - 1:+.0%} wall ({w1:.3f} s vs {w0:.3f} s), {c1 / c0 - 1:+.0%} CPU "
              f"({c1:.3f} s vs {c0:.3f} s) to classify (best warm runs, this process)")
    if not args.skip_numpy:
        params = configs["paper"]
        t0 = time.perf_counter()
        ref = numpy_classify(log, params)
        t_np = time.perf_counter() - t0
        print(f"\nnumpy, paper-faithful (one window at a time): {t_np:.2f} s = {log.n_scans / t_np:,.0f} scans/s")
        if "paper" in results:
            agree = (ref == results["paper"].labels).mean()
            print(f"labels agree with jax paper-faithful on {agree:.5f} of beams")


if __name__ == "__main__":
    main()

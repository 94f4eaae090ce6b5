"""Every minimiser and baseline on the same windows: energy gaps, label agreement, speed.

    PYTHONPATH=. python experiments/compare_solvers.py            # default run (subsampled)
    PYTHONPATH=. python experiments/compare_solvers.py --full     # every window of both logs

Problem sets:

* real: the windows of both logs in ../shared/data/ (t = 20, 1 m gate) at delta0 of 2, 5, 10
  and 20 cm, with and without the non-empty constraint. The default run takes every
  ``--stride``-th window (4: 179 + 229 windows); ``--full`` takes all 1628.
* small: random 16-player sub-problems of the real windows at delta0 = 5 cm (players drawn
  from one window, couplings restricted), where ``exact`` gives the true minimum.
* demo: the windows of dynslam_jax.sim.demo_scene (a walking person, per-beam truth).
* synthetic: 3D windows built here (walls and floor, a few moving blobs, known labels) of
  512, 1024, 2048 and 4096 points.

Gap: (E - E_best) / max(|E_best|, 1e-6 * sum_{i<j} |J_ij|), E_best the lowest energy any
method reached on that window in that setting (the exact minimum on the small problems).
"at best" counts windows with gap < 1e-6. Time: wall time of the compiled, batched solve
(features and compilation excluded) divided by the number of windows.
Writes experiments/results/compare_solvers.md and experiments/figures/solvers.png.
"""

from __future__ import annotations

import argparse
import os
import time
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from dynslam_jax import Params, read_log
from dynslam_jax.core.energy import couplings
from dynslam_jax.core.features import point_features, window_features
from dynslam_jax.core.windows import gather_windows, window_indices
from dynslam_jax.classifier import initial_labels
from dynslam_jax.sim import demo_scene
from dynslam_jax.solvers import BASELINES, REGISTRY, SOLVERS, solve_couplings
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("DYNSLAM_DATA", ROOT.parent / "shared" / "data"))
LOGS = ("robotdata1.log", "run_1.log")
DELTAS_M = (0.02, 0.05, 0.10, 0.20)
SIZES = (512, 1024, 2048, 4096)
AT_BEST = 1e-6
CHUNK = 256  # windows per compiled batch


# ----------------------------------------------------------------------------- problems


@partial(jax.jit, static_argnames=("init",))
def _window_problems(batch, angles, num, *, init="threshold"):
    def one(row):
        f = window_features(*row, angles, num)
        J = couplings(f.propensity, f.sizes, f.player)
        return J, f.player, initial_labels(f, init, num.init_threshold), f.sizes, f.d

    return jax.vmap(one)(tuple(batch))


def real_problems(path: Path, delta0_m: float, stride: int, params: Params):
    log = read_log(path, max_range_m=params.max_range_m, min_range_m=params.min_range_m)
    ref, nbr = window_indices(log.n_scans, params.window)
    ref, nbr = ref[::stride], nbr[::stride]
    num = params.replace(delta0_m=delta0_m).numeric()
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    out = [_window_problems(gather_windows(log, ref[i:i + CHUNK], nbr[i:i + CHUNK]), angles, num)
           for i in range(0, len(ref), CHUNK)]
    return tuple(np.concatenate([np.asarray(o[k]) for o in out]) for k in range(5))


def demo_problems(params: Params):
    scene = demo_scene()
    log = scene.log
    ref, nbr = window_indices(log.n_scans, params.window)
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    probs = _window_problems(gather_windows(log, ref, nbr), angles, params.numeric())
    truth = scene.truth[ref].astype(np.int8)
    return tuple(np.asarray(a) for a in probs), truth


def synthetic_window(n_points: int, rng: np.random.Generator, t: int = 5, dt_s: float = 0.1,
                     noise_m: float = 0.01, n_movers: int = 4, mover_points: int | None = None):
    """One 3D window: reference points (n, 3), companions (t, n, 3), truth (n,) int8.

    Static points on a floor and two walls; ``n_movers`` blobs (radius 0.25 m) moving at
    0.5-1.5 m/s hold ~8 % of the points. Each companion re-observes every point with noise.
    """
    per = mover_points or (max(n_points // (12 * n_movers), 4) if n_movers else 0)
    n_dyn = per * n_movers
    n_stat = n_points - n_dyn
    k = n_stat // 3
    floor = np.c_[rng.uniform(-8, 8, (k, 2)), np.zeros(k)]
    wall1 = np.c_[rng.uniform(-8, 8, k), np.full(k, 8.0), rng.uniform(0, 3, k)]
    m = n_stat - 2 * k
    wall2 = np.c_[np.full(m, 8.0), rng.uniform(-8, 8, m), rng.uniform(0, 3, m)]
    centres = np.c_[rng.uniform(-5, 5, (n_movers, 2)), np.full(n_movers, 1.0)]
    ang = rng.uniform(0, 2 * np.pi, n_movers)
    speed = rng.uniform(0.5, 1.5, n_movers)
    vel = np.c_[speed * np.cos(ang), speed * np.sin(ang), np.zeros(n_movers)]
    blob = rng.normal(0, 0.12, (n_movers, per, 3)) + centres[:, None, :]
    q = np.concatenate([floor, wall1, wall2, blob.reshape(-1, 3)])
    truth = np.r_[np.zeros(n_stat, np.int8), np.ones(n_dyn, np.int8)]
    motion = np.r_[np.zeros((n_stat, 3)), np.repeat(vel, per, axis=0)]
    a = np.arange(1, t + 1)[:, None, None]
    p = q[None] + motion[None] * a * dt_s + rng.normal(0, noise_m, (t,) + q.shape)
    q = q + rng.normal(0, noise_m, q.shape)
    return q.astype(np.float32), p.astype(np.float32), truth


@jax.jit
def _point_problems(q, p, num):
    def one(q, p):
        n = q.shape[0]
        f = point_features(q, jnp.ones(n, bool), p, jnp.ones(p.shape[:2], bool),
                           jnp.zeros(p.shape[0], jnp.float32), num)
        J = couplings(f.propensity, f.sizes, f.player)
        return J, f.player, initial_labels(f, "threshold", num.init_threshold), f.sizes, f.d

    return jax.vmap(one)(q, p)


def synthetic_problems(n_points: int, n_windows: int, seed: int, params: Params, n_movers: int = 4):
    rng = np.random.default_rng(seed)
    wins = [synthetic_window(n_points, rng, n_movers=n_movers) for _ in range(n_windows)]
    q = np.stack([w[0] for w in wins])
    p = np.stack([w[1] for w in wins])
    truth = np.stack([w[2] for w in wins])
    out = [_point_problems(q[i:i + 1], p[i:i + 1], params.numeric()) for i in range(n_windows)]
    return tuple(np.concatenate([np.asarray(o[k]) for o in out]) for k in range(5)), truth


def small_problems(real, n_sub: int, n_players: int, rng: np.random.Generator):
    """Sub-problems of n_players players drawn from the real windows with enough players."""
    J, mask, x0, sizes, d = real
    rich = np.flatnonzero(mask.sum(1) >= n_players)
    out = [[] for _ in range(5)]
    for w in rng.choice(rich, n_sub):
        pick = rng.choice(np.flatnonzero(mask[w]), n_players, replace=False)
        for k, a in enumerate((J[w][np.ix_(pick, pick)], mask[w][pick], x0[w][pick], sizes[w][pick], d[w][:, pick])):
            out[k].append(a)
    return tuple(np.stack(a) for a in out)


# ------------------------------------------------------------------------------ solving


def run_method(method: str, probs, nonempty: bool, chunk: int = CHUNK):
    """Labels, energies and seconds of ``method`` on the stacked problems (batched)."""
    J, mask, x0, sizes, d = probs
    n_win = J.shape[0]
    chunk = min(chunk, n_win)
    fn = jax.jit(jax.vmap(partial(solve_couplings, method=method,
                                  max_iter=REGISTRY[method].default_max_iter, nonempty=nonempty)))
    keys = jax.random.split(jax.random.PRNGKey(0), n_win)
    labels, energies, seconds, compiled = [], [], 0.0, None
    for i in range(0, n_win, chunk):
        sl = slice(i, i + chunk)
        args = [np.asarray(a[sl]) for a in (J, mask, x0, sizes)] + [keys[sl]]
        pad = chunk - args[0].shape[0]
        if pad:
            args = [np.concatenate([a, np.zeros((pad,) + a.shape[1:], a.dtype)]) for a in args]
            dd = np.concatenate([d[sl], np.zeros((pad,) + d.shape[1:], d.dtype)])
        else:
            dd = d[sl]
        J_, m_, x_, s_, k_ = (jnp.asarray(a) for a in args)
        dd = jnp.asarray(dd)
        if compiled is None:
            compiled = fn.lower(J_, m_, x_, s_, k_, d=dd).compile()
        t0 = time.perf_counter()
        res = compiled(J_, m_, x_, s_, k_, d=dd)
        jax.block_until_ready(res)
        seconds += time.perf_counter() - t0
        keep = chunk - pad
        labels.append(np.asarray(res.labels)[:keep])
        energies.append(np.asarray(res.energy)[:keep])
    return np.concatenate(labels), np.concatenate(energies), seconds


def summarise(results: dict, probs, truth=None, exact_name=None):
    """Per method: share at best, mean/max gap, trivial share, ms/window, agreement."""
    J, mask = probs[0], probs[1]
    energies = np.stack([r[1] for r in results.values()]).astype(np.float64)
    best = results[exact_name][1].astype(np.float64) if exact_name else energies.min(0)
    mass = 0.5 * np.abs(J).sum(axis=(1, 2)).astype(np.float64)
    denom = np.maximum(np.abs(best), 1e-6 * mass)
    denom = np.where(denom > 0, denom, 1.0)
    rows = {}
    two = mask.sum(1) >= 2
    for name, (labels, e, sec) in results.items():
        gap = (e.astype(np.float64) - best) / denom
        ones = (labels == 1) & mask
        trivial = two & ((ones.sum(1) == 0) | (ones.sum(1) == mask.sum(1)))
        row = dict(at_best=float(np.mean(gap < AT_BEST)), above=int(np.sum(gap >= AT_BEST)), mean_gap=float(np.mean(np.maximum(gap, 0))),
                   max_gap=float(np.max(gap)), trivial=float(trivial.sum() / max(two.sum(), 1)),
                   ms=1e3 * sec / len(e))
        if truth is not None:
            t = np.where(mask, truth, 0)
            row["agree"] = float(((labels == t) & mask).sum() / max(mask.sum(), 1))
        rows[name] = row
    return rows


def fmt_gap(g: float) -> str:
    return "0" if g == 0 else f"{g:.1e}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="every window of both logs; 8 synthetic windows per size")
    ap.add_argument("--stride", type=int, default=4, help="take every stride-th real window (default run)")
    ap.add_argument("--out", type=Path, default=ROOT / "experiments")
    args = ap.parse_args()
    stride = 1 if args.full else args.stride
    n_syn = 8 if args.full else 2
    params = Params.paper()  # the windows of the paper-faithful features
    methods = [m for m in SOLVERS if m != "exact"] + list(BASELINES)
    lines = [f"# compare_solvers ({'full' if args.full else f'every {stride}th real window'}; "
             f"{n_syn} synthetic windows per size; jax {jax.__version__}, {jax.devices()[0].platform})", ""]
    t_start = time.perf_counter()
    real_rows = {}
    at5 = None
    for delta in DELTAS_M:
        parts = [real_problems(DATA / name, delta, stride, params) for name in LOGS]
        probs = tuple(np.concatenate([p[k] for p in parts]) for k in range(5))
        if delta == 0.05:
            at5 = probs
        for nonempty in (False, True):
            res = {m: run_method(m, probs, nonempty) for m in methods}
            real_rows[(delta, nonempty)] = summarise(res, probs)
        print(f"real delta0={delta}: {probs[0].shape[0]} windows, {time.perf_counter() - t_start:.0f} s", flush=True)
    n_real = at5[0].shape[0]

    # small problems against the exact minimum
    small = small_problems(at5, 100 if not args.full else 400, 16, np.random.default_rng(0))
    small_rows = {}
    for nonempty in (False, True):
        res = {m: run_method(m, small, nonempty) for m in ["exact"] + methods}
        small_rows[nonempty] = summarise(res, small, exact_name="exact")
    print(f"small: {small[0].shape[0]} problems, {time.perf_counter() - t_start:.0f} s", flush=True)

    demo, demo_truth = demo_problems(params)
    demo_rows = {ne: summarise({m: run_method(m, demo, ne) for m in methods}, demo, demo_truth)
                 for ne in (False, True)}
    print(f"demo: {demo[0].shape[0]} windows, {time.perf_counter() - t_start:.0f} s", flush=True)

    syn_rows = {}
    for n in SIZES:
        probs, truth = synthetic_problems(n, n_syn, seed=n, params=params)
        res = {m: run_method(m, probs, False, chunk=n_syn) for m in methods}
        syn_rows[n] = summarise(res, probs, truth)
        print(f"synthetic n={n}: {time.perf_counter() - t_start:.0f} s", flush=True)

    # nothing moves: what the non-empty constraint does where the right answer is one group
    still, still_truth = synthetic_problems(512, 2 * n_syn, seed=1, params=params, n_movers=0)
    still_rows = {ne: summarise({m: run_method(m, still, ne, chunk=2 * n_syn) for m in methods}, still, still_truth)
                  for ne in (False, True)}
    print(f"static synthetic: {time.perf_counter() - t_start:.0f} s", flush=True)

    # ------------------------------------------------------------------------- tables
    lines += [f"## Real windows ({n_real} per delta0): windows above the best energy / trivial share", ""]
    head = "| method | " + " | ".join(f"{int(d * 100)} cm{' NE' if ne else ''}" for d in DELTAS_M for ne in (False, True)) + " |"
    lines += [head, "|" + "---|" * (1 + 2 * len(DELTAS_M))]
    for m in methods:
        cells = [f"{real_rows[(d, ne)][m]['above']} / {real_rows[(d, ne)][m]['trivial']:.1%}"
                 for d in DELTAS_M for ne in (False, True)]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines += ["", "NE: with the non-empty constraint. Best: over all methods in the same setting.", ""]
    lines += ["## Real windows at 5 cm: gaps and time", "",
              "| method | at best | mean gap | max gap | ms/window | NE at best | NE max gap | NE ms/window |",
              "|---|---|---|---|---|---|---|---|"]
    for m in methods:
        a, b = real_rows[(0.05, False)][m], real_rows[(0.05, True)][m]
        lines.append(f"| {m} | {a['at_best']:.1%} | {fmt_gap(a['mean_gap'])} | {fmt_gap(a['max_gap'])} | "
                     f"{a['ms']:.3f} | {b['at_best']:.1%} | {fmt_gap(b['max_gap'])} | {b['ms']:.3f} |")
    lines += ["", f"## Small problems (16 players from real windows at 5 cm, {small[0].shape[0]}): gap to exact", "",
              "| method | at exact | max gap | NE at exact | NE max gap |", "|---|---|---|---|---|"]
    for m in ["exact"] + methods:
        a, b = small_rows[False][m], small_rows[True][m]
        lines.append(f"| {m} | {a['at_best']:.1%} | {fmt_gap(a['max_gap'])} | {b['at_best']:.1%} | {fmt_gap(b['max_gap'])} |")
    lines += ["", f"## Demo scene ({demo[0].shape[0]} windows, per-beam truth): agreement with the truth on players", "",
              "| method | agree | at best | trivial | NE agree | NE trivial |", "|---|---|---|---|---|---|"]
    for m in methods:
        a, b = demo_rows[False][m], demo_rows[True][m]
        lines.append(f"| {m} | {a['agree']:.1%} | {a['at_best']:.1%} | {a['trivial']:.0%} | {b['agree']:.1%} | {b['trivial']:.0%} |")
    lines += ["", f"## Synthetic 3D windows ({n_syn} per size, known labels): agreement / at best / ms per window", "",
              "| method | " + " | ".join(f"n={n}" for n in SIZES) + " |", "|" + "---|" * (1 + len(SIZES))]
    for m in methods:
        cells = [f"{syn_rows[n][m]['agree']:.1%} / {syn_rows[n][m]['at_best']:.0%} / {syn_rows[n][m]['ms']:.0f}"
                 for n in SIZES]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines += ["", f"## Synthetic windows where nothing moves ({2 * n_syn} x 512 points): agreement / trivial share", "",
              "| method | no constraint | non-empty |", "|---|---|---|"]
    for m in methods:
        a, b = still_rows[False][m], still_rows[True][m]
        lines.append(f"| {m} | {a['agree']:.2%} / {a['trivial']:.0%} | {b['agree']:.2%} / {b['trivial']:.0%} |")
    lines += ["", f"total {time.perf_counter() - t_start:.0f} s"]
    text = "\n".join(lines)
    print(text)
    (args.out / "results").mkdir(parents=True, exist_ok=True)
    (args.out / "results" / "compare_solvers.md").write_text(text + "\n\n" + provenance() + "\n")

    # -------------------------------------------------------------------------- figure
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(9, 3.4), dpi=90)
    for m in methods:
        ax0.plot(SIZES, [syn_rows[n][m]["ms"] for n in SIZES], marker="o", label=m)
    for m in [m for m in methods if m in SOLVERS]:
        ax1.plot([100 * d for d in DELTAS_M], [100 * (1 - real_rows[(d, False)][m]["at_best"]) for d in DELTAS_M],
                 marker="o", label=m)
    ax0.set(xscale="log", yscale="log", xlabel="points per window", ylabel="ms per window (batched, CPU)",
            title="synthetic 3D windows")
    ax0.legend(fontsize=7, loc="upper left")
    ax1.set(xlabel="delta0 (cm)", ylabel="% of windows above the best energy",
            title=f"real windows, minimisers ({n_real} per delta0)")
    fig.tight_layout()
    (args.out / "figures").mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "figures" / "solvers.png")
    print(f"figure: {args.out / 'figures' / 'solvers.png'}")


if __name__ == "__main__":
    main()

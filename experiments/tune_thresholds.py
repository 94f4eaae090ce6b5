"""Default parameters vs gradient-tuned vs the best grid point of the same budget.

Training: every scene family with seed 1. Held back: every family with seed 11 at its default
parameters and seed 12 with other parameters (denser, faster, other gaps; see HELD_OUT). The
budget is counted in window evaluations: Adam takes STEPS steps of BATCH windows (each also
differentiated, which the count ignores, in the grid's favour); the grid has LEVELS**4 points
(the first LEVELS values of each row of GRID) over gate_radius_m, delta0_m, delta_per_m and
init_threshold, each scored by the hard classifier's AA on one fixed random set of
STEPS*BATCH // LEVELS**4 training windows.

    PYTHONPATH=$PWD python experiments/tune_thresholds.py            # a few minutes on 2 cores
    PYTHONPATH=$PWD python experiments/tune_thresholds.py --steps 20  # quicker

Prints a markdown table per family (SA, DA, AA, F1 in %, beams pooled over the held-back
scenes), the tuned values, and writes experiments/figures/tune_curve.png.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from dynslam_jax.config import Params
from dynslam_jax.core.windows import WindowBatch, gather_windows, window_indices
from dynslam_jax.metrics import score
from dynslam_jax.pipeline import static_options, classify_log, classify_windows
from dynslam_jax.sim import SCENES, make_scene
from dynslam_jax.tune import DEFAULT_TUNED, concat_windows, prepare_windows, tune

HELD_OUT = {  # other parameters than training, for the second held-back scene of each family
    "corridor": dict(width_m=3.2, robot_speed_mps=0.7),
    "crowd": dict(n_people=32, speed_mps=1.0),
    "street": dict(car_speed_mps=16.0, n_cars=10),
    "stop_and_go": dict(walk_s=4.0, stop_s=2.0, n_people=8),
    "follow": dict(gap_m=2.0, speed_mps=0.8),
    "office": dict(n_people=5, speed_mps=1.3),
}
GRID = {
    "gate_radius_m": (0.5, 1.5, 4.0, 8.0),
    "delta0_m": (0.03, 0.08, 0.2, 0.4),
    "delta_per_m": (0.0, 0.05, 0.3, 0.6),
    "init_threshold": (0.5, 1.5, 3.0, 6.0),
}


def grid_search(scenes, params: Params, levels: int, n_windows: int, seed: int):
    """Best grid point by the hard classifier's AA on a fixed random set of training windows."""
    rng = np.random.default_rng(seed)
    parts, truths = [], []
    per_scene = [window_indices(sc.log.n_scans, params.window) for sc in scenes]
    picks = [(i, int(rng.integers(len(per_scene[i][0])))) for i in rng.integers(len(scenes), size=n_windows)]
    for i, k in picks:
        ref, nbr = per_scene[i]
        parts.append(gather_windows(scenes[i].log, ref[k : k + 1], nbr[k : k + 1]))
        truths.append(scenes[i].truth[k])
    batch = WindowBatch(*(np.concatenate(x) for x in zip(*parts)))
    truth = np.stack(truths)
    angles = jnp.asarray(scenes[0].log.beam_angles_rad, jnp.float32)
    keys = jax.random.split(jax.random.PRNGKey(0), n_windows)
    static = static_options(params)
    axes = {k: v[:levels] if levels < len(v) else v for k, v in GRID.items()}
    best, best_aa = params, -1.0
    for values in itertools.product(*axes.values()):
        p = params.replace(**dict(zip(axes, values)))
        labels = np.asarray(classify_windows(batch, angles, p.numeric(), keys, **static)[0])
        aa = score(truth, labels).aa
        if not math.isnan(aa) and aa > best_aa:
            best, best_aa = p, aa
    return best, best_aa, int(np.prod([len(v) for v in axes.values()]))


def evaluate(params_by_name: dict[str, Params]) -> dict:
    """Pooled scores per family and configuration on the held-back scenes."""
    out = {}
    for fam in SCENES:
        held = [make_scene(fam, 11), make_scene(fam, 12, **HELD_OUT[fam])]
        for name, p in params_by_name.items():
            pred = np.concatenate([classify_log(sc.log, p).labels for sc in held], axis=0)
            truth = np.concatenate([sc.truth for sc in held], axis=0)
            out[fam, name] = score(truth, pred)
    return out


def pct(v: float) -> str:
    return "–" if math.isnan(v) else f"{100 * v:.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=80)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--lr", type=float, default=0.05)
    ap.add_argument("--levels", type=int, default=3, help="grid values per parameter (4 parameters)")
    ap.add_argument("--figure", type=Path, default=Path(__file__).parent / "figures" / "tune_curve.png")
    args = ap.parse_args()
    base = Params.paper()  # the surrogate models the paper-faithful (nearest) association
    t0 = time.perf_counter()
    train_scenes = [make_scene(fam, 1) for fam in SCENES]
    train = concat_windows([prepare_windows(sc.log, sc.truth, base.window) for sc in train_scenes])
    print(f"training windows: {len(train.dist)} from {len(train_scenes)} scenes ({time.perf_counter() - t0:.1f} s)")

    t0 = time.perf_counter()
    res = tune(train, base, steps=args.steps, batch=args.batch, lr=args.lr)
    t_grad = time.perf_counter() - t0
    budget = args.steps * args.batch
    points = args.levels ** len(GRID)
    per_point = max(budget // points, 1)
    t0 = time.perf_counter()
    grid_best, grid_aa, points = grid_search(train_scenes, base, args.levels, per_point, seed=1)
    t_grid = time.perf_counter() - t0
    print(f"gradient: {args.steps} steps x {args.batch} windows = {budget} window evaluations, {t_grad:.1f} s")
    print(f"grid: {points} points x {per_point} windows = {points * per_point} window evaluations, {t_grid:.1f} s "
          f"(best training AA {100 * grid_aa:.1f}%)")

    configs = {"default": base, "gradient": res.params, "grid": grid_best}
    t0 = time.perf_counter()
    scores = evaluate(configs)
    print(f"evaluation on held-back scenes: {time.perf_counter() - t0:.1f} s\n")

    print("| family | params | SA % | DA % | AA % | F1 % |")
    print("|---|---|---:|---:|---:|---:|")
    for fam in SCENES:
        for name in configs:
            s = scores[fam, name]
            print(f"| {fam} | {name} | {pct(s.sa)} | {pct(s.da)} | {pct(s.aa)} | {pct(s.f1)} |")
    print("\n| parameter | default | gradient | grid |")
    print("|---|---:|---:|---:|")
    for n in DEFAULT_TUNED:
        print(f"| {n} | {getattr(base, n):.4g} | {getattr(res.params, n):.4g} | {getattr(grid_best, n):.4g} |")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(8, 3))
    steps = np.arange(1, len(res.losses) + 1)
    axes[0].plot(steps, res.losses, lw=0.8, alpha=0.5, label="batch")
    k = min(10, len(res.losses))
    axes[0].plot(steps[k - 1 :], np.convolve(res.losses, np.ones(k) / k, "valid"), lw=1.5, label=f"mean of {k}")
    axes[0].set_xlabel("Adam step")
    axes[0].set_ylabel("balanced cross entropy")
    axes[0].legend(fontsize=7)
    for n in DEFAULT_TUNED:
        v = res.values[n]
        axes[1].plot(np.arange(len(v)), v / v[0] if v[0] != 0 else v, label=n)
    axes[1].set_xlabel("Adam step")
    axes[1].set_ylabel("value / default")
    axes[1].set_yscale("log")
    axes[1].legend(fontsize=6)
    fig.tight_layout()
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=80)
    print(f"\nfigure: {args.figure}")


if __name__ == "__main__":
    main()

"""The shipped defaults: gradient tuning of the default pipeline on training seeds, with a random
search and a grid at the same budget of window evaluations as baselines, scored on held-back seeds.

    PYTHONPATH=. python experiments/make_defaults.py            # the run whose output ships
    PYTHONPATH=. python experiments/make_defaults.py --quick    # a smoke run (few steps, seed 11)

Training: the families of ``dynslam_jax.tune.TRAIN_SCENES`` (every family but the later ``furnished``
pair, which score the defaults on a kind of scene they never saw), seeds TRAIN, every EVERY-th window (windows
of different sensors are tuned in groups of one shape). The start is ``tune.paper_start()``: the
default pipeline's structure (association, windows, poses, solver) with the paper's numeric values
and the paper's energy (no field, no coherence). Three ways to spend the same budget of window
evaluations (``STEPS x BATCH``):

* gradient: ``tune.tune`` (Adam on the surrogate) -- exactly what ``dynslam tune --start paper``
  runs with the same settings;
* random search: configurations drawn log-uniformly in RANGES, each scored by the hard classifier's
  AA (pooled, every family) on ``EVAL_WINDOWS`` random training windows;
* grid: the same on a grid of the same number of values of each of GRID_NAMES (as many as the
  budget allows at GRID_WINDOWS windows a point), the others at the start.

Each result is then scored by the hard classifier on the held-back seeds HELD of every family
(beams pooled per family; AA, SA where a family has no movers). The gradient result is written to
``experiments/results/defaults.json``: ``dynslam_jax.config.Params``' defaults are these values
(``tests/test_defaults.py`` checks it). The table goes to ``experiments/results/make_defaults.md``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time
from pathlib import Path

import numpy as np

from dynslam_jax import Params, classify_log
from dynslam_jax.metrics import score
from dynslam_jax.sim import make_scene
from dynslam_jax.tune import DEFAULT_TUNED, TRAIN_SCENES, TrainWindows, hard_labels, paper_start, scene_windows, tune
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results"
TRAIN = (1, 2, 3)
HELD = (11, 12, 13)
EVERY = 2
STEPS, BATCH, LR = 300, 32, 0.1
EVAL_WINDOWS = 64
#: search ranges (log-uniform; init_threshold uniform) for the random search and the grid
RANGES = {
    "delta0_m": (0.01, 0.2), "delta_per_range": (1e-3, 0.05), "delta_per_turn": (1e-3, 0.5),
    "gate_radius_m": (0.2, 2.0), "init_threshold": (0.5, 3.0), "propensity_cap": (0.5, 20.0), "pair_weight": (0.01, 3.0),
    "field_weight": (0.01, 10.0), "smooth_weight": (0.01, 10.0), "smooth_radius_m": (0.02, 0.5),
}
GRID_NAMES = ("delta0_m", "init_threshold", "field_weight", "smooth_weight")  # the grid's axes (others at the start)
GRID_WINDOWS = 16  # windows per grid point; the levels per axis follow from the budget (5 at the full one)


def structure() -> Params:
    """The default pipeline's static choices (what tuning does not change)."""
    return Params()


def hard_aa(groups: list[TrainWindows], params: Params) -> float:
    """AA of the hard classifier on training windows (beams pooled over the groups)."""
    truths, preds = [], []
    for g in groups:
        truths.append(g.truth.ravel())
        preds.append(np.where(g.valid, hard_labels(g, params), -1).ravel())
    s = score(np.concatenate(truths), np.concatenate(preds))
    return s.sa if math.isnan(s.aa) else s.aa


def subsample(groups: list[TrainWindows], n: int, rng) -> list[TrainWindows]:
    total = sum(len(g.dist) for g in groups)
    out = []
    for g in groups:
        k = max(1, round(n * len(g.dist) / total))
        idx = np.sort(rng.choice(len(g.dist), size=min(k, len(g.dist)), replace=False))
        out.append(TrainWindows(*(a[idx] for a in g)))
    return out


def random_search(groups, start: Params, budget: int, rng) -> tuple[Params, float, int]:
    n_configs = max(1, budget // EVAL_WINDOWS)
    best, best_aa = start, -1.0
    for _ in range(n_configs):
        vals = {}
        for name in DEFAULT_TUNED:
            lo, hi = RANGES[name]
            vals[name] = float(rng.uniform(lo, hi) if name == "init_threshold" else math.exp(rng.uniform(math.log(lo), math.log(hi))))
        p = start.replace(**vals)
        aa = hard_aa(subsample(groups, EVAL_WINDOWS, rng), p)
        if aa > best_aa:
            best, best_aa = p, aa
    return best, best_aa, n_configs


def grid_search(groups, start: Params, budget: int, rng) -> tuple[Params, float, int]:
    levels = max(2, int((budget / GRID_WINDOWS) ** (1.0 / len(GRID_NAMES)) + 1e-9))
    axes = []
    for name in GRID_NAMES:
        lo, hi = RANGES[name]
        if name == "init_threshold":
            axes.append(np.linspace(lo, hi, levels + 2)[1:-1])
        else:
            axes.append(np.exp(np.linspace(math.log(lo), math.log(hi), levels + 2)[1:-1]))
    points = list(itertools.product(*axes))
    per = max(1, budget // len(points))
    best, best_aa = start, -1.0
    for pt in points:
        p = start.replace(**{n: float(v) for n, v in zip(GRID_NAMES, pt)})
        aa = hard_aa(subsample(groups, per, rng), p)
        if aa > best_aa:
            best, best_aa = p, aa
    return best, best_aa, len(points)


def held_back(configs: dict[str, Params], seeds, families) -> dict:
    out = {name: {} for name in configs}
    for fam in families:
        scenes = [make_scene(fam, s) for s in seeds]
        truth = np.concatenate([sc.truth.ravel() for sc in scenes])
        for name, p in configs.items():
            pred = np.concatenate([classify_log(sc.log, p).labels.ravel() for sc in scenes])
            out[name][fam] = score(truth, pred)
        print(f"  held-back {fam}: done", flush=True)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a smoke run: 10 steps of 8 windows, seed 1 to train, 11 to score")
    ap.add_argument("--resume", action="store_true", help="reuse the gradient result of an earlier run "
                                                          "(experiments/results/gradient.json) and redo the rest")
    args = ap.parse_args(argv)
    steps, train_seeds, held = (10, (1,), (11,)) if args.quick else (STEPS, TRAIN, HELD)
    batch = 8 if args.quick else BATCH
    families = list(TRAIN_SCENES)
    t0 = time.perf_counter()
    start = paper_start(structure())
    groups = scene_windows(families, list(train_seeds), start, every=EVERY)
    n_train = sum(len(g.dist) for g in groups)
    print(f"{n_train} training windows in {len(groups)} shape groups ({time.perf_counter() - t0:.0f} s)", flush=True)
    budget = steps * batch
    rng = np.random.default_rng(0)

    t = time.perf_counter()
    checkpoint = RESULTS / ("gradient_quick.json" if args.quick else "gradient.json")
    if args.resume and checkpoint.exists():
        saved = json.loads(checkpoint.read_text())
        tuned = start.replace(**saved["values"])
        print(f"gradient result read from {checkpoint} (--resume)", flush=True)
    else:
        res = tune(groups, start, names=DEFAULT_TUNED, steps=steps, batch=batch, lr=LR, seed=0,
                   callback=lambda k, loss, v: print(f"  step {k + 1} loss {loss:.4f}", flush=True)
                   if (k + 1) % max(steps // 10, 1) == 0 else None)
        tuned = res.params
        RESULTS.mkdir(parents=True, exist_ok=True)
        checkpoint.write_text(json.dumps({"values": {n: float(getattr(tuned, n)) for n in DEFAULT_TUNED},
                                          "losses": [float(x) for x in res.losses]}, indent=1) + "\n")
    t_grad = time.perf_counter() - t
    t = time.perf_counter()
    rand, rand_aa, n_rand = random_search(groups, start, budget, rng)
    t_rand = time.perf_counter() - t
    t = time.perf_counter()
    grid, grid_aa, n_grid = grid_search(groups, start, budget, rng)
    t_grid = time.perf_counter() - t
    print(f"gradient {t_grad:.0f} s, random search ({n_rand} configs) {t_rand:.0f} s, grid ({n_grid} points) "
          f"{t_grid:.0f} s", flush=True)

    configs = {"start (paper values)": start, "gradient (shipped)": tuned,
               f"random search ({n_rand} x {EVAL_WINDOWS} windows)": rand,
               f"grid ({n_grid} x {max(1, budget // n_grid)} windows)": grid}
    if not args.quick:
        configs["defaults before this run"] = Params()
    scores = held_back(configs, held, families)

    lines = [f"Training: seeds {', '.join(map(str, train_seeds))} of every family, every {EVERY}th window "
             f"({n_train} windows); budget {budget} window evaluations ({steps} Adam steps x {batch}). "
             f"Held-back seeds {', '.join(map(str, held))}; AA per family (SA where a family has no movers).", ""]
    lines += ["| configuration | " + " | ".join(families) + " | mean error (movers) |",
              "|" + "---|" * (len(families) + 2)]
    for name in configs:
        cells, errs = [], []
        for f in families:
            s = scores[name][f]
            v = s.sa if math.isnan(s.aa) else s.aa
            cells.append(f"{v:.4f}" + (" (SA)" if math.isnan(s.aa) else ""))
            if not math.isnan(s.aa):
                errs.append(1 - s.aa)
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {np.mean(errs):.4f} |")
    lines += ["", "Tuned values (start -> gradient / random / grid):", ""]
    for n in DEFAULT_TUNED:
        lines.append(f"- {n}: {getattr(start, n):.4g} -> {getattr(tuned, n):.4g} / {getattr(rand, n):.4g} / "
                     f"{getattr(grid, n):.4g}")
    lines += ["", f"Training-window AA of the searches' best: random {rand_aa:.4f}, grid {grid_aa:.4f}.",
              f"Total {time.perf_counter() - t0:.0f} s."]
    text = "\n".join(lines)
    print(text)
    if not args.quick:
        write_tuned("defaults.json", "make_defaults", tuned, DEFAULT_TUNED, text)


def write_tuned(json_name: str, script: str, tuned: Params, names, text: str) -> None:
    """The shipped values ``names`` of ``tuned`` (6 decimals) to RESULTS/``json_name`` (what
    tests/test_defaults.py checks ``Params()`` against) and the run's report ``text`` to
    RESULTS/``script``.md, headed by the command that wrote it."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / json_name).write_text(json.dumps(
        {n: round(float(getattr(tuned, n)), 6) for n in names}, indent=2, sort_keys=True) + "\n")
    (RESULTS / f"{script}.md").write_text(f"# {script}\n\n`PYTHONPATH=. python experiments/{script}.py`\n\n{text}\n\n{provenance()}\n")


if __name__ == "__main__":
    main()

"""The shipped map-label defaults: gradient tuning of the map energy's numbers on training seeds.

    PYTHONPATH=. python experiments/make_map_defaults.py            # the run whose output ships
    PYTHONPATH=. python experiments/make_map_defaults.py --quick    # a smoke run (few steps, seed 1)

Training: the families the window defaults were tuned on (``dynslam_jax.tune.TRAIN_SCENES``) and the
``revisit`` pair, seeds TRAIN, every EVERY-th window, each with its long-horizon association and map truth
(``tune.scene_windows(..., map_truth=True)``). The window's own parameters stay at their defaults (the
labels are unchanged); the map energy's (``tune.MAP_TUNED``) are tuned by ``tune.tune(objective="map")``
-- the mean-field surrogate of the map energy fed with the window's P(dynamic) -- from the hand-set start
``START``, with the permanent beams weighed ``STATIC_WEIGHT`` times the transient ones (a map keeps what it
is sure of). The tuner's basin depends on its batches, so it runs RESTARTS times (batch seeds 0, 1, ...) and
the run whose hard classifier scores the best AA on the training windows ships. ``parking`` and the
``furnished`` pair stay out: kinds of scene the map defaults never saw.

The result goes to ``experiments/results/map_defaults.json`` (``dynslam_jax.config.Params``' defaults are
these values; ``tests/test_defaults.py`` checks it) and a table of the hard classifier's map-label scores
on the training windows, start and tuned, to ``experiments/results/make_map_defaults.md``. Held-back
scores are ``experiments/compare_peers.py --map``'s.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from dynslam_jax import Params
from dynslam_jax.metrics import score
from dynslam_jax.tune import MAP_TUNED, TRAIN_SCENES, hard_map_labels, scene_windows, tune

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_defaults import write_tuned  # noqa: E402

FAMILIES = tuple(TRAIN_SCENES) + ("revisit", "revisit_static")
TRAIN = (1, 2, 3)
EVERY = 2
STEPS, BATCH, LR = 400, 32, 0.05
STATIC_WEIGHT = 4.0
RESTARTS = 3
#: the hand-set start of the map energy's numbers
START = dict(map_delta0_m=0.05, map_delta_per_range=0.01, map_delta_per_turn=0.05, map_through=3.0,
             map_hit_weight=1.0, map_threshold=1.5, map_smooth_weight=0.5, map_motion_weight=3.0)


def hard_scores(groups, params: Params):
    """Map-label scores of the hard classifier on training windows (beams pooled)."""
    truth, pred = [], []
    for g in groups:
        truth.append(g.map_truth.ravel())
        pred.append(np.where(g.valid, hard_map_labels(g, params), -1).ravel())
    return score(np.concatenate(truth), np.concatenate(pred))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a smoke run: 10 steps of 8 windows, seed 1")
    args = ap.parse_args(argv)
    steps, batch, seeds = (10, 8, (1,)) if args.quick else (STEPS, BATCH, TRAIN)
    t0 = time.perf_counter()
    start = Params().replace(**START)
    groups = scene_windows(list(FAMILIES), list(seeds), start, every=EVERY, map_truth=True)
    n = sum(len(g.dist) for g in groups)
    print(f"{n} training windows in {len(groups)} shape groups ({time.perf_counter() - t0:.0f} s)", flush=True)
    t = time.perf_counter()
    runs = []
    for seed in range(1 if args.quick else RESTARTS):
        res = tune(groups, start, names=MAP_TUNED, steps=steps, batch=batch, lr=LR, seed=seed, objective="map",
                   map_static_weight=STATIC_WEIGHT,
                   callback=lambda k, loss, v: print(f"  step {k + 1} loss {loss:.4f}", flush=True)
                   if (k + 1) % max(steps // 4, 1) == 0 else None)
        s = hard_scores(groups, res.params)
        print(f"run {seed}: training SA {s.sa:.4f} DA {s.da:.4f} AA {s.aa:.4f}", flush=True)
        runs.append((s.aa, seed, res.params))
    t_tune = time.perf_counter() - t
    _, best_seed, tuned = max(runs, key=lambda r: r[0])
    rows = {"start (hand-set)": start}
    rows.update({f"tuned, batch seed {seed}" + (" (shipped)" if seed == best_seed else ""): p for _, seed, p in runs})
    if not args.quick:
        rows["defaults before this run"] = Params()
    lines = [f"Training: {', '.join(FAMILIES)}; seeds {', '.join(map(str, seeds))}, every {EVERY}th window ({n} "
             f"windows); {len(runs)} runs of {steps} Adam steps of {batch} windows, lr {LR}, permanent beams weighed "
             f"{STATIC_WEIGHT:g}; {t_tune:.0f} s of tuning and scoring. Map labels of the hard classifier on the training "
             "windows:", "",
             "| configuration | SA | DA | AA |", "|---|---|---|---|"]
    for name, p in rows.items():
        s = hard_scores(groups, p)
        lines.append(f"| {name} | {s.sa:.4f} | {s.da:.4f} | {s.aa:.4f} |")
    lines += ["", "Tuned values (start -> tuned):", ""]
    lines += [f"- {k}: {getattr(start, k):.4g} -> {getattr(tuned, k):.4g}" for k in MAP_TUNED]
    lines += ["", f"Total {time.perf_counter() - t0:.0f} s."]
    text = "\n".join(lines)
    print(text)
    if not args.quick:
        write_tuned("map_defaults.json", "make_map_defaults", tuned, MAP_TUNED, text)


if __name__ == "__main__":
    main()

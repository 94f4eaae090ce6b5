"""Map labels on held-back scenes: the map energy, what each of its terms adds, DUFOMap, naive.

    PYTHONPATH=. python experiments/compare_map_labels.py           # held-back seeds 11, 12, 13
    PYTHONPATH=. python experiments/compare_map_labels.py --quick   # seed 11 only, a one-point DUFOMap grid

Scenes: every family of dynslam_jax.sim.SCENES at its default parameters, seeds 11, 12 and 13 (never
1-3, the map defaults' training seeds; ``parking`` and the ``furnished`` pair were not trained on at all).
Truth: the simulator's map truth (1: not a permanent part of the world -- a mover that moves at some
time of the log, standing or not; furniture moved, removed or brought in, a door that opens or shuts).
Every method sees only the log (ranges, the drifting odometry poses).

Rows (the window pass is run once per scene; every row but DUFOMap and naive reads its labels):

* the map energy with the defaults (``Params()``; ``labels`` are the window's);
* the **window labels alone** as map labels; the **long-horizon evidence thresholded alone** (the
  map energy's start without the motion field and the coherence: ``map_solver='threshold'``); their
  **union** (the start with the motion field: a beam moving now or seen through at other times);
* the energy without each of its terms: no coherence (``map_smooth_weight=0``), no motion field
  (``map_motion_weight=0``), no long-horizon field (``map_field_cap`` ~ 0);
* DUFOMap (the ``peers`` extra; skipped with a message if missing) with the same odometry poses, its
  settings chosen by a small grid maximising map-truth AA on ONE training scene (revisit seed 1);
* naive: dynamic if the endpoint has no neighbour within 0.2 m in most of the next 5 scans.

Scores: dynslam_jax.metrics.score against the map truth, beams of a family's seeds pooled; AA (SA for
the families with nothing non-permanent); the mean error 1 - AA over the families with non-permanent
objects. Time: the map pass's seconds per scene (after the window pass), on this machine.

Writes experiments/results/compare_map_labels.md and experiments/figures/compare_map_labels.png.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from dynslam_jax import Params, classify_log
from dynslam_jax.metrics import score
from dynslam_jax.naive import naive_labels
from dynslam_jax.peers import DufomapParams, dufomap_available, dufomap_removed_share
from dynslam_jax.pipeline import map_pass
from dynslam_jax.poses import prepare_log
from dynslam_jax.sim import SCENES, make_scene

sys.path.insert(0, str(Path(__file__).resolve().parent))
from compare_peers import bar_figure, dufomap_grid, fmt, headline  # noqa: E402
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results" / "compare_map_labels.md"
FIGURE = ROOT / "experiments" / "figures" / "compare_map_labels.png"
HELD_BACK = (11, 12, 13)
TUNE_SCENE = ("revisit", 1)  # a training seed: DUFOMap's settings are chosen here only
UNSEEN = ("parking", "furnished", "furnished_static")  # never in the map defaults' training
MIN_REMOVED = (0.0, 0.5)


def rows(d: Params) -> list[tuple[str, object]]:
    """(row name, what): a Params for a map pass, or 'labels' for the window labels alone."""
    return [
        ("map energy (defaults)", d),
        ("window labels alone", "labels"),
        ("long-horizon evidence thresholded alone", d.replace(map_solver="threshold", map_motion_weight=0.0,
                                                              map_smooth_weight=0.0)),
        ("union: window labels or thresholded evidence", d.replace(map_solver="threshold", map_smooth_weight=0.0,
                                                                    map_motion_weight=100.0)),
        ("energy without the coherence", d.replace(map_smooth_weight=0.0)),
        ("energy without the motion field", d.replace(map_motion_weight=0.0)),
        ("energy without the long-horizon field", d.replace(map_field_cap=1e-4, map_threshold=1.0)),
    ]


def tune_dufomap(quick: bool):
    scene = make_scene(*TUNE_SCENE)
    best, best_aa, n = None, -1.0, 0
    for p in dufomap_grid(quick):
        share = dufomap_removed_share(scene.log, p)
        for mr in MIN_REMOVED:
            n += 1
            labels = np.where(scene.log.valid, (share > mr).astype(np.int8), np.int8(-1))
            aa = score(scene.map_truth, labels).aa
            if not math.isnan(aa) and aa > best_aa:
                best, best_aa = p._replace(min_removed=mr), aa
    return best, best_aa, n


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="seed 11 only and a one-point DUFOMap grid (smoke run)")
    args = ap.parse_args(argv)
    seeds = HELD_BACK[:1] if args.quick else HELD_BACK
    families = list(SCENES)
    d = Params()
    methods = rows(d)
    notes = []
    t_start = time.perf_counter()
    if dufomap_available():
        best, best_aa, n = tune_dufomap(args.quick)
        notes.append(f"DUFOMap settings (grid of {n} on {TUNE_SCENE[0]} seed {TUNE_SCENE[1]}, map-truth AA "
                     f"{best_aa:.3f} there): resolution {best.resolution_m} m, d_s {best.d_s_m} m, d_p {best.d_p}, "
                     f"{len(best.heights_m)} copies, dynamic if more than {best.min_removed:.0%} of copies removed")
        methods.append((f"DUFOMap (tuned on {TUNE_SCENE[0]} seed {TUNE_SCENE[1]})", best))
        print(notes[-1], flush=True)
    else:
        notes.append("DUFOMap is not installed (pip install dufomap, or the 'peers' extra): its row is skipped")
    methods.append(("naive (no neighbour within 0.2 m in most of the next 5 scans)", "naive"))

    warm = make_scene(*TUNE_SCENE)
    w_lab = classify_log(warm.log, d.replace(map_labels=False)).labels
    for _, m in methods:
        if isinstance(m, Params):
            map_pass(prepare_log(warm.log, m), w_lab, m)

    truths = {f: [] for f in families}
    preds = {name: {f: [] for f in families} for name, _ in methods}
    seconds = {name: 0.0 for name, _ in methods}
    n_scenes = 0
    for fam in families:
        for seed in seeds:
            sc = make_scene(fam, seed)
            truths[fam].append(sc.map_truth.ravel())
            n_scenes += 1
            labels = classify_log(sc.log, d.replace(map_labels=False)).labels
            prepared = prepare_log(sc.log, d)
            for name, m in methods:
                t0 = time.perf_counter()
                if isinstance(m, Params):
                    out = map_pass(prepared, labels, m)
                elif m == "labels":
                    out = labels
                elif isinstance(m, DufomapParams):
                    share = dufomap_removed_share(sc.log, m)
                    out = np.where(sc.log.valid, (share > m.min_removed).astype(np.int8), np.int8(-1))
                else:
                    out = naive_labels(sc.log, radius_m=0.2, next_scans=5)
                seconds[name] += time.perf_counter() - t0
                preds[name][fam].append(out.ravel())
        print(f"{fam}: done ({time.perf_counter() - t_start:.0f} s)", flush=True)

    scores = {name: {f: score(np.concatenate(truths[f]), np.concatenate(preds[name][f])) for f in families}
              for name, _ in methods}
    static = {f for f in families if not any((t == 1).any() for t in truths[f])}
    movers = [f for f in families if f not in static]
    seen = [f for f in movers if f not in UNSEEN]
    lines = [f"Held-back seeds {', '.join(map(str, seeds))} of every family, odometry poses; map truth; beams pooled "
             "per family.", "",
             "AA per family (SA for the families with nothing non-permanent); the mean error 1 - AA over the families "
             f"with non-permanent objects, over those the map defaults were trained on and over all of them (with the "
             f"unseen {', '.join(UNSEEN)}); seconds per scene of the map pass (after the window pass).", ""]
    lines += ["| method | " + " | ".join(f"{f} (SA)" if f in static else f for f in families)
              + " | mean error, trained kinds | mean error, all | s / scene |",
              "|" + "---|" * (len(families) + 4)]
    for name, _ in methods:
        cells = [fmt(headline(scores[name][f])) for f in families]
        err = np.mean([1 - scores[name][f].aa for f in seen])
        err_all = np.mean([1 - scores[name][f].aa for f in movers])
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {err:.4f} | {err_all:.4f} | "
                     f"{seconds[name] / n_scenes:.2f} |")
    lines += ["", "SA / DA per family.", "", "| method | " + " | ".join(families) + " |",
              "|" + "---|" * (len(families) + 1)]
    for name, _ in methods:
        lines.append(f"| {name} | " + " | ".join(f"{fmt(scores[name][f].sa)} / {fmt(scores[name][f].da)}"
                                                  for f in families) + " |")
    lines += [""] + [f"- {n}" for n in notes] + ["", f"Total run time {time.perf_counter() - t_start:.0f} s."]
    figure(families, {name: [headline(scores[name][f]) for f in families] for name, _ in methods}, static)
    text = "\n".join(lines)
    print(text)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text("# compare_map_labels\n\n`PYTHONPATH=. python experiments/compare_map_labels.py"
                       + (" --quick" if args.quick else "") + "`\n\n" + text + "\n\n" + provenance() + "\n")


def figure(families, values: dict[str, list[float]], static) -> None:
    """Bars of the map-truth AA per family for every row but the single-term ablations."""
    bar_figure(FIGURE, families, {n: v for n, v in values.items() if not n.startswith("energy without")}, static,
               line=0.97, ylabel="map-truth AA (SA where nothing is non-permanent)",
               title="Map labels on held-back scenes, odometry poses", cmap="tab10", ncol=3)


if __name__ == "__main__":
    main()

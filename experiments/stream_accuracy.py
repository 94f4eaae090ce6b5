"""What causal windows cost in accuracy: centred windows (a scan is labelled t/2 scans after it
arrives) against 'past' windows (labelled at once) and 'forward' ones (t scans later).

    PYTHONPATH=. python experiments/stream_accuracy.py            # every family, seeds 11, 12, 13
    PYTHONPATH=. python experiments/stream_accuracy.py --seeds 11  # quicker

Scenes: every family of dynslam_jax.sim.SCENES at its default parameters, the held-back seeds
(the defaults were chosen on seeds 1 and 2), odometry poses. Each row is the defaults
(``Params()``) with only ``window_placement`` changed. The labels are ``classify_log``'s, which
are the streamed labels (tests/test_stream.py checks that scan for scan). Scores
(dynslam_jax.metrics.score) pool the beams of a family's seeds. Prints a markdown table (AA per
family; SA where a family has no movers) and writes experiments/results/stream_accuracy.md.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from dynslam_jax import Params, classify_log
from dynslam_jax.metrics import score
from dynslam_jax.sim import SCENES, make_scene
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results" / "stream_accuracy.md"
PLACEMENTS = (("centered", "centred (defaults)"), ("past", "past (causal)"), ("forward", "forward"))


def _fmt(v: float) -> str:
    return "n/a" if math.isnan(v) else f"{v:.3f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[11, 12, 13])
    args = ap.parse_args()
    families = list(SCENES)
    truths: dict[str, list] = {f: [] for f in families}
    preds = {p: {f: [] for f in families} for p, _ in PLACEMENTS}
    for fam in families:
        for seed in args.seeds:
            scene = make_scene(fam, seed)
            truths[fam].append(scene.truth)
            for placement, _ in PLACEMENTS:
                preds[placement][fam].append(classify_log(scene.log, Params(window_placement=placement)).labels)
        print(f"{fam}: done", flush=True)
    def pooled(arrays):  # the seeds of a family may have different beam counts (sensors)
        return np.concatenate([a.ravel() for a in arrays])[None, :]

    scores = {p: {f: score(pooled(truths[f]), pooled(preds[p][f])) for f in families} for p, _ in PLACEMENTS}
    t = Params().window
    latency = {"centered": t - t // 2, "past": 0, "forward": t}
    movers = {f: scores["centered"][f].n_dynamic > 0 for f in families}
    head = [f if movers[f] else f"{f} (SA)" for f in families]
    lines = [f"Seeds {', '.join(map(str, args.seeds))} of every family, odometry poses, the defaults with only "
             "window_placement changed; beams pooled per family. AA (SA where a family has no movers).", "",
             "| windows | latency (scans) | " + " | ".join(head) + " | mean |",
             "|---|---|" + "---|" * (len(families) + 1)]
    for p, name in PLACEMENTS:
        vals = [scores[p][f].aa if movers[f] else scores[p][f].sa for f in families]
        lines.append(f"| {name} | {latency[p]} | " + " | ".join(_fmt(v) for v in vals)
                     + f" | {_fmt(float(np.nanmean(vals)))} |")
    lines += ["", "SA / DA per family.", "", "| windows | " + " | ".join(families) + " |",
              "|---|" + "---|" * len(families)]
    for p, name in PLACEMENTS:
        lines.append(f"| {name} | " + " | ".join(f"{_fmt(scores[p][f].sa)} / {_fmt(scores[p][f].da)}"
                                                 for f in families) + " |")
    text = "\n".join(lines)
    print(text)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(text + "\n\n" + provenance() + "\n")


if __name__ == "__main__":
    main()

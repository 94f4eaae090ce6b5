"""What the map labels' long-horizon companions buy and cost: AA by ``map_companions`` and
keyframe density on the training seeds, and the map pass's cost on robotdata1.

    PYTHONPATH=. DYNSLAM_DATA=../shared/data python experiments/map_companions.py [--seeds 1,2,3]

Each scan's map labels compare it with ``map_companions`` keyframes spread over the log
(:func:`dynslam_jax.horizon.long_companions`). More companions see more of the other visits
(revisit, parking: the families the map labels fall short on), and cost more: the map program
associates every beam with every companion. For each configuration: map-truth AA pooled over
the **training seeds** (1-3; SA for the static families) of the families with objects that
move between visits and of two without, and on robotdata1 the warm ``classify_log`` time with
map labels against without (best of ``--repeats``, alternating, one process). The map frame
(the keyframe pose graph and the companion choice) is paid whatever the count.

Writes experiments/results/map_companions.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results" / "map_companions.md"
FAMILIES = ("revisit", "parking", "furnished", "rooms", "office", "revisit_static", "furnished_static")
CONFIGS = {
    "4 companions": dict(map_companions=4),
    "8 companions": dict(map_companions=8),
    "12 companions": dict(map_companions=12),
    "16 companions (defaults)": {},
    "24 companions": dict(map_companions=24),
    "16, keyframes every 0.25 m / 0.08 rad": dict(map_keyframe_m=0.25, map_keyframe_rad=0.08),
}


def main(argv=None) -> None:
    from dynslam_jax import Params, classify_log, read_log
    from dynslam_jax.metrics import score
    from dynslam_jax.sim import make_scene

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1,2,3", help="training seeds only")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--log", default=str(Path(os.environ.get("DYNSLAM_DATA", ROOT.parent / "shared" / "data"))
                                         / "robotdata1.log"))
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    t0 = time.perf_counter()
    scenes = {(f, s): make_scene(f, s) for f in FAMILIES for s in seeds}
    params = {name: Params(**kw) for name, kw in CONFIGS.items()}
    aa = {}
    for name, p in params.items():
        for f in FAMILIES:
            truth = np.concatenate([scenes[(f, s)].map_truth.ravel() for s in seeds])
            pred = np.concatenate([classify_log(scenes[(f, s)].log, p).map_labels.ravel() for s in seeds])
            sc = score(truth, pred)
            aa[(name, f)] = sc.sa if f.endswith("_static") else sc.aa
        print(name, " ".join(f"{f} {aa[(name, f)]:.3f}" for f in FAMILIES), flush=True)
    log = read_log(args.log)
    timed = {"without map labels": Params(map_labels=False), **params}
    for p in timed.values():
        classify_log(log, p)  # compiles
    best = {k: np.inf for k in timed}
    for _ in range(args.repeats):
        for k, p in timed.items():
            t = time.perf_counter()
            classify_log(log, p)
            best[k] = min(best[k], time.perf_counter() - t)
    base = best["without map labels"]
    head = " | ".join(f"{f} ({'SA' if f.endswith('_static') else 'AA'})" for f in FAMILIES)
    lines = [f"Training seeds {args.seeds}, odometry poses, map truth, beams pooled per family; "
             f"{Path(args.log).name} warm, best of {args.repeats} (alternating), this process.", "",
             f"| configuration | {head} | {Path(args.log).name} warm s | map labels add |",
             "|---" * (len(FAMILIES) + 3) + "|",
             "| without map labels | " + " | ".join("–" for _ in FAMILIES) + f" | {base:.3f} | – |"]
    for name in params:
        lines.append(f"| {name} | " + " | ".join(f"{aa[(name, f)]:.3f}" for f in FAMILIES)
                     + f" | {best[name]:.3f} | {best[name] / base - 1:+.0%} |")
    lines += ["", f"Total {time.perf_counter() - t0:.0f} s."]
    text = "\n".join(lines)
    print(text)
    RESULTS.write_text("# map_companions\n\n`PYTHONPATH=. python experiments/map_companions.py`\n\n" + text + "\n\n"
                       + provenance() + "\n")


if __name__ == "__main__":
    main()

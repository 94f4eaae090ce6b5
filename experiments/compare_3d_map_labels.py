"""3D map labels: what is not a permanent part of the world, per point, on ring-lidar scenes,
beside the window labels and DUFOMap (whose meaning this is), all scored against the
simulator's transient truth (1 on every mover and on the person who stands and then leaves,
whether or not it moves at that instant).

The map pass of a cloud log (``cloud_map.cloud_map_pass``) is the 2D one on range images: each
scan's players against up to ``map_companions`` scans of the whole log outside its window,
seen through or hit (``core.range_image.cloud_map_matches``), the same long-horizon evidence,
map energy and solver. The one number chosen here is its start threshold ``map_threshold``
(the 2D 0.74 and three larger), on the training seeds 1-3 of lab and street (mean point AA
against the transient truth); held back: seeds 11-13 of lab, street and hall.

    PYTHONPATH=. python experiments/compare_3d_map_labels.py
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from dynslam_jax import Params, peers
from dynslam_jax.batch import cloud_point_labels, read_cloud_log
from dynslam_jax.peers import dufomap_available
from dynslam_jax.pipeline import classify_cloud_log, cloud_map_pass, refine_cloud_poses
from compare_3d import Case, HELD, TRAIN, scores  # noqa: E402 (experiments/ is on the path)
from provenance import provenance  # noqa: E402

RESULTS = Path(__file__).parent / "results"
THRESHOLDS = [0.738469, 1.0, 1.5, 2.0]  # companions; the motion field's weight (2.13) must stay above it
ABLATIONS = {
    "long-horizon evidence thresholded alone (map_motion_weight=0, map_smooth_weight=0)":
        dict(map_motion_weight=0.0, map_smooth_weight=0.0),
    "without the motion field (map_motion_weight=0)": dict(map_motion_weight=0.0),
    "without the coherence (map_smooth_weight=0)": dict(map_smooth_weight=0.0),
}


class Scene:
    """A case classified once (window labels, refined poses); map passes on demand."""

    def __init__(self, case: Case, params: Params):
        self.case = case
        self.read = read_cloud_log(case.path, params)
        self.window = classify_cloud_log(self.read.log, params.replace(map_labels=False)).labels
        self.log = dataclasses.replace(self.read.log, poses=refine_cloud_poses(self.read.log, params))
        self.margin = params.point_label_margin_m

    def points(self, labels: np.ndarray) -> np.ndarray:
        return np.concatenate(cloud_point_labels(self.read, labels, margin_m=self.margin))

    def score(self, labels: np.ndarray) -> dict:
        return scores(self.points(labels), self.case.transient, self.case.surface)

    def map_labels(self, params: Params) -> tuple[np.ndarray, float]:
        t0 = time.perf_counter()
        out = cloud_map_pass(self.log, self.window, params)
        return out, time.perf_counter() - t0


def fmt(s: dict) -> str:
    return f"{s['SA']:.3f} / {s['DA']:.3f} / **{s['AA']:.3f}**"


def main() -> None:
    t0 = time.perf_counter()
    base = Params.clouds(map_labels=True)
    lines = ["# 3D map labels beside the window labels and DUFOMap", "",
             "`PYTHONPATH=. python experiments/compare_3d_map_labels.py`; 100 scans a scene, 16 rings, odometry poses; "
             "point SA / DA / AA against the transient truth (not a permanent part of the world).", ""]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        train = [Scene(Case(f, s, tmp), base) for f, s in TRAIN]
        lines += ["## Start threshold on the training seeds (lab and street 1-3)", "",
                  "| map_threshold | training AA vs transient |", "|---|---|"]
        table = []
        for thr in THRESHOLDS:
            p = base.replace(map_threshold=thr)
            aa = float(np.mean([sc.score(sc.map_labels(p)[0])["AA"] for sc in train]))
            table.append((thr, aa))
            lines.append(f"| {thr} | {aa:.4f} |")
            print(lines[-1], flush=True)
        window_aa = float(np.mean([sc.score(sc.window)["AA"] for sc in train]))
        lines += [f"| (window labels alone) | {window_aa:.4f} |", ""]
        chosen = base.replace(map_threshold=max(table, key=lambda r: r[1])[0])
        lines += [f"Chosen: map_threshold = {chosen.map_threshold}", ""]
        del train
        header = "| scene | window labels SA / DA / AA | map labels SA / DA / AA | map pass s | DUFOMap SA / DA / AA |"
        lines += ["## Held back (seeds 11-13; hall never used for choosing)", "", header, "|---|---|---|---|---|"]
        agg = {"window": [], "map": [], "dufo": [], **{k: [] for k in ABLATIONS}}
        held = [Scene(Case(f, s, tmp), chosen) for f, s in HELD]
        held[0].map_labels(chosen)  # compiled outside the timing
        for sc in held:
            ml, secs = sc.map_labels(chosen)
            w, m = sc.score(sc.window), sc.score(ml)
            agg["window"].append(w), agg["map"].append(m)
            row = [sc.case.name, fmt(w), fmt(m), f"{secs:.1f}"]
            if dufomap_available():
                du = scores(np.concatenate(peers.dufomap_cloud_labels(sc.case.scene.clouds, sc.case.scene.odom)),
                            sc.case.transient, sc.case.surface)
                agg["dufo"].append(du)
                row.append(fmt(du))
            else:
                row.append("(not installed)")
            for name, change in ABLATIONS.items():
                agg[name].append(sc.score(sc.map_labels(chosen.replace(**change))[0]))
            lines.append("| " + " | ".join(row) + " |")
            print(lines[-1], flush=True)
        mean = {k: float(np.mean([r["AA"] for r in v])) for k, v in agg.items() if v}
        lines += ["", "## Mean held-back AA against the transient truth", "", "| method | AA |", "|---|---|",
                  f"| map labels (chosen) | {mean['map']:.4f} |", f"| window labels alone | {mean['window']:.4f} |"]
        lines += [f"| {k} | {mean[k]:.4f} |" for k in ABLATIONS]
        if "dufo" in mean:
            lines.append(f"| DUFOMap, same clouds and odometry poses | {mean['dufo']:.4f} |")
        lines += ["", f"Total {time.perf_counter() - t0:.0f} s."]
    (RESULTS / "compare_3d_map_labels.md").write_text("\n".join(lines) + "\n\n" + provenance() + "\n")
    print("\n".join(lines[-12:]))


if __name__ == "__main__":
    main()

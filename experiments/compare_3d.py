"""3D LiDAR: per-point accuracy, surfaces and speed on ring-lidar scenes, beside DUFOMap.

Scenes from ``dynslam_jax.sim.lidar3d`` (a VLP-16-like sensor: 16 rings, 0.4 degree azimuth,
10 Hz, sigma 2 cm, 0.7 m up), written as MCAP (PointCloud2 on /points, drifting odometry on
/odom: 2 % scale, 0.01 rad/m yaw) and read back as a user's file would be. Families: ``lab``
and ``street`` (training seeds 1-3: the cloud preset is chosen on them), ``hall`` (a layout
never used for choosing: held back whole), and held-back seeds 11-13 of every family.

For every scene: point SA / DA / AA against the motion truth (every input point, its label
from the players', ``cloud_point_labels``), the dynamic share of floor, ceiling and wall points, and the time from
file to per-point labels (warm: compiled on the first scene). DUFOMap gets the same clouds and
the same odometry poses; its labels are scored against the motion truth and against the
transient truth (its own meaning: what is not a permanent part of the world).

    PYTHONPATH=. python experiments/compare_3d.py            # grid on training seeds, then held back
    PYTHONPATH=. python experiments/compare_3d.py --no-grid  # the shipped Params.clouds() only
"""

from __future__ import annotations

import argparse
import itertools
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from dynslam_jax import Params
from dynslam_jax.batch import cloud_point_labels, read_cloud_log
from dynslam_jax.metrics import score
from dynslam_jax import peers
from dynslam_jax.peers import dufomap_available
from dynslam_jax.pipeline import classify_cloud_log
from dynslam_jax.sim.lidar3d import SURFACES, ring_scene, write_ring_scene_mcap
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

RESULTS = Path(__file__).parent / "results"
N_SCANS = 100
POSES = "odom"  # the drifting odometry; "true" for the true poses (a diagnostic)
TRAIN = [(f, s) for f in ("lab", "street") for s in (1, 2, 3)]
HELD = [(f, s) for f in ("lab", "street", "hall") for s in (11, 12, 13)]
# The sixth stage of the choice. The first (window 10/20, delta0 0.05/0.1, start threshold 2/3,
# coherence radius 0.1/0.3 m; results/compare_3d_stage1.md) put its best at the edges of its
# grid; the second (window 20/30, delta0 0.03/0.05, threshold 1.5/2, voxel or point players;
# results/compare_3d_stage2.md) chose window 30, delta0 0.03, threshold 2, voxel players; the
# third (how delta grows with the distance travelled and the range; results/compare_3d_stage3.md)
# kept the 2D defaults for both; the fourth (results/compare_3d_stage4.md) took a quarter of the
# paper's pairwise weight (the 2D one spread movers' labels over floors and walls). The fifth
# (results/compare_3d_stage5b.md; its first run, before points on level planes kept their
# nearest player's label, results/compare_3d_stage5.md) was over the players and how their
# labels reach the points: voxel medoids, not centroids (a centroid where a floor meets a wall
# or a parked car floats off both, and every companion reads the gap as motion), and a margin
# of 0.5 m by which a dynamic player may be farther than the nearest static one and still give
# a point its label (sparse players: a walker's points are often nearer a floor player than one
# of the walker's own; points on level planes keep their nearest player's label). This one is
# over the range beyond which a point is not read (the 2D cut, 80 m, is the logs' no-return
# reading; a cloud's points are returns, and on the training street scenes the facades beyond
# 80 m were left unlabelled: 0.9 % of street-2's wall points) with the margin again. The margin
# is applied after classification, so the grid classifies once per range. Chosen: the best
# training AA among the points with at most 1 % of the floor, ceiling and wall points dynamic on
# the training seeds (the target for surfaces), else the best AA.
GRID = {
    "max_range_m": [80.0, 250.0],
    "point_label_margin_m": [0.3, 0.5, 0.7],
}
FIXED = {"window": 30, "delta0_m": 0.03, "init_threshold": 2.0, "smooth_radius_m": 0.3,
         "delta_per_m": 0.01, "delta_per_range": 0.001761, "pair_weight": 0.0064, "cloud_sampling": "medoid"}
SURFACE_LIMIT = 0.01  # the most floor, ceiling and wall points a chosen point may label dynamic (training)
SURF = {name: i for i, name in enumerate(SURFACES)}


def scores(labels: np.ndarray, truth: np.ndarray, surface: np.ndarray) -> dict:
    """SA, DA and AA (the project's: the geometric mean of SA and DA, as the dynamic-point
    benchmark has it; :func:`dynslam_jax.metrics.score`) of per-point labels, and the dynamic
    share of the floor, ceiling and wall points."""
    s = score(truth[None], labels[None])
    out = {"SA": s.sa, "DA": s.da, "AA": s.aa}
    for name in ("floor", "ceiling", "wall"):
        m = surface == SURF[name]
        out[f"{name}_dyn"] = float((labels[m] != 0).mean()) if m.any() else float("nan")
    return out


class Case:
    def __init__(self, family: str, seed: int, tmp: Path):
        self.name = f"{family}-{seed}"
        self.scene = ring_scene(family, seed, n_scans=N_SCANS)
        self.path = tmp / f"{self.name}.mcap"
        write_ring_scene_mcap(self.scene, self.path, poses=POSES)
        self.truth = np.concatenate(self.scene.truth)
        self.transient = np.concatenate(self.scene.transient)
        self.surface = np.concatenate(self.scene.surface)
        self._read, self._key, self._players = None, None, {}

    def ours(self, params: Params, *, cached: bool = False, level_planes: bool = True, level_players: bool = True
             ) -> tuple[np.ndarray, float]:
        """Per-point labels and the seconds from the file to them (the file is read again
        where the reading parameters differ from the last read's). ``cached``: reuse the
        players' labels of an earlier call whose parameters differ only in the point labels'
        margin (the grid's; the seconds are then not the whole path's). ``level_planes``: points
        on level planes keep the nearest level player's label (False: the margin there too);
        ``level_players`` False: their nearest player's."""
        t0 = time.perf_counter()
        key = (params.association, params.cloud_sampling, params.cloud_players, params.max_range_m)
        if self._read is None or self._key != key:
            self._read, self._key = read_cloud_log(self.path, params), key
        solve = params.replace(point_label_margin_m=0.0)
        if not (cached and solve in self._players):
            self._players = {solve: classify_cloud_log(self._read.log, params).labels}
        labels = np.concatenate(cloud_point_labels(self._read, self._players[solve],
                                                   margin_m=params.point_label_margin_m, level_planes=level_planes,
                                                   level_players=level_players))
        return labels, time.perf_counter() - t0


def mean_aa(rows: list[dict]) -> float:
    return float(np.mean([r["AA"] for r in rows]))


def surfaces_dynamic(rows: list[dict]) -> float:
    """The largest of the mean floor, ceiling and wall dynamic shares over ``rows``."""
    return float(max(np.nanmean([r[f"{s}_dyn"] for r in rows]) for s in ("floor", "ceiling", "wall")))


def grid(cases: list[Case]) -> tuple[Params, list]:
    table = []
    # the margin varies fastest: each sampling's classification is reused across its margins
    for values in itertools.product(*GRID.values()):
        p = Params.clouds(**FIXED, **dict(zip(GRID, values)))
        rows = [scores(c.ours(p, cached=True)[0], c.truth, c.surface) for c in cases]
        table.append((dict(zip(GRID, values)), mean_aa(rows), surfaces_dynamic(rows)))
        print(f"  {table[-1][0]}: training mean AA {table[-1][1]:.4f}, surfaces dynamic {table[-1][2]:.4f}", flush=True)
    ok = [r for r in table if r[2] <= SURFACE_LIMIT] or table
    best = max(ok, key=lambda r: r[1])
    return Params.clouds(**FIXED, **best[0]), table


def fmt(x: float) -> str:
    return "" if x != x else f"{x:.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--no-grid", action="store_true", help="score the shipped Params.clouds() only")
    ap.add_argument("--out", type=Path, default=RESULTS / "compare_3d.md")
    args = ap.parse_args()
    lines = ["# 3D ring-lidar scenes: dynslam-jax beside DUFOMap", "",
             f"`PYTHONPATH=. python experiments/compare_3d.py{' --no-grid' if args.no_grid else ''}`; "
             f"{N_SCANS} scans a scene, 16 rings x 900 azimuths, odometry poses (2 % scale, 0.01 rad/m yaw drift).", ""]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        t0 = time.perf_counter()
        train = [Case(f, s, tmp) for f, s in TRAIN]
        held = [Case(f, s, tmp) for f, s in HELD]
        print(f"scenes generated in {time.perf_counter() - t0:.0f} s", flush=True)
        if args.no_grid:
            params = Params.clouds()
        else:
            print("grid on training seeds (lab, street 1-3):", flush=True)
            params, table = grid(train)
            lines += ["## Grid on training seeds (mean point AA over lab and street seeds 1-3)", "",
                      "| " + " | ".join(GRID) + " | training AA | floor / ceiling / wall dynamic, largest |",
                      "|" + "---|" * (len(GRID) + 2)]
            lines += ["| " + " | ".join(str(v[k]) for k in GRID) + f" | {aa:.4f} | {sd:.4f} |" for v, aa, sd in table]
            chosen = {k: getattr(params, k) for k in (*GRID, *FIXED)}
            lines += ["", f"Chosen: `{json.dumps(chosen)}`", ""]
            (RESULTS / "clouds_preset.json").write_text(json.dumps(chosen, indent=1) + "\n")
        # warm-up (compilation) on the first held-back scene's shapes
        held[0].ours(params)
        header = ("| scene | ours SA | DA | AA | floor / ceiling / wall dynamic | scans/s | DUFOMap SA | DA | AA | "
                  "AA vs transient | floor / ceiling / wall dynamic | scans/s |")
        lines += ["## Held back (seeds 11-13; hall never used for choosing)", "", header, "|" + "---|" * 12]
        agg = {"ours": [], "dufo": []}
        for c in held:
            c._read = None  # time the whole path from the file
            lab, secs = c.ours(params)
            ours = scores(lab, c.truth, c.surface)
            row = [c.name, fmt(ours["SA"]), fmt(ours["DA"]), fmt(ours["AA"]),
                   " / ".join(fmt(ours[f"{s}_dyn"]) for s in ("floor", "ceiling", "wall")), f"{N_SCANS / secs:.1f}"]
            agg["ours"].append(ours)
            if dufomap_available():
                t1 = time.perf_counter()
                dl = np.concatenate(peers.dufomap_cloud_labels(c.scene.clouds, c.scene.odom))
                dsecs = time.perf_counter() - t1
                du = scores(dl, c.truth, c.surface)
                du_t = scores(dl, c.transient, c.surface)
                agg["dufo"].append(du)
                row += [fmt(du["SA"]), fmt(du["DA"]), fmt(du["AA"]), fmt(du_t["AA"]),
                        " / ".join(fmt(du[f"{s}_dyn"]) for s in ("floor", "ceiling", "wall")), f"{N_SCANS / dsecs:.1f}"]
            else:
                row += ["(not installed)"] + [""] * 5
            lines.append("| " + " | ".join(row) + " |")
            print(lines[-1], flush=True)
        # each component earns its place: the chosen parameters with one part removed
        ablations = {
            "voxel centroids as players (cloud_sampling='voxel')": dict(cloud_sampling="voxel"),
            "the 2D range cut (max_range_m=80)": dict(max_range_m=80.0),
            "nearest player's label for every point (point_label_margin_m=0)": dict(point_label_margin_m=0.0),
            "the margin on floors and ceilings too (cloud_point_labels level_planes=False)": "level_planes",
            "floor and ceiling points keep their nearest player's label, not the nearest level player's "
            "(level_players=False)": "level_players",
            "point-to-point (association='nearest')": dict(association="nearest"),
            "no scan-to-scan alignment (pose_refinement='odometry')": dict(pose_refinement="odometry"),
            "no energy (solver='threshold': the start labels)": dict(solver="threshold"),
            "no pairwise term (pair_weight=0)": dict(pair_weight=0.0),
            "no coherence (smooth_weight=0)": dict(smooth_weight=0.0),
        }
        lines += ["", "## Ablations (held back, mean point AA; floor / wall dynamic share)", "",
                  "| variant | AA | floor dynamic | wall dynamic |", "|---|---|---|---|"]
        lines.append(f"| chosen | {mean_aa(agg['ours']):.4f} | {np.nanmean([r['floor_dyn'] for r in agg['ours']]):.4f} | "
                     f"{np.nanmean([r['wall_dyn'] for r in agg['ours']]):.4f} |")
        for name, change in ablations.items():
            p = params if isinstance(change, str) else params.replace(**change)
            rows = []
            for c in held:
                c._read = None  # the association decides what is read (candidates or range images)
                labels = c.ours(p, level_planes=change != "level_planes", level_players=change != "level_players")[0]
                rows.append(scores(labels, c.truth, c.surface))
            lines.append(f"| {name} | {mean_aa(rows):.4f} | {np.nanmean([r['floor_dyn'] for r in rows]):.4f} | "
                         f"{np.nanmean([r['wall_dyn'] for r in rows]):.4f} |")
            print(lines[-1], flush=True)
        lines += ["", f"Mean held-back AA: ours {mean_aa(agg['ours']):.4f}"
                  + (f", DUFOMap {mean_aa(agg['dufo']):.4f}" if agg["dufo"] else ""),
                  f"Parameters: `{json.dumps({k: getattr(params, k) for k in (*GRID, *FIXED)})}` (rest: Params.clouds())",
                  f"Total {time.perf_counter() - t0:.0f} s."]
    args.out.write_text("\n".join(lines) + "\n\n" + provenance() + "\n")
    print("\n".join(lines[-3:]))


if __name__ == "__main__":
    main()

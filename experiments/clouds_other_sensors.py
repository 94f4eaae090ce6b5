"""The cloud preset on sensors it was not chosen on: 32- and 64-ring lidars (the preset was
chosen on 16 rings), held-back seed 11 of lab and street, 60 scans, odometry poses; the fifth
grid stage's players and point labels (voxel medoids, 0.5 m margin: the defaults) beside the
fourth's (voxel centroids, each point its nearest player's label).

    PYTHONPATH=. python experiments/clouds_other_sensors.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from dynslam_jax import Params
from dynslam_jax.batch import cloud_point_labels, read_cloud_log
from dynslam_jax.pipeline import classify_cloud_log
from dynslam_jax.sim.lidar3d import ring_scene, write_ring_scene_mcap
from compare_3d import scores  # noqa: E402 (experiments/ is on the path)
from provenance import provenance  # noqa: E402

RESULTS = Path(__file__).parent / "results"
CONFIGS = {
    "defaults (voxel medoids, 0.5 m margin)": Params.clouds(),
    "fourth stage (voxel centroids, nearest player's label)": Params.clouds(cloud_sampling="voxel", point_label_margin_m=0.0),
}


def main() -> None:
    t0 = time.perf_counter()
    lines = ["# The cloud preset on 32- and 64-ring sensors", "", "`PYTHONPATH=. python experiments/clouds_other_sensors.py`; "
             "held-back seed 11, 60 scans, odometry poses (2 % scale, 0.01 rad/m yaw drift); point SA / DA / AA against the "
             "motion truth, floor and wall points dynamic.", "",
             "| rings | scene | players and point labels | SA | DA | AA | floor dynamic | wall dynamic |", "|---|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as d:
        for rings in (32, 64):
            for family in ("lab", "street"):
                scene = ring_scene(family, 11, n_scans=60, rings=rings)
                path = Path(d) / f"{family}{rings}.mcap"
                write_ring_scene_mcap(scene, path, poses="odom")
                truth, surface = np.concatenate(scene.truth), np.concatenate(scene.surface)
                for name, params in CONFIGS.items():
                    read = read_cloud_log(path, params)
                    res = classify_cloud_log(read.log, params)
                    lab = np.concatenate(cloud_point_labels(read, res.labels, margin_m=params.point_label_margin_m))
                    s = scores(lab, truth, surface)
                    lines.append(f"| {rings} | {family}-11 | {name} | {s['SA']:.3f} | {s['DA']:.3f} | {s['AA']:.3f} | "
                                 f"{s['floor_dyn']:.3f} | {s['wall_dyn']:.3f} |")
                    print(lines[-1], flush=True)
    lines += ["", f"Total {time.perf_counter() - t0:.0f} s."]
    (RESULTS / "clouds_other_sensors.md").write_text("\n".join(lines) + "\n\n" + provenance() + "\n")


if __name__ == "__main__":
    main()

"""Speed of 3D classification from file to per-point labels, by ring count, beside DUFOMap.

A generated lab scene (sim.lidar3d, seed 11, 100 scans at 10 Hz, drifting odometry in the
file) for a 16-, 32- and 64-ring sensor. For each: the stages of ``dynslam classify lab.mcap``
(reading and decoding the MCAP, downsampling to players, range images, scan-to-scan
alignment, the windows, per-point labels), each timed warm (a first run compiles), scans per
second end to end, and DUFOMap fed the same clouds and poses (its own integration and
segmentation, single thread and all threads).

    PYTHONPATH=. python experiments/bench_clouds.py
    PYTHONPATH=. python experiments/bench_clouds.py --rings 16 --scans 50
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np


def bench(rings: int, n_scans: int, tmp: Path) -> dict:
    from dynslam_jax import Params
    from dynslam_jax.batch import cloud_point_labels
    from dynslam_jax.clouds import cloud_log
    from dynslam_jax.io import open_recording
    from dynslam_jax.io.ros_read import CloudRead, read_clouds
    from dynslam_jax.peers import dufomap_available, dufomap_cloud_labels
    from dynslam_jax.pipeline import classify_cloud_log, refine_cloud_poses
    from dynslam_jax.sim.lidar3d import ring_scene, write_ring_scene_mcap

    scene = ring_scene("lab", 11, n_scans=n_scans, rings=rings)
    path = tmp / f"lab{rings}.mcap"
    write_ring_scene_mcap(scene, path, poses="odom")
    params = Params.clouds()
    out = {"rings": rings, "points_per_scan": float(np.mean([len(c) for c in scene.clouds]))}
    for rep in range(2):  # the first run compiles; the second is reported
        t = {}
        t0 = time.perf_counter()
        with open_recording(path) as src:
            msgs = read_clouds(src, max_range_m=params.max_range_m, min_range_m=params.min_range_m)
        t["decode"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        log = cloud_log(msgs, n_players=params.cloud_players, match_factor=0, images=False,
                        sampling=params.cloud_sampling)
        t["players"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        log = cloud_log(msgs, n_players=params.cloud_players, match_factor=0, images=True,
                        sampling=params.cloud_sampling)
        t["range images"] = time.perf_counter() - t0 - t["players"]
        t0 = time.perf_counter()
        refine_cloud_poses(log, params)
        t["alignment"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = classify_cloud_log(log, params)  # includes its own alignment
        t["windows"] = time.perf_counter() - t0 - t["alignment"]
        read = CloudRead(log=log, topic=msgs.topic, ordinals=msgs.ordinals, frame_id=msgs.frame_id,
                         clouds=msgs.clouds, kept=msgs.kept)
        t0 = time.perf_counter()
        cloud_point_labels(read, res.labels, margin_m=params.point_label_margin_m)
        t["point labels"] = time.perf_counter() - t0
    out["stages_s"] = t
    out["total_s"] = sum(t.values())
    out["scans_per_s"] = n_scans / out["total_s"]
    if dufomap_available():
        for threads in (1, os.cpu_count() or 1):
            t0 = time.perf_counter()
            dufomap_cloud_labels(scene.clouds, scene.odom, num_threads=threads)
            out[f"dufomap_{threads}t_scans_per_s"] = n_scans / (time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rings", type=int, nargs="+", default=[16, 32, 64])
    ap.add_argument("--scans", type=int, default=100)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        rows = [bench(r, args.scans, Path(d)) for r in args.rings]
    stages = list(rows[0]["stages_s"])
    print(f"{args.scans} scans, lab seed 11, Params.clouds(); per-stage seconds (warm), {os.cpu_count()} cores")
    print("| rings | points/scan | " + " | ".join(stages) + " | total s | scans/s | DUFOMap scans/s (1 thread / all) |")
    print("|" + "---|" * (len(stages) + 5))
    for r in rows:
        d = [v for k, v in r.items() if k.startswith("dufomap_")]
        print(f"| {r['rings']} | {r['points_per_scan']:.0f} | " + " | ".join(f"{r['stages_s'][s]:.2f}" for s in stages)
              + f" | {r['total_s']:.2f} | {r['scans_per_s']:.1f} | " + " / ".join(f"{x:.1f}" for x in d) + " |")


if __name__ == "__main__":
    main()

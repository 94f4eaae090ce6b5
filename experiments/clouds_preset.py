"""How Params.clouds() was chosen: a small grid on generated 3D lidar scenes.

The shipped defaults were tuned on 2D scans. Voxel-downsampled clouds match less tightly and
their movers travel farther than the 2D gate across a window, so the cloud preset changes
three numbers: gate_radius_m, delta0_m and init_threshold. This script scores a grid of them
on box_scene_3d training seeds 0-2 (the mean AA of the players), picks the best, and reports
it on held-back seeds 3-4 (other sensor and box speeds) beside the 2D defaults.

    PYTHONPATH=. python experiments/clouds_preset.py
"""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from dynslam_jax import Params
from dynslam_jax.batch import read_cloud_log
from dynslam_jax.io.mcap import write_mcap_clouds
from dynslam_jax.pipeline import classify_cloud_log
from dynslam_jax.sim.scene3d import box_scene_3d

TRAIN = [(0, 1.0, 2.0), (1, 0.5, 2.0), (2, 1.0, 1.0)]  # (seed, sensor m/s, box m/s)
HELD_BACK = [(3, 0.7, 1.5), (4, 1.2, 2.5)]
GRID = {"gate_radius_m": [0.6, 1.0], "delta0_m": [0.1, 0.2], "init_threshold": [1.0, 2.0, 3.7]}


def scene(seed: int, sensor: float, box: float, tmp: Path):
    sc = box_scene_3d(n_scans=8, seed=seed, sensor_speed_mps=sensor, box_speed_mps=box)
    path = tmp / f"box{seed}.mcap"
    write_mcap_clouds(sc.clouds, sc.stamps, path)  # no odometry: KISS-ICP poses
    log = read_cloud_log(path, Params(cloud_players=512, icp_voxel_m=0.3)).log
    pts, ok = log.players()
    truth = np.concatenate([np.where(ok[k], sc.truth[k][cKDTree(sc.clouds[k]).query(pts[k])[1]], -1)
                            for k in range(log.n_scans)])
    return log, truth


def accuracy(scenes, params: Params) -> list[tuple[float, float]]:
    out = []
    for log, truth in scenes:
        lab = classify_cloud_log(log, params).labels.ravel()
        out.append((float((lab[truth == 0] == 0).mean()), float((lab[truth == 1] == 1).mean())))
    return out


def _row(name: str, res) -> str:
    aa = np.mean([(sa + da) / 2 for sa, da in res])
    return f"| {name} | " + " | ".join(f"{sa:.3f} / {da:.3f}" for sa, da in res) + f" | {aa:.3f} |"


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        train = [scene(*s, Path(d)) for s in TRAIN]
        held = [scene(*s, Path(d)) for s in HELD_BACK]
        print("training seeds 0-2, SA / DA per seed, mean AA")
        best = None
        for values in itertools.product(*GRID.values()):
            kw = dict(zip(GRID, values))
            if kw["gate_radius_m"] / kw["delta0_m"] <= kw["init_threshold"]:
                continue  # no displacement can reach the threshold (Params refuses it)
            res = accuracy(train, Params(window=4, **kw))
            aa = np.mean([(sa + da) / 2 for sa, da in res])
            print(_row(", ".join(f"{k}={v}" for k, v in kw.items()), res))
            if best is None or aa > best[0]:
                best = (aa, kw)
        print(f"\nchosen on training seeds: {best[1]} (mean AA {best[0]:.3f}); Params.clouds() holds "
              f"{ {k: getattr(Params.clouds(), k) for k in GRID} }")
        print("\nheld-back seeds 3-4, SA / DA per seed, mean AA")
        print(_row("Params.clouds()", accuracy(held, Params.clouds(window=4))))
        print(_row("2D defaults", accuracy(held, Params(window=4))))


if __name__ == "__main__":
    main()

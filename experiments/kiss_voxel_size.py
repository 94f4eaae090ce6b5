"""KISS-ICP's voxel size on 2D scans: ATE of the KISS-ICP backend on the first demo scene of
experiments/mapping_with_and_without_filtering.py (150 scans, odometry drifting 0.05 per
metre) for a few ``kiss_voxel_size_m``, with every return, the beams the defaults call static
and the truly static beams. Usage:

    PYTHONPATH=. python experiments/kiss_voxel_size.py
"""

from __future__ import annotations

from dynslam_jax import Params
from dynslam_jax.mapping import kiss_icp_odometry, trajectory_errors
from dynslam_jax.pipeline import classify_log
from dynslam_jax.sim import demo_scene

VOXELS_M = (1.0, 0.5, 0.1, 0.05)


def main() -> None:
    scene = demo_scene(n_scans=150, odom_noise=0.05, seed=1)
    t, truth = scene.log.stamps, scene.true_poses
    labels = classify_log(scene.log, Params()).labels
    beams = {"every return": scene.log.valid, "static (classified)": (labels == 0) & scene.log.valid,
             "static (truth)": scene.truth == 0}
    odom = trajectory_errors(t, truth, t, scene.log.laser_poses).ate_m["rmse"]
    print(f"demo, person 1.0 m/s, seed 1: wheel odometry ATE rmse {odom:.4f} m")
    print("| kiss_voxel_size_m | " + " | ".join(f"ATE rmse [m], {name}" for name in beams) + " |")
    print("|---:|" + "---:|" * len(beams))
    for voxel in VOXELS_M:
        params = Params(kiss_voxel_size_m=voxel)
        ates = [trajectory_errors(t, truth, t, kiss_icp_odometry(scene.log, use, params).poses).ate_m["rmse"]
                for use in beams.values()]
        print(f"| {voxel:g} | " + " | ".join(f"{a:.4f}" for a in ates) + " |")


if __name__ == "__main__":
    main()

"""CPU against the accelerator in one run: the figures of docs/speed.md on a GPU.

For every workload it runs the same code on the CPU and, if JAX sees one, on the first
accelerator (each with ``jax.default_device`` and ``devices=1``), and prints wall seconds, the
first (compiling) call apart from the steady ones, and how many labels agree between the two:

1. robotdata1 (713 scans): the defaults and ``Params.paper()``, end to end (``classify_log``);
2. a generated 20,000-scan log (an office scene tiled back and forth, as in bench_scale.py),
   defaults;
3. a sweep of 64 parameter sets (8 x 8: delta0_m x init_threshold) over robotdata1 in one
   compiled program (``classify_log_sweep``), defaults;
4. 3D windows of 1,024 and 4,096 players (a generated lidar scene, 10 scans, t = 5).

Without an accelerator it says so and prints the CPU figures. It is sized for under 3 minutes
on one GPU with 16 CPU cores (``--quick`` halves the long workloads). Usage:

    python experiments/bench_device.py [--log ../shared/data/robotdata1.log] [--quick]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))


def _timed(fn, repeats: int) -> tuple[object, float, float]:
    """(result, first-call seconds, best steady seconds; nan without repeats)."""
    t0 = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t0
    steady = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        steady.append(time.perf_counter() - t0)
    return out, first, min(steady) if steady else float("nan")


def _cloud_log(players: int, scans: int = 10):
    from dynslam_jax import CloudLog
    from dynslam_jax.clouds import scan_points
    from dynslam_jax.sim import box_scene_3d

    scene = box_scene_3d(n_scans=scans, sensor_speed_mps=1.0, azimuths=1024)
    pts, valid = zip(*(scan_points(c, players, 4, seed=k) for k, c in enumerate(scene.clouds)))
    return CloudLog(np.stack(pts), np.stack(valid), scene.poses, scene.stamps, players, "true")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", type=Path, default=None,
                    help="robotdata1.log (default: in $DYNSLAM_DATA, else in a shared/data folder above)")
    ap.add_argument("--quick", action="store_true", help="10,000 scans instead of 20,000; a 4 x 4 sweep")
    args = ap.parse_args()
    if args.log is None:
        from dynslam_jax.landscape import find_data

        args.log = find_data("robotdata1.log", ROOT)

    import jax

    from bench_scale import tiled_log
    from dynslam_jax import Params, classify_cloud_log, classify_log, read_log
    from dynslam_jax.pipeline import classify_log_sweep
    from dynslam_jax.sweep import grid_numeric, parse_grid

    t_start = time.perf_counter()
    cpu = jax.devices("cpu")[0]
    accel = next((d for d in jax.devices() if d.platform != "cpu"), None)
    targets = [("cpu", cpu)] + ([(accel.platform, accel)] if accel is not None else [])
    print(f"JAX {jax.__version__}; CPU: {cpu}; accelerator: "
          + (f"{accel.device_kind} ({accel})" if accel is not None else
             "none -- JAX sees no accelerator, so only the CPU figures follow"))

    log = read_log(args.log)
    long_scans = 10_000 if args.quick else 20_000
    long_log = tiled_log(long_scans)
    defaults, paper = Params(devices=1), Params.paper(devices=1)
    n_grid = 4 if args.quick else 8
    grid = parse_grid([f"delta0_m=0.02:0.2:{n_grid}", f"init_threshold=0.5:2.0:{n_grid}"], defaults)
    num = grid_numeric(defaults, grid)
    clouds = {p: _cloud_log(p) for p in (1024, 4096)}
    cloud_params = Params(window=5, delta0_m=0.2, devices=1)

    workloads = [
        (f"{args.log.name} ({log.n_scans} scans), defaults", lambda: classify_log(log, defaults).labels, 3),
        (f"{args.log.name}, paper-faithful", lambda: classify_log(log, paper).labels, 3),
        (f"generated log of {long_scans:,} scans, defaults", lambda: classify_log(long_log, defaults).labels, 0),
        (f"sweep of {len(grid.points())} parameter sets over {args.log.name}, defaults",
         lambda: classify_log_sweep(log, defaults, num).labels, 0),
    ] + [(f"3D, {p:,} players per window, 10 scans, t = 5", lambda c=c: classify_cloud_log(c, cloud_params).labels, 1)
         for p, c in clouds.items()]

    print(f"\n| workload | {' | '.join(f'{n} first s | {n} steady s' for n, _ in targets)} | labels agree |")
    print("|---|" + "---:|---:|" * len(targets) + "---:|")
    for name, fn, repeats in workloads:
        cells, labels = [], []
        for _, dev in targets:
            with jax.default_device(dev):
                out, first, steady = _timed(fn, repeats)
            labels.append(np.asarray(out))
            cells += [f"{first:.2f}", "-" if steady != steady else f"{steady:.3f}"]
        agree = f"{(labels[0] == labels[1]).mean():.5f}" if len(labels) > 1 else "-"
        print(f"| {name} | {' | '.join(cells)} | {agree} |", flush=True)
    print(f"\n(first = the first call in this process, with its compilation; steady = best of the later calls; "
          f"the long log and the sweep run once per device, after robotdata1 compiled their programs only "
          f"where the shapes agree.) Total {time.perf_counter() - t_start:.0f} s.")


if __name__ == "__main__":
    main()

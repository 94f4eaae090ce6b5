"""Mapping with and without the moving beams: trajectory errors, map quality, time per scan.

    PYTHONPATH=. python experiments/mapping_with_and_without_filtering.py [--data ../shared/data]

1. Synthetic scenes with ground truth (``SCENES``: a list of (name, constructor) pairs; each
   constructor returns a dynslam_jax.sim Scene, so new scene families are one more line).
   For each: ATE and RPE of the wheel odometry, of numpy ICP and of KISS-ICP, each with every
   return, with the beams the classifier (``Params()``) calls static, and with the truly static
   beams (the upper bound of filtering).
2. The real logs: numpy ICP maps with every beam and with the static beams, side by side in
   experiments/figures/<log>_maps.png, with numbers that need no ground truth (share of observed
   cells neither free nor occupied, share of hit cells that beams also passed through, mean
   ICP residual).
3. Time per scan of each backend (registration only; the grid is timed separately).

Prints markdown tables (docs/mapping.md quotes them).
"""

from __future__ import annotations

import argparse
import time
from functools import partial
from pathlib import Path

import numpy as np

from dynslam_jax import Params, read_log
from dynslam_jax.mapping import BACKENDS, beam_use, map_quality, occupancy_grid, registration_mask, trajectory_errors
from dynslam_jax.mapping.writers import write_comparison_png
from dynslam_jax.pipeline import classify_log
from dynslam_jax.sim import SCENES as FAMILIES, demo_scene, make_scene

ROOT = Path(__file__).resolve().parent
FIGURES = ROOT / "figures"

#: (name, constructor) of every synthetic scene. demo_scene is one person crossing ahead of the
#: robot (keeping pace with it along x); the wheel odometry drifts by ``odom_noise`` per metre.
SCENES = [
    ("demo, person 1.0 m/s, seed 1", partial(demo_scene, n_scans=150, odom_noise=0.05, seed=1)),
    ("demo, person 0.5 m/s, seed 2", partial(demo_scene, n_scans=150, odom_noise=0.05, seed=2, person_speed_mps=0.5)),
    ("demo, person 1.5 m/s, seed 3", partial(demo_scene, n_scans=150, odom_noise=0.08, seed=3, person_speed_mps=1.5)),
] + [
    # every simulator family with movers, on a held-back seed
    (f"{name}, seed 11", partial(make_scene, name, 11)) for name in FAMILIES if name != "corridor"
]


def _errors(scene, poses):
    t = scene.log.stamps
    return trajectory_errors(t, scene.true_poses, t, poses)


def _timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


def synthetic(params: Params) -> list[dict]:
    rows = []
    for name, make in SCENES:
        scene = make()
        log = scene.log
        labels, t_cls = _timed(lambda: classify_log(log, params).labels)
        odo = _errors(scene, log.laser_poses)
        rows.append(dict(scene=name, method="wheel odometry", beams="-", ate=odo.ate_m["rmse"],
                         rpe=odo.rpe_m["rmse"], rpe_deg=odo.rpe_deg["rmse"], ms=float("nan")))
        masks = [("every return", log.valid), ("static (classified)", registration_mask(log, labels, True)),
                 ("static (truth)", (scene.truth == 0) & log.valid)]
        for backend, fn in BACKENDS.items():
            for beams, use in masks:
                res, dt = _timed(fn, log, use, params)
                err = _errors(scene, res.poses)
                rows.append(dict(scene=name, method=backend, beams=beams, ate=err.ate_m["rmse"], rpe=err.rpe_m["rmse"],
                                 rpe_deg=err.rpe_deg["rmse"], ms=1e3 * dt / log.n_scans))
        dyn = int((scene.truth == 1).sum())
        print(f"# {name}: {log.n_scans} scans, {dyn} truly dynamic returns "
              f"({dyn / max(int((scene.truth >= 0).sum()), 1):.1%}), classified in {t_cls:.1f} s "
              f"({int((labels == 1).sum())} labelled dynamic)")
    return rows


def real(data: Path, params: Params) -> list[dict]:
    rows = []
    FIGURES.mkdir(parents=True, exist_ok=True)
    for name in ("robotdata1.log", "run_1.log"):
        path = data / name
        if not path.exists():
            print(f"# {path}: not found, skipped")
            continue
        log = read_log(path, max_range_m=params.max_range_m, min_range_m=params.min_range_m)
        labels = classify_log(log, params).labels
        grids, titles = [], []
        for filtered in (False, True):
            use = registration_mask(log, labels, filtered)
            times = {}
            for backend, fn in BACKENDS.items():
                res, dt = _timed(fn, log, use, params)
                times[backend] = 1e3 * dt / log.n_scans
                if backend == "numpy-icp":
                    icp = res
            grid, t_grid = _timed(occupancy_grid, icp.poses, log.ranges_m, log.beam_angles_rad,
                                  beam_use(log.ranges_m, log.valid, use, params), params)
            q = map_quality(grid)
            beams = "static" if filtered else "every return"
            rows.append(dict(log=name, beams=beams, uncertain=q["uncertain_share"], contested=q["contested_share"],
                             occupied=q["occupied_cells"], residual=float(np.nanmean(icp.residual_m)),
                             used=float(use.sum() / max(log.valid.sum(), 1)), ms_np=times["numpy-icp"],
                             ms_kiss=times["kiss-icp"], ms_grid=1e3 * t_grid / log.n_scans))
            grids.append(grid)
            titles.append(f"{name}: numpy ICP, {beams}\n{q['uncertain_share']:.1%} of observed cells uncertain, "
                          f"{q['contested_share']:.1%} of hit cells contested")
        write_comparison_png(FIGURES / f"{path.stem}_maps.png", grids, titles)
        print(f"# {name}: {log.n_scans} scans; {float((labels == 1).sum() / max(log.valid.sum(), 1)):.1%} of returns "
              f"labelled dynamic; figure {FIGURES / f'{path.stem}_maps.png'}")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=None,
                    help="directory of the real logs (default: $DYNSLAM_DATA, else a shared/data folder above)")
    args = ap.parse_args()
    if args.data is None:
        from dynslam_jax.landscape import find_data

        args.data = find_data("robotdata1.log", ROOT).parent
    params = Params()
    rows = synthetic(params)
    print("\n| scene | method | beams | ATE rmse [m] | RPE rmse [m] | RPE rmse [deg] | ms/scan |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: |")
    for r in rows:
        ms = "" if np.isnan(r["ms"]) else f"{r['ms']:.2f}"
        print(f"| {r['scene']} | {r['method']} | {r['beams']} | {r['ate']:.4f} | {r['rpe']:.4f} | {r['rpe_deg']:.3f} | {ms} |")
    rows = real(args.data, params)
    print("\n| log | beams | share of returns used | uncertain cells | contested hit cells | occupied cells "
          "| mean ICP residual [m] | numpy ICP ms/scan | KISS-ICP ms/scan | grid ms/scan |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r['log']} | {r['beams']} | {r['used']:.1%} | {r['uncertain']:.2%} | {r['contested']:.1%} | {r['occupied']} "
              f"| {r['residual']:.4f} | {r['ms_np']:.2f} | {r['ms_kiss']:.2f} | {r['ms_grid']:.2f} |")


if __name__ == "__main__":
    main()

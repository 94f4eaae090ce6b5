"""Why map labels miss what they miss: could any scan of the log have seen through the place?

    PYTHONPATH=. python experiments/map_label_misses.py                  # revisit and parking, seeds 11-13
    PYTHONPATH=. python experiments/map_label_misses.py --families revisit --seeds 11

For the families where the map labels fall short of AA 0.97 (``revisit``, ``parking``), on
held-back seeds, with the defaults: the beams the map truth calls not permanent are split into
those the map labels catch and those they miss, and up to ``--sample`` of each are tested on the
simulator's *true* geometry (true poses, the world and its movers at every scan's time): every
other scan of the log (every second one, more than 10 scans away, the beam's place inside its
field of view and within ``map_reach_m``) casts a ray at the beam's endpoint; the ray *sees
through* it when it reaches more than mu = ``map_through`` x (``map_delta0_m`` +
``map_delta_per_range`` x range) past it, the margin the map evidence itself asks for. A missed
beam that no scan sees through cannot be found by free-space evidence at that margin (the
target is out of the evidence's reach there); one that several scans see through is a miss of
the evidence rule or of the companions chosen, not of the sensor.

The truth geometry is the simulator's, so this is a diagnosis, never an input of the
classifier. Writes experiments/results/map_label_misses.md.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from dynslam_jax import Params, classify_log
from dynslam_jax.sim import make_scene, recording
from dynslam_jax.sim.world import cast_scene
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

RESULTS = Path(__file__).resolve().parent / "results" / "map_label_misses.md"
GAP = 10  # scans: a scan this close in time to the beam's own does not count (the same visit, the same instant)


def recorded_scene(family: str, seed: int):
    """make_scene's scene and the world and movers it was simulated with."""
    with recording() as built:
        scene = make_scene(family, seed)
    (world, movers), = built
    return scene, world, movers


def throughs(scene, world, movers, ks: np.ndarray, bs: np.ndarray, params: Params) -> np.ndarray:
    """(len(ks),) how many scans of the log see through endpoint (ks[i], bs[i]) on the true geometry."""
    log = scene.log
    pose = scene.true_poses[ks]
    ang = pose[:, 2] + log.beam_angles_rad[bs]
    pts = pose[:, :2] + log.ranges_m[ks, bs][:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    lo, hi = log.beam_angles_rad[0], log.beam_angles_rad[-1]
    span = (float(log.stamps.min()), float(log.stamps.max()))
    count = np.zeros(len(ks), np.int64)
    for j in range(0, log.n_scans, 2):
        q = scene.true_poses[j]
        d = pts - q[:2]
        rho = np.hypot(d[:, 0], d[:, 1])
        bearing = (np.arctan2(d[:, 1], d[:, 0]) - q[2] + np.pi) % (2 * np.pi) - np.pi
        ok = (bearing >= lo) & (bearing <= hi) & (rho < params.map_reach_m) & (np.abs(ks - j) > GAP)
        if not ok.any():
            continue
        dist = cast_scene(world, movers, q[None], np.array([log.stamps[j]]), bearing[ok], max_range_m=60.0,
                          log_span_s=span)[0][0]
        mu = params.map_through * (params.map_delta0_m + params.map_delta_per_range * rho[ok])
        count[np.nonzero(ok)[0]] += dist > rho[ok] + mu
    return count


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--families", default="revisit,parking")
    ap.add_argument("--seeds", default="11,12,13")
    ap.add_argument("--sample", type=int, default=400, help="beams tested per seed and group (random, seed 0)")
    args = ap.parse_args(argv)
    params = Params()
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    lines = ["Held-back seeds " + args.seeds + ", defaults, odometry poses. Non-permanent beams (map truth 1) the map "
             "labels miss or catch; of a random sample of each, the share that no other scan of the log sees "
             "through (on the true geometry, by the map evidence's margin) and the share that two or more do.", "",
             "| family | seed | non-permanent beams | missed | missed: no scan sees through | missed: 2+ scans see through "
             "| caught: no scan sees through |", "|---|---|---|---|---|---|---|"]
    for family in args.families.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            scene, world, movers = recorded_scene(family, seed)
            labels = classify_log(scene.log, params).map_labels
            truth = scene.map_truth
            shares = {}
            for name, mask in (("missed", (truth == 1) & (labels == 0)), ("caught", (truth == 1) & (labels == 1))):
                ks, bs = np.nonzero(mask)
                if len(ks) > args.sample:
                    pick = rng.choice(len(ks), args.sample, replace=False)
                    ks, bs = ks[pick], bs[pick]
                n = throughs(scene, world, movers, ks, bs, params) if len(ks) else np.zeros(0)
                shares[name] = (float(np.mean(n == 0)) if len(n) else float("nan"),
                                float(np.mean(n >= 2)) if len(n) else float("nan"))
            pos, miss = int((truth == 1).sum()), int(((truth == 1) & (labels == 0)).sum())
            lines.append(f"| {family} | {seed} | {pos} | {miss} ({miss / max(pos, 1):.1%}) | {shares['missed'][0]:.2f} "
                         f"| {shares['missed'][1]:.2f} | {shares['caught'][0]:.2f} |")
            print(lines[-1], flush=True)
    lines += ["", f"Total {time.perf_counter() - t0:.0f} s."]
    text = "\n".join(lines)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text("# map_label_misses\n\n`PYTHONPATH=. python experiments/map_label_misses.py`\n\n" + text
                       + "\n\n" + provenance() + "\n")
    print(text)


if __name__ == "__main__":
    main()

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

``--rules`` asks, for the sampled missed beams, which part of the evidence rule fails: for every
(missed beam, long-horizon companion) pair whose ray sees through the beam's place on the true
geometry (the same margin), the share the map evidence (:mod:`dynslam_jax.core.permanence`, on
the map poses and the measured ranges) finds observed (field of view, reach, not occluded), seen
past (the two bracketing beams reach mu beyond it), apart (no endpoint of the beams around it
within mu), facing (not grazing its surface), and so seen through, or instead hit. Meant for
the training seeds (``--seeds 1,2,3``): it is what a change of the rule would be chosen on.

The truth geometry is the simulator's, so this is a diagnosis, never an input of the
classifier. Writes experiments/results/map_label_misses.md (``--rules``:
map_label_misses_rules.md).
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
RULES = Path(__file__).resolve().parent / "results" / "map_label_misses_rules.md"
#: the parts of the evidence rule --rules reports, in order
RULE_PARTS = ("observed", "past", "apart", "facing", "through", "hit")
GAP = 10  # scans: a scan this close in time to the beam's own does not count (the same visit, the same instant)


def recorded_scene(family: str, seed: int):
    """make_scene's scene and the world and movers it was simulated with."""
    with recording() as built:
        scene = make_scene(family, seed)
    (world, movers), = built
    return scene, world, movers


def _true_endpoints(scene, ks: np.ndarray, bs: np.ndarray) -> np.ndarray:
    """(len(ks), 2) the endpoints (ks[i], bs[i]) in the world, on the true poses."""
    log = scene.log
    pose = scene.true_poses[ks]
    ang = pose[:, 2] + log.beam_angles_rad[bs]
    return pose[:, :2] + log.ranges_m[ks, bs][:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def _seen_through_by(scene, world, movers, pts: np.ndarray, ks: np.ndarray, j: int, params: Params) -> np.ndarray:
    """(len(pts),) bool: scan j's true ray at each endpoint pts[i] (of scan ks[i]) reaches more than
    mu past it, where it lies in scan j's field of view and reach and j is more than GAP scans away."""
    log = scene.log
    lo, hi = log.beam_angles_rad[0], log.beam_angles_rad[-1]
    q = scene.true_poses[j]
    d = pts - q[:2]
    rho = np.hypot(d[:, 0], d[:, 1])
    bearing = (np.arctan2(d[:, 1], d[:, 0]) - q[2] + np.pi) % (2 * np.pi) - np.pi
    ok = (bearing >= lo) & (bearing <= hi) & (rho < params.map_reach_m) & (np.abs(ks - j) > GAP)
    out = np.zeros(len(pts), bool)
    if ok.any():
        dist = cast_scene(world, movers, q[None], np.array([log.stamps[j]]), bearing[ok], max_range_m=60.0,
                          log_span_s=(float(log.stamps.min()), float(log.stamps.max())))[0][0]
        mu = params.map_through * (params.map_delta0_m + params.map_delta_per_range * rho[ok])
        out[np.nonzero(ok)[0]] = dist > rho[ok] + mu
    return out


def throughs(scene, world, movers, ks: np.ndarray, bs: np.ndarray, params: Params, scans=None) -> np.ndarray:
    """(len(ks),) how many of ``scans`` (default every second scan of the log) see through endpoint
    (ks[i], bs[i]) on the true geometry."""
    pts = _true_endpoints(scene, ks, bs)
    scans = range(0, scene.log.n_scans, 2) if scans is None else scans
    return sum((_seen_through_by(scene, world, movers, pts, ks, j, params).astype(np.int64) for j in scans),
               np.zeros(len(ks), np.int64))


def through_pairs(scene, world, movers, ks, bs, js, params: Params) -> np.ndarray:
    """(len(ks),) bool: scan js[i] sees through endpoint (ks[i], bs[i]) on the true geometry (the
    margin of :func:`throughs`)."""
    pts = _true_endpoints(scene, ks, bs)
    out = np.zeros(len(ks), bool)
    for j in np.unique(js):
        sel = np.nonzero(js == j)[0]
        out[sel] = _seen_through_by(scene, world, movers, pts[sel], ks[sel], j, params)
    return out


def rule_parts(scene, result, ks, bs, params: Params) -> dict[str, np.ndarray]:
    """Each part of the map evidence's rule (RULE_PARTS) for every long-horizon companion of the
    beams (ks, bs): (len(ks), M) bool each, the companions themselves ("scans", -1: none) and the
    keyframes they were chosen from ("keyframes")."""
    import jax
    import jax.numpy as jnp

    from dynslam_jax import pipeline as pl
    from dynslam_jax.core.permanence import map_matches, sightings
    from dynslam_jax.core.windows import gather_map_windows, turn_per_scan
    from dynslam_jax.poses import prepare_log

    num = params.numeric()
    log = prepare_log(scene.log, params)
    mlog, comp = pl.map_frame(log, params)
    uk = np.unique(ks)
    batch = gather_map_windows(mlog, uk, comp[uk], result.labels, turn=turn_per_scan(log.laser_poses))
    angles, reach = np.asarray(log.beam_angles_rad, np.float32), np.float32(pl.map_reach(log, params))

    def one(row):
        rr, vr, rn, vn, rel, pres, _, tr, tn = row
        m = map_matches(rr, vr, rn, vn, rel, pres, angles, reach, num, tr, tn, search_beams=params.search_beams)
        delta = num.map_delta0_m + (num.map_delta_per_range + num.map_delta_per_turn * m.turn[:, None]) * m.rho
        through, hit = sightings(m, num)
        return (m.observed, jnp.where(m.observed, m.beyond, 0.0) / delta > num.map_through,
                jnp.where(m.observed, m.point_dist, 0.0) / delta > num.map_through,
                m.facing > jnp.sin(num.map_min_incidence_rad), through > 0, hit > 0)

    parts = jax.jit(jax.vmap(one))(tuple(jnp.asarray(a) for a in batch))
    row = np.searchsorted(uk, ks)
    out = {name: np.asarray(a)[row, :, bs] for name, a in zip(RULE_PARTS, parts)}
    out["scans"] = comp[ks]
    from dynslam_jax.horizon import companion_keyframes

    out["keyframes"] = companion_keyframes(mlog, mlog.laser_poses, params)
    return out


def rules_table(args, params: Params, rng) -> str:
    lines = [f"Seeds {args.seeds}, defaults, odometry poses. Of the missed non-permanent beams (a sample), the "
             "share that no keyframe of the log sees through on the true geometry; then, over every (missed beam, "
             "long-horizon companion) pair whose ray sees through the beam's place on the true geometry, the share "
             "that the map evidence finds " + ", ".join(RULE_PARTS) + ".", "",
             "| family | seed | missed (sample) | no keyframe sees through | true-through pairs | "
             + " | ".join(RULE_PARTS) + " |", "|---" * (5 + len(RULE_PARTS)) + "|"]
    for family in args.families.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            scene, world, movers = recorded_scene(family, seed)
            res = classify_log(scene.log, params)
            ks, bs = np.nonzero((scene.map_truth == 1) & (res.map_labels == 0))
            if len(ks) > args.sample:
                pick = rng.choice(len(ks), args.sample, replace=False)
                ks, bs = ks[pick], bs[pick]
            if not len(ks):
                continue
            parts = rule_parts(scene, res, ks, bs, params)
            seen = throughs(scene, world, movers, ks, bs, params, scans=parts["keyframes"])
            true = np.zeros(parts["scans"].shape, bool)
            for a in range(true.shape[1]):
                js = parts["scans"][:, a]
                ok = js >= 0
                true[ok, a] = through_pairs(scene, world, movers, ks[ok], bs[ok], js[ok], params)
            n = int(true.sum())
            shares = [f"{parts[k][true].mean():.2f}" if n else "–" for k in RULE_PARTS]
            lines.append(f"| {family} | {seed} | {len(ks)} | {np.mean(seen == 0):.2f} | {n} | " + " | ".join(shares)
                         + " |")
            print(lines[-1], flush=True)
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--families", default="revisit,parking")
    ap.add_argument("--seeds", default="11,12,13")
    ap.add_argument("--sample", type=int, default=400, help="beams tested per seed and group (random, seed 0)")
    ap.add_argument("--rules", action="store_true", help="which part of the evidence rule fails (module docstring)")
    args = ap.parse_args(argv)
    params = Params()
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    if args.rules:
        text = rules_table(args, params, rng) + f"\n\nTotal {time.perf_counter() - t0:.0f} s."
        RULES.write_text("# map_label_misses --rules\n\n`PYTHONPATH=. python experiments/map_label_misses.py --rules "
                         f"--seeds {args.seeds}`\n\n" + text + "\n\n" + provenance() + "\n")
        print(text)
        return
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

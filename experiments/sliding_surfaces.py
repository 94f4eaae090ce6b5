"""A surface that slides along itself: the long side of a car pulling out of a parking space or
driving beside the robot shows displacement only at its ends.

    PYTHONPATH=. python experiments/sliding_surfaces.py [--seeds 11,12,13]

Scenes: the ``parking`` family (held-back seeds): cars pull out of parallel parking spaces slowly and
leave, others arrive and park, a long vehicle cruises beside the robot at about its speed. For every
beam that truly hits a *moving* car, the face it hits, from the car's pose at that scan: its **long
side** (within 5 cm of a side and more than 0.3 m from either end: a surface moving along itself) or an
**end** (the rest: the front, the back, the corners). Then the share of each caught by the window labels
(``labels``: moving within its window) and by the map labels (``map_labels``), with the defaults and with
the coherence of each energy off -- the term meant to carry the ends' motion over the whole face.

Writes experiments/results/sliding_surfaces.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dynslam_jax import Params, classify_log
from dynslam_jax.sim import make_scene, recording
from dynslam_jax.sim.world import _mover_states
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results" / "sliding_surfaces.md"


def faces(sc, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(side, end) (n_scans, n_beams) bool: beams truly dynamic on a moving car's long side / end."""
    movers = _parking_movers(seed)
    # the parking family has no timing faults: the stamps are the acquisition times
    t = np.asarray(sc.log.stamps, np.float64)
    _, _, cars, heading, half, _, moving = _mover_states(movers, t)
    tp = sc.true_poses
    ang = tp[:, 2:3] + sc.log.beam_angles_rad[None]
    r = np.where(sc.log.valid, sc.log.ranges_m, np.nan)
    pts = np.stack([tp[:, 0:1] + r * np.cos(ang), tp[:, 1:2] + r * np.sin(ang)], axis=-1)  # (n, b, 2)
    side = np.zeros(r.shape, bool)
    end = np.zeros(r.shape, bool)
    dyn = sc.truth == 1
    for c in range(cars.shape[1]):
        d = pts - cars[:, None, c, :]
        co, si = np.cos(heading[:, c])[:, None], np.sin(heading[:, c])[:, None]
        lx, ly = co * d[..., 0] + si * d[..., 1], -si * d[..., 0] + co * d[..., 1]
        hl, hw = half[c]
        on = dyn & moving[:, c:c + 1] & (np.abs(lx) <= hl + 0.05) & (np.abs(ly) <= hw + 0.05)
        long_side = on & (np.abs(np.abs(ly) - hw) <= 0.05) & (np.abs(lx) <= hl - 0.3)
        side |= long_side
        end |= on & ~long_side
    return side, end


def _parking_movers(seed: int):
    """The movers of ``parking`` with ``seed`` (the family's own construction, recorded)."""
    with recording() as built:
        make_scene("parking", seed)
    return list(built[0][1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="11,12,13")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    configs = [("defaults", Params()), ("window coherence off (smooth_weight 0)", Params(smooth_weight=0.0)),
               ("map coherence off (map_smooth_weight 0)", Params(map_smooth_weight=0.0))]
    counts = {name: {k: [0, 0] for k in ("labels side", "labels end", "map side", "map end")} for name, _ in configs}
    n_side = n_end = 0
    for seed in seeds:
        sc = make_scene("parking", seed)
        side, end = faces(sc, seed)
        n_side, n_end = n_side + int(side.sum()), n_end + int(end.sum())
        for name, p in configs:
            res = classify_log(sc.log, p)
            for lab, key in ((res.labels, "labels"), (res.map_labels, "map")):
                for sel, face in ((side, "side"), (end, "end")):
                    counts[name][f"{key} {face}"][0] += int((lab[sel] == 1).sum())
                    counts[name][f"{key} {face}"][1] += int(sel.sum())
        print(f"seed {seed}: done", flush=True)
    lines = [f"parking, seeds {', '.join(map(str, seeds))}: {n_side} beams on the long sides of moving cars, {n_end} "
             "on their ends (truly dynamic beams on moving cars); the share of each labelled 1.", "",
             "| configuration | labels: long sides | labels: ends | map labels: long sides | map labels: ends |",
             "|---|---|---|---|---|"]
    for name, _ in configs:
        c = counts[name]
        cells = [f"{c[k][0] / max(c[k][1], 1):.3f}" for k in ("labels side", "labels end", "map side", "map end")]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    print(text)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text("# sliding_surfaces\n\n`PYTHONPATH=. python experiments/sliding_surfaces.py`\n\n" + text + "\n\n" + provenance() + "\n")


if __name__ == "__main__":
    main()

"""seeded against icm under today's defaults: accuracy on held-back scenes and robotdata1's time.

    PYTHONPATH=. python experiments/solver_on_defaults.py

For each solver: robotdata1 classified warm (best of 3, wall seconds), and the mean AA over
seeds 11-13 of rooms, turning, stop_and_go and street (odometry poses, per-seed AA averaged).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from dynslam_jax import Params, classify_log, read_log
from dynslam_jax.metrics import score
from dynslam_jax.sim import make_scene

DATA = Path(os.environ.get("DYNSLAM_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
FAMILIES = ("rooms", "turning", "stop_and_go", "street")
SEEDS = (11, 12, 13)


def main() -> None:
    log = read_log(DATA / "robotdata1.log")
    for solver in ("seeded", "icm"):
        p = Params(solver=solver)
        classify_log(log, p)  # compile
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            classify_log(log, p)
            best = min(best, time.perf_counter() - t0)
        accs = []
        for fam in FAMILIES:
            aa = [score(sc.truth, classify_log(sc.log, p).labels).aa for sc in (make_scene(fam, s) for s in SEEDS)]
            accs.append(f"{fam} {np.mean(aa):.4f}")
        print(f"{solver}: robotdata1 warm {best:.3f} s; " + ", ".join(accs), flush=True)


if __name__ == "__main__":
    main()

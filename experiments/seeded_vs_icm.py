"""What the `seeded` solver changes against `icm` (the report's optimiser, the old default) on
the real logs, with the paper-faithful features (``Params.paper()``; only the solver differs):
the beams and windows whose labels differ, and each such window's energy change. Usage:

    PYTHONPATH=. python experiments/seeded_vs_icm.py [--data ../shared/data]

Every scan is the reference of exactly one window, so a window is named by its scan.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dynslam_jax import Params, classify_log, read_log

LOGS = ("robotdata1.log", "run_1.log")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data")
    args = ap.parse_args()
    base = Params.paper()
    print(f"paper-faithful features; solver {base.solver} against seeded")
    print("| log | beams changed | windows changed | energy change per changed window | windows with higher energy |")
    print("|---|---:|---:|---|---:|")
    for name in LOGS:
        log = read_log(args.data / name)
        old = classify_log(log, base)
        new = classify_log(log, base.replace(solver="seeded"))
        diff = old.labels != new.labels
        windows = np.flatnonzero(diff.any(axis=1))
        change = new.energy - old.energy
        higher = int((change > 1e-6 * np.maximum(np.abs(old.energy), 1.0)).sum())  # over every window
        per = ", ".join(f"scan {k}: {change[k]:+.3g}" for k in windows)
        print(f"| {name} | {int(diff.sum())} | {len(windows)} | {per} | {higher} |")


if __name__ == "__main__":
    main()

"""``dynslam classify`` of several logs with one process against a pool: wall time of the
whole command (a fresh process, a fresh output directory each run) for each ``--jobs``. Usage:

    PYTHONPATH=. python experiments/bench_jobs.py [--data ../shared/data] [--jobs 1 2] [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOGS = ("robotdata1.log", "run_1.log")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    logs = [str(args.data / name) for name in LOGS]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    print(f"dynslam classify {' '.join(LOGS)} -o DIR/ --jobs N -q ({os.cpu_count()} CPU cores)")
    for jobs in args.jobs:
        walls = []
        for _ in range(args.repeat):
            with tempfile.TemporaryDirectory() as tmp:
                cmd = [sys.executable, "-m", "dynslam_jax.cli", "classify", *logs, "-o", f"{tmp}/labels/",
                       "--jobs", str(jobs), "-q"]
                t0 = time.perf_counter()
                proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
                walls.append(time.perf_counter() - t0)
                if proc.returncode != 0:
                    raise SystemExit(f"classify failed: {proc.stderr}")
        print(f"--jobs {jobs}: " + ", ".join(f"{w:.1f} s" for w in walls) + " wall")


if __name__ == "__main__":
    main()

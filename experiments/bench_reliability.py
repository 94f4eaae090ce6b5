"""Large logs: does classifying a long log stream through bounded chunks?

Generates a text log of N scans (the demo room, the robot creeping so that it stays inside),
then runs ``dynslam classify LOG -o OUT -q`` in a fresh process for each case and reports that
process's wall time and peak RSS (``os.wait4``), and whether the labels are bit-identical
across chunk sizes (the map labels too: ``classify`` writes both by default). If memory is bounded by the chunks, peak RSS grows with the log's own
arrays (a few tens of MiB for 20,000 scans), not with the number of windows, and shrinks with
``--chunk-windows``. Usage:

    PYTHONPATH=. python experiments/bench_reliability.py [--scans 20000] [--beams 180]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run_classify(log: Path, out: Path, *flags: str) -> tuple[float, float]:
    """Wall seconds and peak RSS (MiB) of one ``dynslam classify`` process."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "dynslam_jax.cli", "classify", str(log), "-o", str(out), "-q", *flags]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"classify failed: {err}")
    return wall, usage.ru_maxrss / 1024.0  # Linux: KiB


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=20000)
    ap.add_argument("--beams", type=int, default=180)
    ap.add_argument("--small", type=int, default=2000, help="a shorter log for comparison")
    args = ap.parse_args()

    sys.path.insert(0, str(ROOT))
    from dynslam_jax import read_labels, write_text_log
    from dynslam_jax.sim import demo_scene

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        rows = []
        for n in (args.small, args.scans):
            t0 = time.perf_counter()
            scene = demo_scene(n_scans=n, n_beams=args.beams, seed=0, robot_speed_mps=0.002)
            log = d / f"long{n}.log"
            write_text_log(scene.log, log)
            gen = time.perf_counter() - t0
            mib = log.stat().st_size / 2**20
            arrays = (scene.log.ranges_m.nbytes + scene.log.valid.nbytes + scene.log.laser_poses.nbytes) / 2**20
            print(f"generated {n} scans x {args.beams} beams in {gen:.1f} s: {mib:.1f} MiB of text, "
                  f"{arrays:.1f} MiB of arrays")
            for chunk in (32, 128, 512):
                out = d / f"long{n}-c{chunk}.labels.npz"
                wall, rss = run_classify(log, out, "--chunk-windows", str(chunk))
                rows.append((n, chunk, wall, rss, out))
        print()
        print("| scans | chunk_windows | wall (read + classify + write) | peak RSS |")
        print("| --- | --- | --- | --- |")
        for n, chunk, wall, rss, _ in rows:
            print(f"| {n} | {chunk} | {wall:.1f} s | {rss:.0f} MiB |")
        for n in (args.small, args.scans):
            found = [read_labels(out) for m, _, _, _, out in rows if m == n]
            for key in ("labels", "map_labels"):
                got = [getattr(f, key) for f in found]
                same = all(np.array_equal(got[0], other) for other in got[1:])
                print(f"{n} scans: {key} bit-identical across chunk sizes: {same}")


if __name__ == "__main__":
    main()

"""Time and memory of 3D classification against players per window (512 ... 4096).

A generated lidar scene (sim.box_scene_3d, true poses) is downsampled to P players per scan
(plus 4 P association candidates, the default) and classified with windows of t scans. For each
P it prints: the windows per compiled batch that ``chunk_memory_mb`` allows (chunk_for), the
compile time, the steady time per window, XLA's memory figure for one compiled batch (its
arguments + outputs + temporaries, from the compiled program's memory analysis), what an
unchunked batch of all the windows would need, and the process's peak resident memory.

Each P runs in its own process, so the peak RSS is that P's own.

    PYTHONPATH=. python experiments/bench_3d.py            # 512 1024 2048 4096
    PYTHONPATH=. python experiments/bench_3d.py --players 512 --scans 8
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time


def _mem_mb(compiled) -> float:
    m = compiled.memory_analysis()
    return (m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes) / 2**20


def run_one(players: int, scans: int, window: int, memory_mb: int) -> dict:
    import jax
    import numpy as np

    from dynslam_jax import CloudLog, Params
    from dynslam_jax.clouds import scan_points
    from dynslam_jax.core.windows import gather_point_windows, window_indices
    from dynslam_jax.classifier import static_options
    from dynslam_jax.pipeline import _chunk_size, chunk_for, classify_cloud_log, classify_point_windows
    from dynslam_jax.sim import box_scene_3d

    scene = box_scene_3d(n_scans=scans, sensor_speed_mps=1.0, azimuths=1024)
    pts, valid = zip(*(scan_points(c, players, 4, seed=k) for k, c in enumerate(scene.clouds)))
    log = CloudLog(np.stack(pts), np.stack(valid), scene.poses, scene.stamps, players, "true")
    params = Params.clouds(window=window, chunk_memory_mb=memory_mb)
    static = static_options(params)
    ref, nbr = window_indices(log.n_scans, window)
    num = params.numeric()

    def compiled_for(c: int):
        batch = gather_point_windows(log.points_m, log.valid, log.poses, players, ref[:c], nbr[:c], pad_to=c)
        keys = jax.random.split(jax.random.PRNGKey(0), c)
        return classify_point_windows.lower(batch, num, keys, **static).compile()

    chunk = _chunk_size(len(ref), chunk_for(players, params))
    t0 = time.perf_counter()
    classify_cloud_log(log, params)  # compiles
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = classify_cloud_log(log, params)
    steady = time.perf_counter() - t0
    return {
        "players": players,
        "chunk": chunk,
        "compile_s": first - steady,
        "ms_per_window": 1e3 * steady / len(ref),
        "batch_mb": _mem_mb(compiled_for(chunk)),
        "unchunked_mb": _mem_mb(compiled_for(len(ref))),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "dynamic_share": float((result.labels == 1).sum() / max((result.labels >= 0).sum(), 1)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--players", type=int, nargs="+", default=[512, 1024, 2048, 4096])
    ap.add_argument("--scans", type=int, default=10)
    ap.add_argument("--window", type=int, default=5)
    ap.add_argument("--memory-mb", type=int, default=1024, help="chunk_memory_mb")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(run_one(args.players[0], args.scans, args.window, args.memory_mb)))
        return
    print(f"{args.scans} scans, window t={args.window}, {args.scans} windows, chunk_memory_mb={args.memory_mb}")
    print("| players | windows/batch | compile s | ms/window | batch MiB (XLA) | all windows in one batch MiB (XLA) | peak RSS MiB |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for p in args.players:
        out = subprocess.run(
            [sys.executable, __file__, "--one", "--players", str(p), "--scans", str(args.scans),
             "--window", str(args.window), "--memory-mb", str(args.memory_mb)],
            capture_output=True, text=True, check=True,
        )
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"| {r['players']} | {r['chunk']} | {r['compile_s']:.1f} | {r['ms_per_window']:.0f} | "
              f"{r['batch_mb']:.0f} | {r['unchunked_mb']:.0f} | {r['peak_rss_mb']:.0f} |", flush=True)


if __name__ == "__main__":
    main()

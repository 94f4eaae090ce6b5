"""Scale figures on this machine's CPU (quoted in docs/scale.md).

Prints, each section in turn:

1. throughput (scans/s, warm) of classify_log over a whole log against ``chunk_windows``;
2. peak resident memory against log length, up to a generated 20,000-scan log (each length in
   its own process, so each peak is its own). The long logs tile a simulated scene
   (``sim.make_scene``) back and forth (a palindrome, so the trajectory stays continuous) with
   fresh range noise per tile, instead of simulating 20,000 scans;
3. time per window against players per window (180 ... 4096; synthetic windows: a static ring
   with a moving blob) and against the window length t (robotdata1, 180 beams);
4. a sweep of 64 parameter sets (8 x 8: delta0_m x init_threshold) over robotdata1 in one
   compiled program against 64 separate classify_log runs (warm, numeric parameters only,
   so no recompilation), with the labels compared.

    PYTHONPATH=. python experiments/bench_scale.py [--log ../shared/data/robotdata1.log]
    PYTHONPATH=. python experiments/bench_scale.py --only players --players 180 512
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def _base(**changes):
    """The configuration benchmarked: the defaults, or the paper-faithful one with
    DYNSLAM_BENCH_CONFIG=paper (``--config paper``; subprocesses inherit it)."""
    from dynslam_jax import Params

    if os.environ.get("DYNSLAM_BENCH_CONFIG") == "paper":
        return Params.paper(**changes)
    return Params(**changes)

ROOT = Path(__file__).resolve().parents[1]


def _rss_mb() -> float:
    """Peak resident memory of this process, MiB (VmHWM: unlike ru_maxrss it is not inherited
    from the parent across fork and exec)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _warm(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def tiled_log(n_scans: int, seed: int = 0):
    """A LaserLog of ``n_scans`` scans: a simulated office scene played forward and backward
    in turn (continuous poses), each tile with its own N(0, 1 cm) range noise."""
    from dynslam_jax.log import LaserLog
    from dynslam_jax.sim import make_scene

    base = make_scene("office", seed, n_scans=200).log
    rng = np.random.default_rng(seed)
    idx = np.concatenate([np.arange(base.n_scans), np.arange(base.n_scans)[::-1]])
    idx = np.resize(idx, n_scans)
    ranges = base.ranges_m[idx] + rng.normal(0.0, 0.01, (n_scans, base.n_beams)).astype(np.float32)
    stamps = np.arange(n_scans, dtype=np.float64) * 0.1
    return LaserLog(ranges.astype(np.float32), base.valid[idx], base.beam_angles_rad, base.laser_poses[idx], stamps,
                    f"office tiled to {n_scans} scans")


def section_chunks(log, repeats: int) -> None:
    from dynslam_jax import classify_log

    print(f"\n## 1. throughput vs chunk_windows ({log.source}: {log.n_scans} scans, t=20, warm median of {repeats})")
    print(f"{'chunk_windows':>14} {'seconds':>9} {'scans/s':>9}")
    for chunk in (8, 16, 32, 64, 128, 256, 512):
        p = _base(chunk_windows=chunk)
        t = _warm(lambda: classify_log(log, p), repeats)
        print(f"{chunk:>14} {t:>9.3f} {log.n_scans / t:>9,.0f}")


def _rss_child(n_scans: int) -> dict:
    from dynslam_jax import classify_log

    classify_log(tiled_log(200), _base())  # compiles the program of 128-window chunks
    rss0 = _rss_mb()
    t0 = time.perf_counter()
    log = tiled_log(n_scans)
    t_gen = time.perf_counter() - t0
    rss_log = _rss_mb()
    t0 = time.perf_counter()
    res = classify_log(log, _base())
    t_cls = time.perf_counter() - t0
    return dict(n_scans=n_scans, rss_import_mb=rss0, rss_log_mb=rss_log, rss_peak_mb=_rss_mb(), gen_s=t_gen,
                classify_s=t_cls, dynamic_share=float((res.labels == 1).sum() / max((res.labels >= 0).sum(), 1)))


def section_rss(lengths: list[int]) -> None:
    print("\n## 2. peak RSS vs log length (tiled office scene, 180 beams, t=20, chunk_windows=128; "
          "one process per length)")
    print(f"{'scans':>7} {'after warm-up MiB':>18} {'+ log gen MiB':>13} {'peak MiB':>9} {'classify s':>11} {'scans/s':>8}")
    for n in lengths:
        out = subprocess.run([sys.executable, __file__, "--_rss-child", str(n)], capture_output=True, text=True,
                             check=True).stdout.strip().splitlines()[-1]
        r = json.loads(out)
        print(f"{n:>7} {r['rss_import_mb']:>18.0f} {r['rss_log_mb']:>13.0f} {r['rss_peak_mb']:>9.0f} "
              f"{r['classify_s']:>11.2f} {n / r['classify_s']:>8,.0f}")


def synthetic_windows(n: int, t: int, c: int, seed: int = 0):
    """C windows of n beams over a full turn: a static wall 5-9 m away seen by a robot standing
    still (1 cm range noise), with a blob of 10% of the beams approaching at 0.5 m a scan."""
    from dynslam_jax.core.windows import WindowBatch

    rng = np.random.default_rng(seed)
    angles = np.linspace(-np.pi, np.pi, n, endpoint=False)
    wall = 7.0 + 2.0 * np.sin(3 * angles)
    k = np.arange(1, t + 1)
    ranges_nbr = wall[None, :] + rng.normal(0, 0.01, (t, n))
    blob = slice(n // 3, n // 3 + n // 10)
    ranges_nbr[:, blob] -= 0.5 * k[:, None]
    rel = np.zeros((t, 3))
    ranges_ref = wall + rng.normal(0, 0.01, n)
    tile = lambda a: np.broadcast_to(a, (c,) + a.shape).copy()
    batch = WindowBatch(
        ranges_ref=tile(ranges_ref.astype(np.float32)), valid_ref=np.ones((c, n), bool),
        ranges_nbr=tile(np.maximum(ranges_nbr, 0.5).astype(np.float32)), valid_nbr=np.ones((c, t, n), bool),
        rel_pose=tile(rel.astype(np.float32)), travelled_m=tile((0.05 * k).astype(np.float32)),
    )
    return batch, angles.astype(np.float32)


def section_players(players: list[int], repeats: int) -> None:
    import jax

    from dynslam_jax.classifier import static_options
    from dynslam_jax.pipeline import chunk_for, classify_windows

    print(f"\n## 3a. time per window vs players per window (synthetic windows, t=20, {jax.devices()[0].platform}; "
          f"batch = chunk_for(n) windows within chunk_memory_mb=1024)")
    print(f"{'players':>8} {'batch':>6} {'1st call extra s':>17} {'ms/window':>10} {'players in window':>18}")
    params = _base()
    static = static_options(params)
    for n in players:
        c = chunk_for(n, params)
        batch, angles = synthetic_windows(n, 20, c)
        keys = jax.random.split(jax.random.PRNGKey(0), c)
        t0 = time.perf_counter()
        out = jax.block_until_ready(classify_windows(batch, angles, params.numeric(), keys, **static))
        t_first = time.perf_counter() - t0
        t = _warm(lambda: jax.block_until_ready(classify_windows(batch, angles, params.numeric(), keys, **static)),
                  repeats)
        print(f"{n:>8} {c:>6} {t_first - t:>17.2f} {1e3 * t / c:>10.2f} {int(out[4][0]):>18}")


def section_window_length(log, repeats: int) -> None:
    from dynslam_jax import classify_log

    print(f"\n## 3b. time per window vs window length t ({log.source}: {log.n_scans} windows of 180 beams, warm)")
    print(f"{'t':>4} {'ms/window':>10} {'scans/s':>9}")
    for t_len in (5, 10, 20, 40):
        p = _base(window=t_len)
        t = _warm(lambda: classify_log(log, p), repeats)
        print(f"{t_len:>4} {1e3 * t / log.n_scans:>10.3f} {log.n_scans / t:>9,.0f}")


def section_sweep(log) -> None:
    from dynslam_jax import classify_log
    from dynslam_jax.pipeline import classify_log_sweep
    from dynslam_jax.sweep import grid_numeric, parse_grid

    params = _base()
    grid = parse_grid(["delta0_m=0.02:0.2:8", "init_threshold=0.5:2.0:8"], params)
    num = grid_numeric(params, grid)
    print(f"\n## 4. sweep of {len(grid.points())} parameter sets ({' x '.join(grid.names)}) over {log.source}")
    t0 = time.perf_counter()
    sweep = classify_log_sweep(log, params, num)
    t_sweep_cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    sweep = classify_log_sweep(log, params, num)
    t_sweep = time.perf_counter() - t0
    t0 = time.perf_counter()
    classify_log(log, params)
    t_first = time.perf_counter() - t0
    same = True
    t0 = time.perf_counter()
    for k, pt in enumerate(grid.points()):
        alone = classify_log(log, params.replace(**dict(zip(grid.names, map(float, pt)))))
        same &= bool((alone.labels == sweep.labels[k]).all())
    t_sep = time.perf_counter() - t0
    print(f"sweep, one program: {t_sweep_cold:.2f} s cold (with compilation), {t_sweep:.2f} s warm")
    print(f"64 separate classify_log runs (warm, one program reused): {t_sep:.2f} s "
          f"(+ {t_first:.2f} s for a first, compiling run)")
    print(f"speed-up warm: {t_sep / t_sweep:.2f}x; cold vs cold: {(t_sep + t_first) / t_sweep_cold:.2f}x; "
          f"labels identical at every grid point: {same}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", type=Path, default=None,
                    help="the log (default: robotdata1.log in $DYNSLAM_DATA, else in a shared/data folder above)")
    ap.add_argument("--only", choices=("chunks", "rss", "players", "window", "sweep"), action="append")
    ap.add_argument("--lengths", type=int, nargs="+", default=[1000, 5000, 20000])
    ap.add_argument("--players", type=int, nargs="+", default=[180, 512, 1024, 2048, 4096])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--config", choices=("defaults", "paper"), default=None,
                    help="configuration to time (default: the defaults; also DYNSLAM_BENCH_CONFIG)")
    ap.add_argument("--_rss-child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.log is None:
        from dynslam_jax.landscape import find_data

        args.log = find_data("robotdata1.log", ROOT)
    if args.config:
        os.environ["DYNSLAM_BENCH_CONFIG"] = args.config
    if args._rss_child:
        print(json.dumps(_rss_child(args._rss_child)))
        return
    print(f"configuration: {os.environ.get('DYNSLAM_BENCH_CONFIG', 'defaults')}")

    import jax

    from dynslam_jax import read_log

    print(f"JAX {jax.__version__}, devices: {jax.devices()}")
    only = set(args.only or ("chunks", "rss", "players", "window", "sweep"))
    log = read_log(args.log) if only & {"chunks", "window", "sweep"} else None
    if log is not None:
        import dataclasses

        log = dataclasses.replace(log, source=args.log.name)
    if "chunks" in only:
        section_chunks(log, args.repeats)
    if "rss" in only:
        section_rss(args.lengths)
    if "players" in only:
        section_players(args.players, args.repeats)
    if "window" in only:
        section_window_length(log, args.repeats)
    if "sweep" in only:
        section_sweep(log)


if __name__ == "__main__":
    main()

"""Streaming figures on this machine's CPU (quoted in docs/streaming.md).

    PYTHONPATH=. python experiments/bench_stream.py                  # every section
    PYTHONPATH=. python experiments/bench_stream.py --only real --profile
    PYTHONPATH=. python experiments/bench_stream.py --only long --scans 20000

1. ``real``: robotdata1 (713 scans x 180 beams) pushed through a :class:`dynslam_jax.Stream`
   as fast as possible, after ``Stream.compile()``: the time of each push (the labelling the
   arrival sets off; after the first t scans one window each), its mean, median, p99 and worst,
   sustained scans/s, and whether a 40 Hz laser would be kept up with (the queue of
   ``replay.lateness`` at 25 ms a scan). For the defaults (scan-to-scan poses, each new pair
   aligned alone), 'past' windows, the defaults with ``exact=True`` (each new pair padded to the
   batch's chunk: its labels bit for bit) and with the log's odometry poses. ``--profile``: where the time of a push goes (cProfile
   of the defaults' run; the wait for XLA's result is ``ArrayImpl._value``).
2. ``long``: a generated 20,000-scan log, an office scene (200 scans) played back and forth with
   fresh range noise per tile, as experiments/bench_scale.py tiles it, but made one scan at a
   time (the log is never held whole): resident memory (VmRSS) every 2,000 scans and the
   peak, latency per push, scans/s.
3. ``agree``: the labels of the stream (``exact=False``, the default) against ``classify_log``'s on
   robotdata1, run_1 and robotdata5 (the beams that differ; the increments' largest difference).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
if not DATA.exists():
    DATA = Path("/work/shared/data")


def _status_mb(field: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _summary(push_s: np.ndarray) -> str:
    ms = push_s * 1e3
    return (f"mean {ms.mean():.2f} ms, median {np.median(ms):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms, "
            f"worst {ms.max():.2f} ms")


def section_real(profile: bool) -> None:
    from dynslam_jax import Params, Stream, read_log
    from dynslam_jax.online.replay import lateness, replay

    log = read_log(DATA / "robotdata1.log")
    laser_s = float(np.median(np.diff(log.stamps)))
    print(f"\n## 1. robotdata1: {log.n_scans} scans x {log.n_beams} beams, recorded every {laser_s * 1e3:.0f} ms "
          f"(median); pushed as fast as possible")
    for name, params, exact in (("defaults (centred)", Params(), False), ("past windows", Params(window_placement="past"), False),
                                ("defaults again (run to run spread)", Params(), False),
                                ("defaults, exact=True (bit for bit: each pair padded to 32)", Params(), True),
                                ("defaults with odometry poses", Params(pose_refinement="odometry"), False)):
        stream = Stream(params, beam_angles_rad=log.beam_angles_rad, source=log.source, exact=exact)
        compile_s = stream.compile()
        prof = cProfile.Profile() if (profile and name.startswith("defaults (")) else None
        if prof:
            prof.enable()
        stats = replay(log, stream, rate=0)
        if prof:
            prof.disable()
        steady = stats.push_s[params.window + 1:]  # after the first window's burst
        late40 = lateness(stats.push_s, np.full(log.n_scans - 1, 0.025))
        print(f"{name}: compiled in {compile_s:.1f} s; per push {_summary(stats.push_s)}; "
              f"after scan {params.window}: p99 {np.percentile(steady, 99) * 1e3:.2f} ms; flush {stats.flush_s * 1e3:.0f} ms; "
              f"{log.n_scans / stats.wall_s:.0f} scans/s sustained; pushes over 10 ms: {int((stats.push_s > 0.010).sum())}; "
              f"40 Hz kept up: {'yes' if late40.max() < 0.025 else 'no'} (at most {late40.max() * 1e3:.0f} ms behind); "
              f"labels wait {stream.latency_scans} scans = {stream.latency_scans * laser_s:.1f} s at the recorded rate")
        if prof:
            buf = io.StringIO()
            pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(8)
            print("profile (tottime) of the defaults' pushes:\n" + "\n".join(
                line for line in buf.getvalue().splitlines()[4:] if line.strip()))


def section_agree() -> None:
    """The stream's labels (exact=False, the default) against the batch's on the three real logs."""
    from dynslam_jax import Params, classify_log, read_log
    from dynslam_jax.online import stream_log
    from dynslam_jax.poses import prepare_log

    print("\n## 3. the stream (exact=False, the default) against classify_log, defaults without map labels")
    params, total, differ = Params(), 0, 0
    for name in ("robotdata1.log", "run_1.log", "robotdata5.log"):
        log = read_log(DATA / name)
        batch = classify_log(log, params.replace(map_labels=False))
        out = list(stream_log(log, params, exact=False))
        labels, poses = np.stack([o.labels for o in out]), np.stack([o.pose for o in out])
        inc = np.abs(np.diff(poses, axis=0) - np.diff(prepare_log(log, params).laser_poses, axis=0)).max(axis=0)
        n, d = int((batch.labels >= 0).sum()), int((labels != batch.labels).sum())
        total, differ = total + n, differ + d
        print(f"{name}: {d} of {n} beams differ ({d / n:.2e}); increments differ by at most {inc[0] * 1e3:.1f} / "
              f"{inc[1] * 1e3:.1f} mm, {inc[2] * 1e3:.2f} mrad")
    print(f"all three: {differ} of {total} beams differ ({differ / total:.2e}); equal on {1 - differ / total:.4%}")


def _tiled_scans(n_scans: int, seed: int = 0):
    """The scans of experiments/bench_scale.py's tiled office log, one at a time."""
    from dynslam_jax.sim import make_scene

    base = make_scene("office", seed, n_scans=200).log
    rng = np.random.default_rng(seed)
    order = np.concatenate([np.arange(base.n_scans), np.arange(base.n_scans)[::-1]])
    for k in range(n_scans):
        i = order[k % len(order)]
        r = (base.ranges_m[i] + rng.normal(0.0, 0.01, base.n_beams).astype(np.float32)).astype(np.float32)
        yield r, base.valid[i], base.laser_poses[i], k * 0.1, base.beam_angles_rad


def section_long(n_scans: int) -> None:
    from dynslam_jax import Params, Stream

    print(f"\n## 2. a generated {n_scans}-scan log (office, tiled), defaults, pushed as fast as possible")
    stream = None
    push = np.zeros(n_scans)
    labelled = 0
    rss = []
    t0 = None
    for k, (r, v, pose, stamp, angles) in enumerate(_tiled_scans(n_scans)):
        if stream is None:
            stream = Stream(Params(), beam_angles_rad=angles, source="tiled office")
            print(f"compiled in {stream.compile():.1f} s; RSS after compiling {_status_mb('VmRSS'):.0f} MiB")
            t0 = time.perf_counter()
        a = time.perf_counter()
        labelled += len(stream.push(r, pose, stamp, v))
        push[k] = time.perf_counter() - a
        if (k + 1) % 2000 == 0:
            rss.append((k + 1, _status_mb("VmRSS")))
    labelled += len(stream.flush())
    wall = time.perf_counter() - t0
    assert labelled == n_scans
    print(f"per push {_summary(push)}; {n_scans / wall:.0f} scans/s sustained over {wall:.0f} s")
    print("RSS (MiB) after scans: " + ", ".join(f"{k}: {m:.0f}" for k, m in rss)
          + f"; peak (VmHWM) {_status_mb('VmHWM'):.0f} MiB")
    first, last = rss[0][1], rss[-1][1]
    print(f"RSS from scan {rss[0][0]} to scan {rss[-1][0]}: {last - first:+.1f} MiB")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=("real", "long", "agree"), action="append")
    ap.add_argument("--scans", type=int, default=20000)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    import jax

    print(f"JAX {jax.__version__}, {jax.devices()[0].platform}, {len(jax.devices())} device(s); python {sys.version.split()[0]}")
    only = args.only or ["real", "long", "agree"]
    if "real" in only:
        section_real(args.profile)
    if "long" in only:
        section_long(args.scans)
    if "agree" in only:
        section_agree()


if __name__ == "__main__":
    main()

"""How long a user waits for the command line: `dynslam --help`, `dynslam classify --help`, and
`dynslam classify robotdata1.log` run three times in a row on an empty cache directory, with
the compiled-executable cache (the default), with JAX's compilation cache alone
(`DYNSLAM_NO_EXECUTABLES=1`) and with no cache (`--no-cache`). Wall seconds of each process,
best of the repeats for the help, every run listed for classify (it is a sequence). Also the
labels of every run are compared with the first (they must be the same bits).

    PYTHONPATH=. DYNSLAM_DATA=../shared/data python experiments/bench_startup.py [--repeats 3]
        [--against ../other-checkout --pairs 6]

``--against`` names another checkout of the package (e.g. ``git worktree add ../before HEAD~1``):
after the table, second runs (each version's cache filled by one run first) of it and of this
tree alternate ``--pairs`` times, so that a change is measured against the code before it in one
run, under the same load (a shared machine's load moves a second run by a second or more).

Writes experiments/results/bench_startup.md.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results" / "bench_startup.md"
DYNSLAM = [sys.executable, "-m", "dynslam_jax.cli"]


def _wall(args: list[str], env: dict) -> float:
    t = time.perf_counter()
    proc = subprocess.run(args, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed:\n{proc.stderr[-2000:]}")
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--log", default=str(Path(os.environ.get("DYNSLAM_DATA", ROOT.parent / "shared" / "data"))
                                         / "robotdata1.log"))
    ap.add_argument("--against", default=None, help="another checkout to compare second runs with")
    ap.add_argument("--pairs", type=int, default=6)
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    env.pop("DYNSLAM_NO_CACHE", None)
    env.pop("DYNSLAM_NO_EXECUTABLES", None)
    work = Path(tempfile.mkdtemp(prefix="dynslam-startup-"))
    rows = []
    try:
        env["DYNSLAM_CACHE_DIR"] = str(work / "help-cache")
        for name, cmd in (("dynslam --help", ["--help"]), ("dynslam classify --help", ["classify", "--help"])):
            best = min(_wall(DYNSLAM + cmd, env) for _ in range(args.repeats))
            rows.append(f"| `{name}` | {best:.2f} s (best of {args.repeats}) |")
        first_labels = None
        for label, extra_env, flags in (("executables and JAX's cache (default)", {}, []),
                                        ("JAX's compilation cache only (`DYNSLAM_NO_EXECUTABLES=1`)",
                                         {"DYNSLAM_NO_EXECUTABLES": "1"}, []),
                                        ("no cache (`--no-cache`)", {}, ["--no-cache"])):
            cache = work / f"cache-{len(rows)}"
            run_env = dict(env, DYNSLAM_CACHE_DIR=str(cache), **extra_env)
            times = []
            for k in range(3):
                out = work / f"r{len(rows)}-{k}.npz"
                times.append(_wall(DYNSLAM + flags + ["classify", args.log, "-o", str(out), "-q"], run_env))
                labels = np.load(out)["labels"]
                first_labels = labels if first_labels is None else first_labels
                assert np.array_equal(labels, first_labels), f"{label}: run {k + 1} labels differ"
            size = sum(p.stat().st_size for p in cache.rglob("*") if p.is_file()) / 2**20 if cache.exists() else 0.0
            rows.append(f"| `dynslam classify {Path(args.log).name}`, {label}: runs 1 / 2 / 3 | "
                        + " / ".join(f"{t:.2f}" for t in times) + f" s (cache {size:.1f} MiB) |")
        if args.against:
            rows += _against(Path(args.against).resolve(), args, env, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    text = "\n".join(["| command | wall |", "| --- | --- |", *rows,
                      "", "Every classify run gave the labels of the first, bit for bit."])
    print(text)
    RESULTS.write_text("# bench_startup\n\n`PYTHONPATH=. python experiments/bench_startup.py`\n\n" + text + "\n\n"
                       + provenance() + "\n")


def _against(other: Path, args, env: dict, work: Path) -> list[str]:
    """Rows of second runs of ``other``'s package and this tree's, alternating (module docstring);
    the labels of both must be the same bits."""
    trees = {"this tree": ROOT, f"`{other.name}`": other}
    envs = {k: dict(env, PYTHONPATH=os.pathsep.join([str(t), os.environ.get("PYTHONPATH", "")]),
                    DYNSLAM_CACHE_DIR=str(work / f"against-{i}")) for i, (k, t) in enumerate(trees.items())}
    times = {k: [] for k in trees}
    labels = {}
    for k in range(args.pairs + 1):
        for name in trees:
            out = work / f"against-{name[:4]}.npz"
            t = _wall(DYNSLAM + ["classify", args.log, "-o", str(out), "-q"], envs[name])
            if k:  # the first run of each fills its cache
                times[name].append(t)
            labels[name] = np.load(out)["labels"]
    a, b = labels.values()
    assert np.array_equal(a, b), "the two checkouts' labels differ"
    return [f"| second runs of {name}, alternating ({args.pairs} each): median {np.median(ts):.2f} s | "
            + " / ".join(f"{t:.2f}" for t in ts) + " s |" for name, ts in times.items()]


if __name__ == "__main__":
    main()

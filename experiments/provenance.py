"""One line for the foot of every results page: the commit, date and machine it was measured on."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


def provenance() -> str:
    """'Measured at commit abc1234 (with uncommitted changes) on 2026-12-21, Linux x86_64, 2 cores,
    JAX 0.10.2 on cpu.' -- what a reader needs to date a table and to know which machine it is."""
    commit = _git("rev-parse", "--short", "HEAD") or "unknown (not a git checkout)"
    # the pages and figures experiments write do not make the code "changed"
    changed = _git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!experiments/results",
                   ":!experiments/figures")
    dirty = " (with uncommitted changes)" if changed else ""
    try:
        import jax

        backend = f"JAX {jax.__version__} on {jax.default_backend()}"
    except ImportError:  # pragma: no cover - jax is a dependency
        backend = "no JAX"
    return (f"Measured at commit {commit}{dirty} on {datetime.date.today().isoformat()}, {platform.system()} "
            f"{platform.machine()} ({cpu_model()}), {os.cpu_count()} cores, {backend}.")


def cpu_model() -> str:
    """The CPU's model name ('AMD EPYC', 'Intel(R) Xeon(R) ...'): XLA compiles for it, and a
    shared machine of this project has been either."""
    try:
        with open("/proc/cpuinfo") as fh:
            line = next((x for x in fh if x.startswith("model name")), "")
    except OSError:
        line = ""
    return line.split(":", 1)[1].strip() if ":" in line else platform.processor() or "unknown CPU"

"""Shared fixtures. JAX dtype promotion is strict in tests so that mixing dtypes is loud."""

from __future__ import annotations

import os
from pathlib import Path

import jax
import pytest

# The CLI turns JAX's persistent compilation cache on; commands run in this process by the
# tests must not write the user's cache (tests/test_compilation_cache.py runs its own, in a
# temporary directory).
os.environ.setdefault("DYNSLAM_NO_CACHE", "1")

jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

def _data_dir() -> Path:
    """``shared/data`` beside the project, or beside a folder above it (a worktree under
    ``wt/`` sees the same data as the main checkout). ``$DYNSLAM_DATA`` overrides it."""
    here = Path(__file__).resolve().parents[1]
    for base in here.parents:
        if (base / "shared" / "data").is_dir():
            return base / "shared" / "data"
    return here.parent / "shared" / "data"


# DYNSLAM_DATA points elsewhere if the logs are not beside the checkout
DATA = Path(os.environ["DYNSLAM_DATA"]) if os.environ.get("DYNSLAM_DATA") else _data_dir()
REAL_LOGS = {"robotdata1.log": 713, "run_1.log": 915}


def missing_data(names=tuple(REAL_LOGS)) -> str:
    """The skip reason of a test that needs the real logs ``names``, or '' if they are there."""
    missing = [n for n in names if not (DATA / n).is_file()]
    if not missing:
        return ""
    return (f"real data missing: {', '.join(missing)} not in {DATA} (set DYNSLAM_DATA to the directory "
            "that holds the real logs; README, Real logs)")


@pytest.fixture(scope="session")
def data_dir() -> Path:
    reason = missing_data()
    if reason:
        pytest.skip(reason)
    return DATA


@pytest.fixture(scope="session")
def real_logs(data_dir):
    from dynslam_jax import read_log

    return {name: read_log(data_dir / name) for name in REAL_LOGS}


@pytest.fixture(scope="session")
def scene():
    from dynslam_jax.sim import demo_scene

    return demo_scene(n_scans=40, seed=3)

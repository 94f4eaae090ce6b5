"""Shared fixtures. JAX dtype promotion is strict in tests so that mixing dtypes is loud."""

from __future__ import annotations

import os
from pathlib import Path

import jax
import pytest

jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

# the real logs sit beside the checkout; DYNSLAM_DATA points elsewhere (e.g. from a worktree)
DATA = Path(os.environ.get("DYNSLAM_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data"))
REAL_LOGS = {"robotdata1.log": 713, "run_1.log": 915}


@pytest.fixture(scope="session")
def data_dir() -> Path:
    if not all((DATA / name).exists() for name in REAL_LOGS):
        pytest.skip(f"the real logs are not in {DATA}")
    return DATA


@pytest.fixture(scope="session")
def real_logs(data_dir):
    from dynslam_jax import read_log

    return {name: read_log(data_dir / name) for name in REAL_LOGS}


@pytest.fixture(scope="session")
def scene():
    from dynslam_jax.sim import demo_scene

    return demo_scene(n_scans=40, seed=3)

"""The CLI's persistent compilation cache: a second process loads the programs the first one
compiled; ``--no-cache`` and ``DYNSLAM_NO_CACHE=1`` keep it (and the executables) off; importing
the library does not turn it on."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from dynslam_jax import write_text_log

from .quick import QUICK_FLAGS

# A quick configuration (tests/quick.py: the cache works alike for every program).
QUICK = [*QUICK_FLAGS, "--quiet"]
HIT = "Persistent compilation cache hit for 'jit_classify_windows'"


def _classify(tmp_path, log, cache, *extra, env_extra=None):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "DYNSLAM_"))}
    env.update({"DYNSLAM_CACHE_DIR": str(cache), "JAX_LOG_COMPILES": "1", "JAX_PLATFORMS": "cpu"})
    env.update(env_extra or {})
    cmd = [sys.executable, "-m", "dynslam_jax.cli", *extra, "classify", str(log), "-o", str(tmp_path / "out.npz"), *QUICK]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    return res.stderr


def _entries(cache) -> int:
    return sum(1 for p in (cache / "jax").rglob("*") if p.is_file()) if (cache / "jax").exists() else 0


@pytest.fixture(scope="module")
def small_log(tmp_path_factory):
    from dynslam_jax.sim import demo_scene

    path = tmp_path_factory.mktemp("cache") / "small.log"
    write_text_log(demo_scene(n_scans=24, seed=1).log, path)
    return path


def test_a_second_process_loads_the_compiled_programs(tmp_path, small_log):
    """JAX's cache alone (DYNSLAM_NO_EXECUTABLES=1): the second process finds classify_windows
    there. By default the classifier's programs are loaded from executables/ instead, without
    being traced (tests/test_executables.py), and JAX's cache keeps the others."""
    cache = tmp_path / "cache"
    jax_only = {"DYNSLAM_NO_EXECUTABLES": "1"}
    first = _classify(tmp_path, small_log, cache, env_extra=jax_only)
    n = _entries(cache)
    assert n > 0, "the first run wrote no cache entry"
    assert HIT not in first and not (cache / "executables").exists()
    second = _classify(tmp_path, small_log, cache, env_extra=jax_only)
    assert HIT in second, second[-2000:]
    assert _entries(cache) == n, "the second run compiled programs the first had cached"


@pytest.mark.parametrize("how", ["flag", "env"])
def test_the_cache_can_be_turned_off(tmp_path, small_log, how):
    cache = tmp_path / "cache"
    if how == "flag":
        _classify(tmp_path, small_log, cache, "--no-cache")
    else:
        _classify(tmp_path, small_log, cache, env_extra={"DYNSLAM_NO_CACHE": "1"})
    assert _entries(cache) == 0 and not (cache / "executables").exists()


def test_importing_the_library_does_not_turn_it_on():
    code = "import jax, dynslam_jax, dynslam_jax.cli; print(jax.config.jax_compilation_cache_dir)"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "DYNSLAM_"))}
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "None"

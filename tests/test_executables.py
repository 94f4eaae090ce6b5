"""Compiled executables kept between processes (dynslam_jax.executables): a hit neither traces
nor lowers, gives the bits of the jitted call, and a bad entry is compiled again."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from dynslam_jax import executables
from dynslam_jax.sim import demo_scene

from .quick import QUICK, QUICK_FLAGS

ROOT = Path(__file__).resolve().parents[1]


@partial(jax.jit, static_argnames=("power",))
def _program(x, scale, *, power):
    return jnp.sum(x ** power) * scale, jnp.sort(x.ravel()) * scale  # (a sort: see the last test)


def _entries(d: Path) -> list[Path]:
    return sorted(d.glob("*.bin")) if d.is_dir() else []


def test_off_by_default_and_the_call_is_the_jitted_call(tmp_path):
    assert executables.directory() is None  # the library never turns it on
    x = np.arange(6, dtype=np.float32).reshape(2, 3)
    got = executables.call(_program, x, np.float32(2), power=2)
    want = _program(x, np.float32(2), power=2)
    assert all(np.array_equal(a, b) for a, b in zip(got, want))


def test_one_entry_per_static_argument_and_shape_loaded_by_a_fresh_state(tmp_path):
    x = np.arange(6, dtype=np.float32).reshape(2, 3)
    with executables.using(tmp_path):
        a = executables.call(_program, x, np.float32(2), power=2)
        assert len(_entries(tmp_path)) == 1
        executables.call(_program, x, np.float32(3), power=2)  # another value: the same program
        assert len(_entries(tmp_path)) == 1
        executables.call(_program, x, np.float32(2), power=3)  # another static argument
        executables.call(_program, x[:1], np.float32(2), power=2)  # another shape
        assert len(_entries(tmp_path)) == 3
    assert executables.directory() is None  # restored after the block
    with executables.using(tmp_path):  # a fresh in-process table: loaded from the entry
        b = executables.call(_program, x, np.float32(2), power=2)
    assert all(np.array_equal(p, q) for p, q in zip(a, b))


def test_an_unreadable_entry_is_compiled_again_and_replaced(tmp_path):
    x = np.ones((4,), np.float32)
    with executables.using(tmp_path):
        executables.call(_program, x, np.float32(2), power=2)
    (entry,) = _entries(tmp_path)
    entry.write_bytes(b"not an executable")
    jax.clear_caches()  # as in a new process (this one holds the executable it compiled)
    with executables.using(tmp_path):
        got = executables.call(_program, x, np.float32(2), power=2)
    assert float(got[0]) == 8.0
    assert entry.stat().st_size > 100  # replaced by a good one


def test_the_key_follows_the_source_of_the_package():
    digest = executables.source_digest()
    assert len(digest) == 64 and digest == executables.source_digest()


_SECOND = textwrap.dedent("""
    import sys
    import jax, jax.monitoring
    import numpy as np
    traced = []
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, duration, **kw: traced.append(event) if event.endswith("jaxpr_trace_duration") else None)
    from dynslam_jax import Params, classify_log, executables
    from dynslam_jax.pipeline import classify_windows
    from dynslam_jax.poses import _align_batch
    from dynslam_jax.sim import demo_scene
    if sys.argv[1] != "off":
        executables.use(sys.argv[1])
    res = classify_log(demo_scene(n_scans=14, n_beams=30, seed=4).log, Params(**QUICK))
    sizes = [f._cache_size() for f in (classify_windows, _align_batch)]
    np.savez(sys.argv[2], labels=res.labels, sizes=np.array(sizes), traced=len(traced))
""")
# Two of the classifier's programs (the scan-to-scan alignment, the windows) and the windows' keys, quick to
# compile (tests/quick.py).


def test_a_second_process_classifies_without_tracing_the_programs_and_gives_the_same_labels(tmp_path):
    # JAX's persistent cache on, in a directory of this test, and filled first by a process
    # without executables: the entries are then written where JAX's cache holds the programs
    # (whose executables do not serialise whole: see executables._compile)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
               JAX_COMPILATION_CACHE_DIR=str(tmp_path / "jax"), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
               JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0")
    runs = []
    # off: JAX's cache gets the programs; exe: entries written; other: another process whose
    # entries are missing (a second cache directory) compiles them while JAX's cache holds
    # everything the first two compiled; then each directory is read by a new process
    exe, other = tmp_path / "exe", tmp_path / "other"
    for k, where in enumerate(("off", exe, other, exe, other)):
        out = tmp_path / f"run{k}.npz"
        proc = subprocess.run([sys.executable, "-c", f"QUICK = {QUICK!r}\n" + _SECOND, str(where), str(out)], env=env,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
        runs.append(np.load(out))
    assert any((tmp_path / "jax").iterdir())
    assert len(_entries(exe)) == 3 and len(_entries(other)) == 3  # the windows, the alignment, the windows' keys
    plain, first, *rest = runs
    assert first["sizes"].sum() == 0  # (the cache's calls bypass jit's own table)
    assert first["traced"] > 0
    assert rest[1]["traced"] == 0 and rest[2]["traced"] == 0  # nothing traced again, not even an eager op
    for run in (first, *rest):  # (the loading processes crashed on entries of JAX's executables)
        np.testing.assert_array_equal(run["labels"], plain["labels"])


@pytest.fixture()
def jax_cache_settings(monkeypatch):
    """The CLI points JAX's compilation cache at its directory: put this process's back after."""
    names = ("jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs",
             "jax_persistent_cache_min_entry_size_bytes")
    before = {n: getattr(jax.config, n) for n in names}
    for n in names:
        if n.upper() in os.environ:
            monkeypatch.setenv(n.upper(), os.environ[n.upper()])
        else:
            monkeypatch.delenv(n.upper(), raising=False)
    yield
    for n, v in before.items():
        jax.config.update(n, v)


def test_the_cli_keeps_executables_beside_the_compilation_cache_and_not_with_no_cache(tmp_path, monkeypatch,
                                                                                      jax_cache_settings):
    from typer.testing import CliRunner

    from dynslam_jax.cli import app
    from dynslam_jax.io import write_text_log

    monkeypatch.setenv("DYNSLAM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("DYNSLAM_NO_CACHE", raising=False)
    monkeypatch.delenv("DYNSLAM_NO_EXECUTABLES", raising=False)  # (tests/conftest.py turns them off elsewhere)
    log = tmp_path / "s.log"
    write_text_log(demo_scene(n_scans=14, n_beams=30, seed=4).log, log)
    runner = CliRunner()
    r = runner.invoke(app, ["classify", str(log), "-o", str(tmp_path / "a.npz"), "-q", *QUICK_FLAGS])
    assert r.exit_code == 0, r.output
    assert len(_entries(tmp_path / "cache" / "executables")) == 3  # the windows, the alignment, the keys
    assert executables.directory() is None  # the command's setting ended with it
    monkeypatch.setenv("DYNSLAM_CACHE_DIR", str(tmp_path / "other"))
    r = runner.invoke(app, ["--no-cache", "classify", str(log), "-o", str(tmp_path / "b.npz"), "-q", *QUICK_FLAGS])
    assert r.exit_code == 0, r.output
    assert not (tmp_path / "other").exists()
    a, b = np.load(tmp_path / "a.npz"), np.load(tmp_path / "b.npz")
    np.testing.assert_array_equal(a["labels"], b["labels"])


def test_a_program_this_process_compiled_through_jit_is_stored_too(tmp_path):
    """After the plain jitted call compiled it, ``lower().compile()`` gives that executable back,
    whose sort does not serialise: it is compiled once more, stored, and gives the same bits."""
    x = np.array([[3.0, -1.0, 2.0]], np.float32)
    want = _program(x, np.float32(0.5), power=3)  # compiled by jit's own dispatch
    with executables.using(tmp_path):
        got = executables.call(_program, x, np.float32(0.5), power=3)
    assert len(_entries(tmp_path)) == 1
    assert all(a.tobytes() == np.asarray(b).tobytes() for a, b in zip(map(np.asarray, got), want))

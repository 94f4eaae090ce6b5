"""Shared fixtures. JAX dtype promotion is strict in tests so that mixing dtypes is loud."""

from __future__ import annotations

import os
from pathlib import Path

import jax
import pytest


def _session_cache() -> tuple[Path, bool]:
    """One persistent compilation cache for the whole test session, in a temporary directory
    shared by its processes (pytest-xdist's workers inherit it from the controller, the CLI's
    subprocesses and the notebooks' kernels from the tests) and removed at its end. The suite's
    time is mostly XLA compiling, and a program one process compiled another loads. The user's
    cache is never read or written (tests/test_compilation_cache.py runs the CLI's own cache in
    directories of its own). Returns (directory, whether this process made it)."""
    import tempfile

    inherited = os.environ.get("DYNSLAM_TEST_CACHE_DIR")
    if inherited:
        return Path(inherited), False
    path = Path(tempfile.mkdtemp(prefix="dynslam-test-cache-"))
    os.environ["DYNSLAM_TEST_CACHE_DIR"] = str(path)
    return path, True


_CACHE, _OWNER = None, False
if os.environ.get("DYNSLAM_TEST_CACHE", "1") != "0":  # DYNSLAM_TEST_CACHE=0: compile everything afresh
    _CACHE, _OWNER = _session_cache()
    os.environ["DYNSLAM_CACHE_DIR"] = str(_CACHE)  # the CLI's cache is <dir>/jax: the same programs
    os.environ.pop("DYNSLAM_NO_CACHE", None)
    # The CLI's kept executables (dynslam_jax.executables) are compiled apart from JAX's cache
    # (executables._compile), so with them every CLI command of a new shape compiled its
    # programs afresh instead of loading what another test compiled; tests/test_executables.py
    # turns them on where it tests them.
    os.environ["DYNSLAM_NO_EXECUTABLES"] = "1"
    for _name, _value in {"jax_compilation_cache_dir": str(_CACHE / "jax"),
                          "jax_persistent_cache_min_compile_time_secs": 0.2,
                          "jax_persistent_cache_min_entry_size_bytes": 0}.items():
        jax.config.update(_name, _value)
        os.environ[_name.upper()] = str(_value)  # read by JAX in every subprocess at import
else:
    os.environ.setdefault("DYNSLAM_NO_CACHE", "1")  # the CLI must not write the user's cache either


def _one_compilation_per_program(cache: Path) -> None:
    """The session's workers start together and often need the same program at once (the
    CLI's 40-scan defaults in the reader tests): each compiled it, 15-17 s apiece on this
    machine. With this, a process that misses the persistent cache takes a lock named by the
    program's cache key, looks in the cache again (another may have written it meanwhile) and
    compiles only if it is still missing; the others wait for it and load the program. Wraps
    JAX's private ``compiler._compile_and_write_cache`` (JAX 0.10); left alone if that is gone."""
    from jax._src import compiler

    original = getattr(compiler, "_compile_and_write_cache", None)
    read = getattr(compiler, "_cache_read", None)
    if original is None or read is None:
        return
    locks = cache / "locks"
    locks.mkdir(exist_ok=True)
    compiler._compile_and_write_cache = _locked_compile(original, read, locks)


def _locked_compile(original, read, locks: Path):
    """``original`` (JAX's compile-and-write-to-cache) behind a per-key file lock, looking in the
    cache with ``read`` once the lock is held (:func:`_one_compilation_per_program`)."""
    import fcntl

    def locked(backend, computation, executable_devices, compile_options, host_callbacks, module_name, cache_key):
        with open(locks / f"{cache_key}.lock", "w") as f:
            fcntl.flock(f, fcntl.LOCK_EX)  # released when the file closes, or the process dies
            done, _ = read(module_name, cache_key, compile_options, backend, executable_devices)
            if done is not None:
                return done
            return original(backend, computation, executable_devices, compile_options, host_callbacks, module_name,
                            cache_key)

    return locked


if _CACHE is not None:
    _one_compilation_per_program(_CACHE)

jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")


def pytest_xdist_auto_num_workers(config):
    """``-n auto`` (pyproject's addopts): one worker more than the cores, at most 5. The suite is
    mostly single-threaded XLA compiling, and a worker waiting on a subprocess (the CLI, a
    notebook's kernel) leaves its core free: on 2 cores 3 workers took 554 s, 2 took 623 s,
    one process 1062 s."""
    return min((os.cpu_count() or 1) + 1, 5)


#: The slowest tests of a quiet run on the 2-core machine (``pytest --durations=40``, 30-90 s
#: each: subprocesses that compile afresh, notebooks, end-to-end runs of new shapes), slowest
#: first. See :func:`pytest_collection_modifyitems`.
SLOW_FIRST = (
    "test_executables.py::test_a_second_process_classifies_without_tracing_the_programs_and_gives_the_same_labels",
    "test_scale.py::test_two_devices_give_the_labels_of_one",
    "test_geometry.py::test_quarter_degree_270_degree_laser_end_to_end",
    "test_mcap.py::test_text_to_mcap_round_trip_and_labelled_copy",
    "test_map_labels.py::test_the_map_labels_find_what_the_window_labels_cannot",
    "test_notebooks.py::test_notebook_runs",
    "test_notebook_helpers.py::test_loss_surface_equals_batch_loss_point_by_point",
    "test_tune.py::test_cached_association_gives_the_classifiers_features",
    "test_compilation_cache.py::test_a_second_process_loads_the_compiled_programs",
    "test_features.py::test_vmapped_batch_equals_loop_over_windows",
    "test_clouds3d.py::test_cloud_map_labels_catch_what_stands_and_leaves",
    "test_map_labels.py::test_map_poses_agree_across_revisits_better_than_the_chained_poses",
    "test_reliability.py::test_bit_identical_labels_on_repeated_runs_and_across_chunk_sizes",
    "test_clouds3d.py::test_simulate_classify_score_a_3d_scene_per_point",
)


def _slow_rank(item) -> int:
    name = item.nodeid.split("/")[-1].split("[")[0]
    return SLOW_FIRST.index(name) if name in SLOW_FIRST else -1


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist, the slowest tests start first, spread over the workers. ``worksteal``
    hands each worker a contiguous block of the collection and lets idle workers take the end
    of another's queue; a 60-90 s test met at the end of a block ran while the other workers
    had finished (the last 2-3 minutes of a 12.6-minute run with one or two tests left). Here
    the blocks keep their sizes and each starts with its share of :data:`SLOW_FIRST` (dealt
    round-robin, slowest first); the rest keep their order. One process (``-n 0``): unchanged."""
    workers = int(getattr(config, "workerinput", {}).get("workercount", 0) or 0)
    if workers < 2:
        return
    slow = sorted((it for it in items if _slow_rank(it) >= 0), key=_slow_rank)
    rest = [it for it in items if _slow_rank(it) < 0]
    sizes, left = [], len(items)
    for i in range(workers):  # worksteal's first split: len(pending) // nodes_remaining each
        sizes.append(left // (workers - i))
        left -= sizes[-1]
    blocks = [slow[i::workers] for i in range(workers)]
    out, r = [], 0
    for size, head in zip(sizes, blocks):
        take = max(size - len(head), 0)
        out += head + rest[r:r + take]
        r += take
    out += rest[r:]
    items[:] = out


def pytest_unconfigure(config):
    """The session's cache goes with it (removed by the process that made it)."""
    import shutil

    if _OWNER:
        shutil.rmtree(_CACHE, ignore_errors=True)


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

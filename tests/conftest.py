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

jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")


def pytest_xdist_auto_num_workers(config):
    """``-n auto`` (pyproject's addopts): one worker more than the cores, at most 5. The suite is
    mostly single-threaded XLA compiling, and a worker waiting on a subprocess (the CLI, a
    notebook's kernel) leaves its core free: on 2 cores 3 workers took 554 s, 2 took 623 s,
    one process 1062 s."""
    return min((os.cpu_count() or 1) + 1, 5)


#: The longest tests, longest first (a run of the suite on the 2-core machine, 2026-12-21): they start
#: first, one per worker in turn (:func:`pytest_collection_modifyitems`). Only the order depends on
#: it; a name that is gone is ignored.
_LONGEST = tuple("tests/" + t for t in (
    "test_executables.py::test_a_second_process_classifies_without_tracing_the_programs_and_gives_the_same_labels",
    "test_scale.py::test_two_devices_give_the_labels_of_one",
    "test_tune.py::test_cached_association_gives_the_classifiers_features",
    "test_geometry.py::test_quarter_degree_270_degree_laser_end_to_end",
    "test_reliability.py::test_an_output_directory_is_created_but_not_its_parents",
    "test_mcap.py::test_gather_point_windows_and_batched_classify_match_loops",
    "test_cli.py::test_classify_both_real_logs_end_to_end",
    "test_tune.py::test_implicit_gradient_matches_finite_differences_and_unrolling",
    "test_energy.py::test_energy_and_flip_gains_equal_the_definition",
    "test_notebook_helpers.py::test_loss_surface_equals_batch_loss_point_by_point",
    "test_notebooks.py::test_notebook_runs[tuning]",
    "test_executables.py::test_the_cli_keeps_executables_beside_the_compilation_cache_and_not_with_no_cache",
    "test_notebooks.py::test_notebook_runs[solvers]",
    "test_mcap.py::test_text_to_mcap_round_trip_and_labelled_copy",
    "test_features.py::test_vmapped_batch_equals_loop_over_windows",
    "test_mcap.py::test_3d_box_is_dynamic_with_kiss_icp_poses",
    "test_pipeline.py::test_one_compilation_per_shape",
    "test_tune.py::test_surrogate_agrees_with_the_hard_classifier_at_low_temperature",
    "test_map_labels.py::test_the_map_labels_find_what_the_window_labels_cannot",
    "test_stream.py::test_stream_labels_equal_the_batch_labels_on_generated_scenes[crowd-params0]",
    "test_map_labels.py::test_map_poses_agree_across_revisits_better_than_the_chained_poses",
    "test_stream.py::test_stream_labels_equal_the_batch_labels_on_real_logs[r1-scan_to_scan]",
    "test_tune.py::test_windows_of_several_sensors_train_in_groups",
    "test_compilation_cache.py::test_a_second_process_loads_the_compiled_programs",
    "test_reliability.py::test_bit_identical_labels_on_repeated_runs_and_across_chunk_sizes",
    "test_rosbag.py::test_classify_a_bag_from_the_cli_and_write_labels_as_mcap",
    "test_carmen.py::test_the_issue_file_reads",
    "test_energy.py::test_sequential_icm_never_raises_energy_and_ends_in_a_local_minimum",
    "test_reliability.py::test_errors_reach_stderr_while_the_progress_bar_is_live",
    "test_tune.py::test_a_few_adam_steps_lower_the_loss",
))


def pytest_collection_modifyitems(session, config, items):
    """Longest tests first, spread over the workers. pytest-xdist's work-stealing scheduler gives
    each worker a contiguous block of the collection (sizes as computed below) and lets an idle
    worker take the second half of the longest queue: with the long tests at the head of every
    block and the short ones behind them, the session does not end waiting on a long test that a
    worker reached last. The rest keep their order."""
    workers = int(getattr(config, "workerinput", {}).get("workercount", 1))
    rank = {name: i for i, name in enumerate(_LONGEST)}
    longest = sorted((it for it in items if it.nodeid in rank), key=lambda it: rank[it.nodeid])
    rest = [it for it in items if it.nodeid not in rank]
    left, sizes = len(items), []
    for k in range(workers):  # the scheduler's first split: len(pending) // nodes remaining each
        sizes.append(left // (workers - k))
        left -= sizes[-1]
    blocks = [longest[k::workers] for k in range(workers)]
    for block, size in zip(blocks, sizes):
        take = max(size - len(block), 0)
        block += rest[:take]
        del rest[:take]
    items[:] = [it for block in blocks for it in block] + rest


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

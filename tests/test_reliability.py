"""Reliability (issue 10): every entry point with broken data, degenerate windows, determinism,
interruption.

A clean failure is: a non-zero exit status, exactly one ``error:`` line that names the file
(and line, where there is one) and says what was expected, no traceback, and no output or
temporary file left behind.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

from dynslam_jax import InputError, Params, classify_log, read_labels, write_labels, write_text_log
from dynslam_jax.cli import app
from dynslam_jax.core.energy import couplings, energy
from dynslam_jax.core.features import window_features
from dynslam_jax.core.windows import WindowBatch
from dynslam_jax.errors import OutputError
from dynslam_jax.io.atomic import all_or_nothing, atomic_path, check_writable
from dynslam_jax.io.mcap import write_mcap_log
from dynslam_jax.log import LaserLog
from dynslam_jax.classifier import static_options
from dynslam_jax.pipeline import check_length, classify_windows
from dynslam_jax.sim import demo_scene

from .quick import QUICK_FLAGS

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()
WINDOW = ["--window", "5"]


# ------------------------------------------------------------------------------ helpers


def _files(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*")}


def _error_lines(result) -> list[str]:
    """The ``error:`` lines of a CliRunner result, checked to be on standard error only."""
    assert "error:" not in result.stdout, f"an error on standard output: {result.stdout!r}"
    return [line for line in result.stderr.splitlines() if line.startswith("error:")]


def assert_clean_failure(result, needles: list[str], directory: Path, before: set[str]) -> str:
    """Exit 1 via a known error, one ``error:`` line (on standard error, none on standard
    output) holding every needle, nothing written."""
    assert result.exit_code == 1, result.output
    assert isinstance(result.exception, SystemExit), repr(result.exception)  # not a crash
    assert "Traceback" not in result.output
    errors = _error_lines(result)
    assert len(errors) == 1, result.output
    for needle in needles:
        assert needle in errors[0], (needle, errors[0])
    assert _files(directory) == before, "an output or temporary file was left"
    return errors[0]


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A 12-scan, 30-beam text log, its lines and an MCAP copy (window 5 in the tests)."""
    d = tmp_path_factory.mktemp("small")
    sc = demo_scene(n_scans=12, n_beams=30, seed=1)
    path = d / "good.log"
    write_text_log(sc.log, path)
    mcap = d / "good.mcap"
    write_mcap_log(sc.log, mcap)
    return sc, path.read_text().splitlines(keepends=True), mcap.read_bytes()


def _set_field(line: str, index: int, value: str) -> str:
    tokens = line.split()
    tokens[index] = value
    return " ".join(tokens) + "\n"


def _text_cases(lines: list[str]) -> dict[str, tuple[str | bytes, list[str]]]:
    """name -> (file content, needles the error line must hold besides the file name)."""
    head, bad, tail = "".join(lines[:5]), lines[5], "".join(lines[6:])
    n_fields = len(bad.split())
    return {
        "empty": ("", ["no laser scans"]),
        "garbage": (bytes(range(256)) * 8, [":2:", "not a text log (non-ASCII bytes)"]),  # byte 10 ends line 1
        "truncated_last_line": ("".join(lines)[:-40], [f":{len(lines)}:", "fields here"]),
        "wrong_field_count": (head + " ".join(bad.split()[:-3]) + "\n" + tail, [":6:", f"{n_fields} fields here"]),
        "non_numeric": (head + _set_field(bad, 12, "12,5") + tail, [":6:", "expected numbers", "'12,5'"]),
        "nan_range": (head + _set_field(bad, 10, "nan") + tail, [":6:", "NaN or infinite"]),
        "inf_range": (head + _set_field(bad, 10, "inf") + tail, [":6:", "NaN or infinite"]),
        "negative_range": (head + _set_field(bad, 10, "-3") + tail, [":6:", "range 4 is negative", "expected >= 0"]),
        "huge_range": (head + _set_field(bad, 10, "1e300") + tail, [":6:", "range 4 is 1e+300 cm", "expected a magnitude below"]),
        "huge_pose": (head + _set_field(bad, 4, "1e200") + tail, [":6:", "pose field 5", "expected a magnitude below"]),
        "duplicate_stamp": (head + bad + bad + tail, [":7:", "does not increase", "line 6"]),
        "decreasing_stamp": (head + tail + bad, [f":{len(lines)}:", "does not increase"]),
        "beam_count_changes": (head + " ".join(bad.split()[:10] + bad.split()[12:]) + "\n" + tail,
                               [":6:", "38 fields here (30 beams, as on the first L record), found 36"]),
    }


def _write(path: Path, content: str | bytes) -> Path:
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return path


# ------------------------------------------------------------------------------ bad text logs


CASES = ["empty", "garbage", "truncated_last_line", "wrong_field_count", "non_numeric", "nan_range", "inf_range",
         "negative_range", "huge_range", "huge_pose", "duplicate_stamp", "decreasing_stamp", "beam_count_changes"]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("command", ["classify", "map", "convert"])
def test_bad_text_log_fails_cleanly_in_every_command(small, tmp_path, case, command):
    _, lines, _ = small
    content, needles = _text_cases(lines)[case]
    log = _write(tmp_path / f"{case}.log", content)
    before = _files(tmp_path)
    args = {
        "classify": ["classify", str(log), "-o", str(tmp_path / "out.npz"), "-q", *WINDOW],
        "map": ["map", str(log), "-o", str(tmp_path / "map"), "--no-filter"],
        "convert": ["convert", str(log), str(tmp_path / "out.mcap")],
    }[command]
    result = runner.invoke(app, args)
    assert_clean_failure(result, [str(log), *needles], tmp_path, before)


def test_a_last_line_cut_inside_its_time_stamp_reads_as_a_shorter_number(small, tmp_path):
    """The one truncation that cannot be detected: documented in read_text_log."""
    sc, lines, _ = small
    cut = "".join(lines)[:-5]  # "...  2.200000\n" -> "... 2.20"
    from dynslam_jax import read_log

    log = read_log(_write(tmp_path / "cut.log", cut))
    assert log.n_scans == sc.log.n_scans and log.stamps[-1] == pytest.approx(sc.log.stamps[-1], abs=0.01)


# ------------------------------------------------------------------------------ short logs


def test_log_shorter_than_the_window_names_the_file_and_the_largest_window(small, tmp_path):
    _, lines, _ = small
    short = _write(tmp_path / "short.log", "".join(lines[:4]))
    single = _write(tmp_path / "single.log", lines[0])
    before = _files(tmp_path)
    res = runner.invoke(app, ["classify", str(short), "-o", str(tmp_path / "o.npz"), "-q", *WINDOW])
    assert_clean_failure(res, [str(short), "has 4 scans", "needs at least 6 scans", "use window 3 or less"], tmp_path, before)
    res = runner.invoke(app, ["classify", str(single), "-o", str(tmp_path / "o.npz"), "-q"])
    assert_clean_failure(res, [str(single), "has 1 scan(s)", "at least 2"], tmp_path, before)
    # map classifies first, so it needs the window too; with --no-filter it does not
    res = runner.invoke(app, ["map", str(short), "-o", str(tmp_path / "m")])
    assert_clean_failure(res, [str(short), "needs at least 21 scans"], tmp_path, before)
    res = runner.invoke(app, ["map", str(single), "-o", str(tmp_path / "m"), "--no-filter"])
    assert res.exit_code == 0, res.output
    # the largest window the message offers works
    res = runner.invoke(app, ["classify", str(short), "-o", str(tmp_path / "o.npz"), "-q", "--window", "3",
                              "--preset", "paper"])  # (the check is the same for every preset; paper compiles fast)
    assert res.exit_code == 0, res.output
    assert read_labels(tmp_path / "o.npz").labels.shape == (4, 30)


def test_library_short_log_error_names_the_source(small):
    sc, _, _ = small
    with pytest.raises(InputError, match=r"<demo scene seed=1>: the log has 12 scans; .* \(use window 11 or less\)"):
        classify_log(sc.log, Params(window=12))
    # the largest window offered is accepted, and classifies (the paper's pipeline: the window
    # check is the same for every preset, and it compiles in a tenth of the defaults' time)
    check_length(12, 11, "x")
    assert classify_log(sc.log, Params.paper(window=11)).labels.shape == (12, 30)


# ------------------------------------------------------------------------------ MCAP


def _mcap_cases(data: bytes) -> dict[str, bytes]:
    flipped = bytearray(data)
    for i in range(200, len(flipped), 97):
        flipped[i] ^= 0xFF
    return {"truncated": data[: len(data) // 2], "cut_end": data[:-10], "corrupt": bytes(flipped), "empty": b"",
            "not_mcap": b"L 0 0 0 0 0 0 1 2 3 1.0\n"}


@pytest.mark.parametrize("case", ["truncated", "cut_end", "corrupt", "empty", "not_mcap"])
def test_truncated_or_corrupt_mcap_fails_cleanly(small, tmp_path, case):
    _, _, data = small
    path = _write(tmp_path / f"{case}.mcap", _mcap_cases(data)[case])
    before = _files(tmp_path)
    for args in (["classify", str(path), "-o", str(tmp_path / "o.mcap"), "-q", *WINDOW],
                 ["classify", str(path), "-o", str(tmp_path / "o.npz"), "-q", *WINDOW],
                 ["convert", str(path), str(tmp_path / "o.log")],
                 ["map", str(path), "-o", str(tmp_path / "m"), "--no-filter"]):
        line = assert_clean_failure(runner.invoke(app, args), [str(path), "MCAP"], tmp_path, before)
        assert "truncated or corrupt" in line


@pytest.mark.parametrize("flag, needles", [
    ("--scan-topic", ["no topic '/nope'", "LaserScan topics: /scan"]),
    ("--odom-topic", ["no topic '/nope'", "Odometry or tf2_msgs/msg/TFMessage topics: /odom"]),
    ("--cloud-topic", ["no topic '/nope'", "PointCloud2 topics: none"]),
])
def test_missing_mcap_topic_lists_what_the_file_has(small, tmp_path, flag, needles):
    _, _, data = small
    path = _write(tmp_path / "good.mcap", data)
    before = _files(tmp_path)
    res = runner.invoke(app, ["classify", str(path), "-o", str(tmp_path / "o.npz"), "-q", *WINDOW, flag, "/nope"])
    assert_clean_failure(res, [str(path), *needles], tmp_path, before)


def test_mcap_shorter_than_the_window(small, tmp_path):
    _, _, data = small
    path = _write(tmp_path / "good.mcap", data)
    before = _files(tmp_path)
    res = runner.invoke(app, ["classify", str(path), "-o", str(tmp_path / "o.mcap"), "-q", "--window", "30"])
    assert_clean_failure(res, [str(path), "has 12 scans", "use window 11 or less"], tmp_path, before)


# ------------------------------------------------------------------------------ outputs


def _output_cases(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    (tmp_path / "afile").write_text("x")
    return {
        "missing_dir": (tmp_path / "nodir" / "sub", "does not exist"),
        "parent_is_a_file": (tmp_path / "afile" / "sub", "is not a directory"),
    }


@pytest.mark.parametrize("case", ["missing_dir", "parent_is_a_file"])
def test_unusable_output_location_fails_before_any_work(tmp_path, case):
    """Every command that writes checks its output first: given a log that cannot be read
    as well, the error is about the output (the log was never opened)."""
    bad = _write(tmp_path / "bad.log", "garbage\n")
    other = _write(tmp_path / "other.log", "garbage\n")
    where, needle = _output_cases(tmp_path)[case]
    before = _files(tmp_path)
    file_commands = [
        ["classify", str(bad), "-o", str(where / "o.npz"), "-q", *WINDOW],
        ["classify", str(bad), "-o", str(where / "o.mcap"), "-q", *WINDOW],
        ["convert", str(bad), str(where / "o.mcap")],
        ["sweep", str(bad), "-g", "delta0_m=0.02:0.1:2", "-o", str(where / "s.csv"), "-q"],
        ["tune", "-o", str(where / "t.json"), "--steps", "1", "--scenes", "crowd"],
    ]
    # directory outputs may be created, but not their missing parents
    directory_commands = [
        ["classify", str(bad), str(other), "-o", str(where), "-q", *WINDOW],
        ["map", str(bad), "-o", str(where), "--no-filter"],
        ["simulate", "crowd", "-o", str(where), "--set", "n_scans=10"],
        ["demo", "-o", str(where)],
    ]
    for args in file_commands + directory_commands:
        t0 = time.perf_counter()
        res = runner.invoke(app, args)
        assert_clean_failure(res, [str(where), needle], tmp_path, before)
        assert time.perf_counter() - t0 < 30  # loose: the check comes before reading or training


def test_an_output_directory_is_created_but_not_its_parents(small, tmp_path):
    """The one rule: every command that writes a directory creates it when its parent exists
    (and only it), and refuses a missing parent with one line naming the parent."""
    sc, lines, _ = small
    a = _write(tmp_path / "a.log", "".join(lines))
    b = _write(tmp_path / "b.log", "".join(lines))
    commands = {
        "classify": ["classify", str(a), str(b), "-q", *WINDOW],
        "map": ["map", str(a), "--no-filter"],
        "simulate": ["simulate", "crowd", "--set", "n_scans=10"],
        "demo": ["demo"],
    }
    for name, args in commands.items():
        before = _files(tmp_path)
        missing = tmp_path / f"no-{name}" / "out"
        res = runner.invoke(app, args + ["-o", str(missing)])
        line = assert_clean_failure(res, [str(missing), f"the directory {missing.parent} does not exist"],
                                    tmp_path, before)
        assert "expected an existing directory" in line
        if name == "demo":
            continue  # creating it costs a classification: tests/test_cli.py::test_demo does it
        created = tmp_path / f"new-{name}"
        res = runner.invoke(app, args + ["-o", str(created)])
        assert res.exit_code == 0, res.output
        assert created.is_dir() and any(created.iterdir()), name


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes anywhere")
def test_unwritable_output_directory(small, tmp_path):  # pragma: no cover - CI runs as root here
    _, lines, _ = small
    log = _write(tmp_path / "good.log", "".join(lines))
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        res = runner.invoke(app, ["classify", str(log), "-o", str(ro / "o.npz"), "-q", *WINDOW])
        assert res.exit_code == 1 and "cannot write" in res.output
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_output_that_is_a_directory_or_a_file_in_the_way(small, tmp_path):
    _, lines, _ = small
    log = _write(tmp_path / "good.log", "".join(lines))
    (tmp_path / "afile").write_text("x")
    before = _files(tmp_path)
    res = runner.invoke(app, ["classify", str(log), "-o", str(tmp_path), "-q", *WINDOW])
    assert_clean_failure(res, [str(tmp_path), "is a directory"], tmp_path, before)
    res = runner.invoke(app, ["convert", str(log), str(tmp_path)])
    assert_clean_failure(res, [str(tmp_path)], tmp_path, before)
    res = runner.invoke(app, ["map", str(log), "-o", str(tmp_path / "afile"), "--no-filter"])
    assert_clean_failure(res, ["afile", "not a directory"], tmp_path, before)


def test_check_writable_and_atomic_outputs(tmp_path):
    check_writable(tmp_path / "new.npz")
    check_writable(tmp_path / "a" / "b", directory=True)
    assert _files(tmp_path) == set()  # probing leaves nothing
    with pytest.raises(OutputError, match="does not exist"):
        check_writable(tmp_path / "a" / "x.npz")
    with pytest.raises(OutputError, match="is a directory"):
        check_writable(tmp_path)
    # Ctrl-C inside a writer: the old file stays, no temporary is left
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise KeyboardInterrupt
    assert target.read_text() == "old" and _files(tmp_path) == {"out.txt"}
    # several files: all or none; a directory created for them goes again on failure
    d = tmp_path / "group" / "deep"
    with pytest.raises(RuntimeError):
        with all_or_nothing(d):
            for name in ("a", "b"):
                with atomic_path(d / name) as tmp:
                    tmp.write_text(name)
            staged = sorted(p.name for p in d.iterdir())
            assert len(staged) == 2 and all(name.startswith((".a.", ".b.")) for name in staged)  # not yet renamed
            raise RuntimeError("disk full")
    assert _files(tmp_path) == {"out.txt"}
    with all_or_nothing(d):
        for name in ("a", "b"):
            with atomic_path(d / name) as tmp:
                tmp.write_text(name)
    assert (d / "a").read_text() == "a" and (d / "b").read_text() == "b"
    assert sorted(p.name for p in d.iterdir()) == ["a", "b"]


# ------------------------------------------------------------------------------ labels, truth, TUM


def _labels_cases(d: Path, shape) -> dict[str, tuple[Path, list[str]]]:
    good = np.zeros(shape, np.int8)
    stamps = np.arange(shape[0], dtype=np.float64)
    cases = {}

    def npz(name, **arrays):
        np.savez(d / name, **arrays)
        return d / name

    cases["empty"] = (_write(d / "empty.npz", b""), ["not a labels file (empty file)"])
    cases["garbage"] = (_write(d / "garbage.npz", bytes(range(256)) * 3), ["not a labels file (not an .npz archive)"])
    cases["missing_key"] = (npz("nokeys.npz", labels=good), ["no stamps, params"])
    cases["wrong_dtype"] = (npz("float.npz", labels=good.astype(float), stamps=stamps, params=np.array("{}")),
                            ["labels must be int8", "found labels float64"])
    cases["bad_values"] = (npz("seven.npz", labels=good + 7, stamps=stamps, params=np.array("{}")),
                           ["a label is 7", "expected 0 static, 1 dynamic or -1"])
    cases["bad_json"] = (npz("json.npz", labels=good, stamps=stamps, params=np.array("{oops")), ["params is not valid JSON"])
    cases["nan_stamps"] = (npz("nan.npz", labels=good, stamps=stamps * np.nan, params=np.array("{}")), ["stamps must be finite"])
    cases["missing"] = (d / "absent.npz", ["no such labels file"])
    bigger = np.zeros((shape[0] + 1, shape[1]), np.int8)
    write_labels(d / "other_shape.npz", bigger, np.arange(shape[0] + 1, dtype=np.float64), "{}")
    cases["other_shape"] = (d / "other_shape.npz", ["(13, 30)", "12"])
    half = d / "half.npz"
    write_labels(half, good, stamps, "{}")
    _write(half, half.read_bytes()[:-30])
    cases["truncated"] = (half, ["not a labels file"])
    return cases


LABEL_CASES = ["empty", "garbage", "missing_key", "wrong_dtype", "bad_values", "bad_json", "nan_stamps", "missing",
               "other_shape", "truncated"]


@pytest.mark.parametrize("case", LABEL_CASES)
def test_bad_labels_file_for_score_and_map(small, tmp_path, case):
    sc, lines, _ = small
    log = _write(tmp_path / "good.log", "".join(lines))
    pred = tmp_path / "pred.npz"
    write_labels(pred, np.zeros((12, 30), np.int8), sc.log.stamps, "{}")
    bad, needles = _labels_cases(tmp_path, (12, 30))[case]
    before = _files(tmp_path)
    for args in (["score", str(bad), str(pred)], ["score", str(pred), str(bad)],
                 ["map", str(log), "-o", str(tmp_path / "m"), "--labels", str(bad)]):
        assert_clean_failure(runner.invoke(app, args), [str(bad), *needles], tmp_path, before)


TUM_CASES = {
    "empty": ("", ["no poses"]),
    "garbage": (bytes(range(128, 256)) * 2, ["cannot read the trajectory"]),
    "fields": ("1 2 3\n", [":1:", "8 entries", "found 3"]),
    "non_numeric": ("1 a 0 0 0 0 0 1\n", [":1:", "expected 8 numbers"]),
    "nan": ("0 0 0 0 0 0 0 1\n1 nan 0 0 0 0 0 1\n", [":2:", "NaN or infinite"]),
    "decreasing": ("2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", [":2:", "does not increase"]),
    "duplicate": ("1 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", [":2:", "does not increase"]),
    "zero_quaternion": ("1 0 0 0 0 0 0 0\n", [":1:", "quaternion is zero"]),
    "no_common_stamps": ("".join(f"{k + 100} {k} 0 0 0 0 0 1\n" for k in range(5)), ["matching time stamps", "need 2"]),
    "missing": (None, ["cannot read the trajectory"]),
}


@pytest.mark.parametrize("case", list(TUM_CASES))
def test_bad_tum_file_for_eval_traj(tmp_path, case):
    good = _write(tmp_path / "truth.tum", "".join(f"{k} {k} 0 0 0 0 0 1\n" for k in range(5)))
    content, needles = TUM_CASES[case]
    bad = tmp_path / f"{case}.tum"
    if content is not None:
        _write(bad, content)
    before = _files(tmp_path)
    for args in (["eval-traj", str(good), str(bad)], ["eval-traj", str(bad), str(good)]):
        assert_clean_failure(runner.invoke(app, args), [str(bad), *needles], tmp_path, before)


def test_bad_options_fail_cleanly(small, tmp_path):
    _, lines, _ = small
    log = _write(tmp_path / "good.log", "".join(lines))
    cfg = _write(tmp_path / "cfg.json", json.dumps({"window": "many"}))
    before = _files(tmp_path)
    for args, needles in [
        (["classify", str(log), "-o", str(tmp_path / "o.npz"), "-c", str(cfg)], [str(cfg), "expected int"]),
        (["classify", str(log), "-o", str(tmp_path / "o.npz"), "--gate-radius-m", "nan"], ["gate_radius_m"]),
        (["simulate", "nope", "-o", str(tmp_path / "s")], ["unknown scene 'nope'"]),
        (["simulate", "crowd", "-o", str(tmp_path / "s"), "--set", "n_people=lots"], ["n_people", "expected int"]),
        (["tune", "-o", str(tmp_path / "t.json"), "--batch", "0"], ["batch >= 1"]),
        (["tune", "-o", str(tmp_path / "t.json"), "--seeds", "a,b"], ["comma-separated integers"]),
        (["map", str(log), "-o", str(tmp_path / "m"), "--odometry", "magic"], ["expected one of"]),
        (["convert", str(log), str(tmp_path / "o.bag")], ["unknown log format '.bag'"]),
    ]:
        assert_clean_failure(runner.invoke(app, args), needles, tmp_path, before)


def test_one_bad_log_among_several_is_named_and_the_rest_are_written(small, tmp_path):
    _, lines, data = small
    good = _write(tmp_path / "good.log", "".join(lines))
    empty = _write(tmp_path / "empty.log", "")
    short = _write(tmp_path / "short.log", "".join(lines[:3]))
    broken = _write(tmp_path / "broken.mcap", data[: len(data) // 3])
    out = tmp_path / "labels"
    res = runner.invoke(app, ["classify", str(empty), str(good), str(short), str(broken), "-o", str(out), "-q", *WINDOW])
    assert res.exit_code == 1 and isinstance(res.exception, SystemExit)
    errors = _error_lines(res)
    assert len(errors) == 3 and "Traceback" not in res.output
    assert str(empty) in errors[0] and str(short) in errors[1] and str(broken) in errors[2]
    assert _files(out) == {"good.labels.npz"}
    assert "good.log: 12 scans" in res.stdout and "4 logs: 1 classified" in res.stdout  # results: stdout
    assert "good.log: 12 scans" not in res.stderr and "4 logs" not in res.stderr


def test_errors_of_the_remaining_checks_go_to_stderr_and_results_to_stdout(small, tmp_path):
    """The ``_fail`` sites the other tests do not reach, each on standard error only; and a
    success writes its report on standard output and nothing on standard error."""
    _, lines, _ = small
    a = _write(tmp_path / "a.log", "".join(lines))
    (tmp_path / "sub").mkdir()
    a2 = _write(tmp_path / "sub" / "a.log", "".join(lines))
    (tmp_path / "afile").write_text("x")
    before = _files(tmp_path)
    out = str(tmp_path / "out")
    for args, needles in [
        (["sweep", str(a), "-o", str(tmp_path / "s.csv")], ["expected LOG..., --grid"]),
        (["sweep", str(a), "-g", "nope=1:2:2", "-o", str(tmp_path / "s.csv")], ["nope"]),
        (["sweep", str(a), "-g", "delta0_m=0.02:0.1:2", "-o", str(tmp_path / "s.csv"), "--truth", str(a),
          "--truth", str(a)], ["2 --truth files for 1 logs"]),
        (["sweep", str(a), "-g", "delta0_m=0.02:0.1:2", "-o", str(tmp_path), "-q"], ["is a directory"]),
        (["sweep", str(a), "-g", "delta0_m=0.02:0.1:2", "-o", str(tmp_path / "s.json"), "-q"], ["s.csv"]),
        (["simulate"], ["expected a SCENE and --output DIR"]),
        (["simulate", "crowd", "-o", out, "--set", "n_scans"], ["--set 'n_scans'", "expected KEY=VALUE"]),
        (["classify", str(a), str(a2), "-o", out, "-q", *WINDOW], ["would both write"]),
        (["classify", str(a), str(a2), "-o", str(tmp_path / "afile"), "-q"], ["must be a directory"]),
        (["tune", "-o", str(tmp_path / "t.json"), "--steps", "-1"], ["expected steps >= 0"]),
    ]:
        assert_clean_failure(runner.invoke(app, args), needles, tmp_path, before)
    res = runner.invoke(app, ["convert", str(a), str(tmp_path / "a.mcap")])
    assert res.exit_code == 0 and "a.log: 12 scans x 30 beams ->" in res.stdout and res.stderr == ""


def test_errors_reach_stderr_while_the_progress_bar_is_live(small, tmp_path):
    """A real process, separate pipes, rich told it writes to a terminal: while its bar is live,
    rich redirects sys.stderr into the bar's console (standard output); the error must still
    arrive on standard error, and the results stay on standard output."""
    _, lines, _ = small
    good = _write(tmp_path / "good.log", "".join(lines))
    bad = _write(tmp_path / "bad.log", "garbage\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT), TTY_COMPATIBLE="1", COLUMNS="100")
    one = subprocess.run([sys.executable, "-c", _LAUNCH, "classify", str(bad), "-o", str(tmp_path / "o.npz")],
                         capture_output=True, env=env, timeout=300, text=True)
    assert one.returncode == 1
    assert f"error: {bad}: no laser scans" in one.stderr and "error:" not in one.stdout, (one.stdout, one.stderr)
    several = subprocess.run([sys.executable, "-c", _LAUNCH, "classify", str(good), str(bad), "-o",
                              str(tmp_path / "labels"), "--jobs", "1", *WINDOW],
                             capture_output=True, env=env, timeout=300, text=True)
    assert several.returncode == 1
    assert f"error: {bad}: no laser scans" in several.stderr and "error:" not in several.stdout, (several.stdout, several.stderr)
    assert "good.log: 12 scans" in several.stdout and "2 logs: 1 classified" in several.stdout
    assert "good.log: 12 scans" not in several.stderr


# ------------------------------------------------------------------------------ degenerate windows

N, T = 40, 4
ANGLES = np.linspace(-np.pi / 2, np.pi / 2, N, endpoint=False)


def _window(ranges_ref, ranges_nbr, valid_ref=None, valid_nbr=None, travelled=None, angles=ANGLES, params=None):
    """Features, couplings, energy and labels of one window (rel poses zero: a robot standing
    still unless ``travelled`` says otherwise), by the paper's nearest-endpoint association
    (the features computed here are those; the defaults' projective path is checked below)."""
    params = params or Params.paper(window=T)
    ranges_ref = np.asarray(ranges_ref, np.float32)
    ranges_nbr = np.asarray(ranges_nbr, np.float32)
    valid_ref = np.ones(N, bool) if valid_ref is None else valid_ref
    valid_nbr = np.ones((T, N), bool) if valid_nbr is None else valid_nbr
    travelled = np.zeros(T, np.float32) if travelled is None else np.asarray(travelled, np.float32)
    batch = WindowBatch(ranges_ref[None], valid_ref[None], ranges_nbr[None], valid_nbr[None],
                        np.zeros((1, T, 3), np.float32), travelled[None])
    ang = jnp.asarray(angles, jnp.float32)
    num = params.numeric()
    feats = window_features(*(jnp.asarray(a[0]) for a in batch), ang, num)
    J = couplings(feats.propensity, feats.sizes, feats.player)
    labels, e, _, _, n_players = classify_windows(batch, ang, num, jax.random.split(jax.random.PRNGKey(0), 1),
                                                  **static_options(params))
    for name, arr in (("d", feats.d), ("mean_d", feats.mean_d), ("sizes", feats.sizes),
                      ("propensity", feats.propensity), ("J", J), ("energy", e)):
        assert np.all(np.isfinite(np.asarray(arr))), f"{name} is not finite"
    assert np.isfinite(float(energy(J, (np.asarray(labels[0]) == 1).astype(np.int8))))
    lab = np.asarray(labels[0])
    assert lab.dtype == np.int8 and np.isin(lab, (-1, 0, 1)).all()
    return lab, int(n_players[0]), feats


WALL = 3.0 + 0.5 * np.sin(np.arange(N) / 5.0)


def test_all_static_robot_standing_still():
    lab, n, feats = _window(WALL, np.tile(WALL, (T, 1)))
    assert n == N and (lab == 0).all()
    # zero spread: sizes are 1/sigma_min, finite
    np.testing.assert_allclose(np.asarray(feats.sizes), 1.0 / Params().sigma_min, rtol=1e-6)


def test_degenerate_windows_under_the_projective_defaults():
    """The same degenerate windows through the default (projective) classifier: finite
    energies, defined labels, and the obvious answers where there is one."""
    params = Params(window=T)
    person = (np.arange(N) >= 18) & (np.arange(N) < 22)
    cases = {
        "all static": (np.tile(WALL, (T, 1)), None, None, 0),
        "all receding alike": (WALL[None, :] + 0.2 * np.arange(1, T + 1)[:, None], None, None, None),
        "no returns": (np.tile(WALL, (T, 1)), np.zeros(N, bool), None, -1),
        "companions see nothing": (np.tile(WALL, (T, 1)), None, np.zeros((T, N), bool), None),
        "person walking": (np.tile(WALL, (T, 1)) - 0.12 * np.arange(1, T + 1)[:, None] * person, None, None, None),
    }
    ang = jnp.asarray(ANGLES, jnp.float32)
    for name, (nbr, valid_ref, valid_nbr, expected) in cases.items():
        vr = np.ones(N, bool) if valid_ref is None else valid_ref
        vn = np.ones((T, N), bool) if valid_nbr is None else valid_nbr
        batch = WindowBatch(np.asarray(WALL, np.float32)[None], vr[None], np.asarray(nbr, np.float32)[None], vn[None],
                            np.zeros((1, T, 3), np.float32), np.zeros((1, T), np.float32))
        labels, e, _, _, _ = classify_windows(batch, ang, params.numeric(), jax.random.split(jax.random.PRNGKey(0), 1),
                                              **static_options(params))
        lab = np.asarray(labels[0])
        assert np.isfinite(np.asarray(e)).all(), name
        assert np.isin(lab, (-1, 0, 1)).all() and (lab[~vr] == -1).all(), name
        if expected is not None:
            assert (lab == expected).all(), (name, lab)
        if name == "person walking":
            assert (lab[person] == 1).all() and (lab[~person] == 0).all(), lab


def test_all_dynamic_alike_is_one_group_labelled_static():
    """Everything recedes alike (the odometry missed a motion): one group, so static."""
    nbr = WALL[None, :] + 0.2 * np.arange(1, T + 1)[:, None]
    lab, n, feats = _window(WALL, nbr)
    assert n == N and (np.asarray(feats.mean_d) > 1).all()  # every player starts dynamic
    assert (lab == 0).all()


def test_zero_spread_two_groups_are_told_apart():
    """Half the beams displaced by the same 0.3 m in every companion: sigma 0 everywhere."""
    moved = np.arange(N) >= N // 2
    nbr = np.tile(WALL + 0.3 * moved, (T, 1))
    lab, n, feats = _window(WALL, nbr)
    assert n == N and float(np.asarray(feats.d).std(axis=0).max()) < 1e-5
    np.testing.assert_array_equal(lab, moved.astype(np.int8))


def test_identical_points():
    same = np.full(N, 2.0)
    lab, n, _ = _window(same, np.tile(same, (T, 1)), angles=np.zeros(N))
    assert n == N and (lab == 0).all()


def test_no_players():
    lab, n, _ = _window(WALL, np.tile(WALL, (T, 1)), valid_ref=np.zeros(N, bool))
    assert n == 0 and (lab == -1).all()  # no returns: nothing to label
    for unmatched, expected in (("dynamic", 1), ("static", 0)):
        lab, n, _ = _window(WALL, np.tile(WALL, (T, 1)), valid_nbr=np.zeros((T, N), bool),
                            params=Params.paper(window=T, unmatched=unmatched))
        assert n == 0 and (lab == expected).all()  # every return unmatched


def test_one_player_is_static_whatever_its_displacement():
    only = np.zeros(N, bool)
    only[7] = True
    for shift in (0.0, 0.5):
        nbr = np.tile(WALL, (T, 1)) + shift
        lab, n, _ = _window(WALL, nbr, valid_ref=only, valid_nbr=np.tile(only, (T, 1)))
        assert n == 1 and lab[7] == 0 and (np.delete(lab, 7) == -1).all()


def test_robot_standing_still_with_a_person_walking():
    person = (np.arange(N) >= 18) & (np.arange(N) < 22)
    nbr = np.tile(WALL, (T, 1)) - 0.12 * np.arange(1, T + 1)[:, None] * person
    lab, n, _ = _window(WALL, nbr)
    assert n == N
    np.testing.assert_array_equal(lab, person.astype(np.int8))


def test_degenerate_logs_classify_without_nan():
    """Whole logs: no return at all, identical scans with the robot still, one beam."""
    S, B = 12, 30  # window 5: the shapes of the `small` log's runs (compiled once for the module)
    angles = np.linspace(-np.pi / 2, np.pi / 2, B, endpoint=False)
    ranges = np.full((S, B), 4.0, np.float32)
    poses = np.zeros((S, 3))
    stamps = np.arange(S, dtype=np.float64)
    for valid, expected in ((np.zeros((S, B), bool), -1), (np.ones((S, B), bool), 0)):
        res = classify_log(LaserLog(ranges, valid, angles, poses, stamps), Params(window=5))
        assert (res.labels == expected).all()
        assert np.isfinite(res.energy).all()
    one = np.zeros((S, B), bool)
    one[:, 3] = True
    res = classify_log(LaserLog(ranges, one, angles, poses, stamps), Params(window=5))
    assert (res.labels[:, 3] == 0).all() and (np.delete(res.labels, 3, axis=1) == -1).all()


# ------------------------------------------------------------------------------ determinism


def test_bit_identical_labels_on_repeated_runs_and_across_chunk_sizes():
    # 14 scans of 30 beams, window 5: the shapes of the `small` log's runs (one padded chunk of
    # 16, compiled once for the module), and chunks of 4 whose last is padded
    log = demo_scene(n_scans=14, n_beams=30, seed=4).log
    first = classify_log(log, Params(window=5))
    again = classify_log(log, Params(window=5))
    for name in ("labels", "map_labels", "energy", "iterations", "status", "n_players"):
        assert getattr(again, name).tobytes() == getattr(first, name).tobytes(), name  # bit for bit
    assert (first.labels == 1).any() and (first.map_labels == 1).any()  # something to keep equal
    other = classify_log(log, Params(window=5, chunk_windows=4))  # (the map pass runs in batches of the same size)
    np.testing.assert_array_equal(other.labels, first.labels)
    np.testing.assert_array_equal(other.map_labels, first.map_labels)
    # the energies are the same up to float rounding only: XLA vectorises a batch of C
    # windows differently for each C (see the README, "Errors and limits")
    np.testing.assert_allclose(other.energy, first.energy, rtol=1e-5)


def test_cli_twice_gives_identical_files(small, tmp_path):
    _, lines, _ = small
    log = _write(tmp_path / "good.log", "".join(lines))
    for name in ("a.npz", "b.npz"):
        assert runner.invoke(app, ["classify", str(log), "-o", str(tmp_path / name), "-q", *WINDOW]).exit_code == 0
    a, b = read_labels(tmp_path / "a.npz"), read_labels(tmp_path / "b.npz")
    assert a.labels.tobytes() == b.labels.tobytes() and a.params == b.params


# ------------------------------------------------------------------------------ Ctrl-C


# A shell's background job inherits SIGINT ignored, and Python then installs no handler; a user
# at a terminal has Python's default handler, which this launcher restores before running the CLI.
_LAUNCH = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
           "sys.argv = ['dynslam'] + sys.argv[1:]; runpy.run_module('dynslam_jax.cli', run_name='__main__')")


def test_ctrl_c_leaves_no_partial_output_and_a_rerun_completes(tmp_path):
    sc = demo_scene(n_scans=2000, n_beams=90, seed=0, robot_speed_mps=0.01)
    log = tmp_path / "long.log"
    write_text_log(sc.log, log)
    out = tmp_path / "long.labels.npz"
    cmd = [sys.executable, "-c", _LAUNCH, "classify", str(log), "-o", str(out)]
    # TTY_COMPATIBLE makes rich draw its progress bar (on standard error) into the pipe: the
    # count "/2000" shows that the log was read and classification has begun.
    env = dict(os.environ, PYTHONPATH=str(ROOT), TTY_COMPATIBLE="1", COLUMNS="100")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    os.set_blocking(proc.stderr.fileno(), False)
    seen, t0 = b"", time.monotonic()
    while proc.poll() is None and b"/2000" not in seen and time.monotonic() - t0 < 120:
        seen += proc.stderr.read() or b""
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=120)
    err = seen + rest
    assert proc.returncode == 130, (seen[-300:], err.decode())
    text = err.decode(errors="replace")
    assert "Traceback" not in text, text[text.find("Traceback"):][:4000]
    assert "interrupted" in text, text[-2000:]
    assert _files(tmp_path) == {"long.log"}  # no output, no temporary
    # (the rerun's classifier quick to compile and run: what is tested is that the interrupted
    # run left nothing in its way)
    rerun = subprocess.run(cmd + ["-q", *QUICK_FLAGS], capture_output=True, env=env, timeout=300)
    assert rerun.returncode == 0, rerun.stderr.decode()
    assert read_labels(out).labels.shape == (2000, 90)
    assert _files(tmp_path) == {"long.log", "long.labels.npz"}


def test_a_map_too_large_for_memory_is_refused_with_its_extent(small, tmp_path):
    """Poses far apart (5,000 km, within the reader's bound) would need a grid of ~1e16 cells."""
    _, lines, _ = small
    far = _set_field(lines[6], 4, "5e8")  # the laser x
    log = _write(tmp_path / "far.log", "".join(lines[:6]) + far + "".join(lines[7:]))
    before = _files(tmp_path)
    res = runner.invoke(app, ["map", str(log), "-o", str(tmp_path / "m"), "--no-filter"])
    assert_clean_failure(res, ["the map would be", "grid_max_cells=100000000", "grid_resolution_m"], tmp_path, before)
    res = runner.invoke(app, ["classify", str(log), "-o", str(tmp_path / "o.npz"), "-q", *WINDOW])
    assert res.exit_code == 0, res.output  # classification is relative: a far pose is just unmatched
    assert np.isin(read_labels(tmp_path / "o.npz").labels, (-1, 0, 1)).all()

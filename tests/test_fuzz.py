"""Fuzzing the readers (issue 10): on any bytes they return a valid log or raise DynslamError.

Inputs: arbitrary bytes; lines of the real logs (read here at test time, never copied) with
characters, tokens and spans mutated; a small MCAP written in the test, with bytes flipped,
cut, dropped and inserted; labels files likewise. Any other exception is a bug.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dynslam_jax import DynslamError, LaserLog
from dynslam_jax.io import read_labels, write_labels
from dynslam_jax.io.mcap import read_mcap_log, write_mcap_log
from dynslam_jax.io.text import read_text_log
from dynslam_jax.sim import demo_scene

from .conftest import DATA, missing_data

FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture],
                database=None)


def assert_valid_log(log: LaserLog) -> None:
    """What every reader promises of the LaserLog it returns."""
    s, b = log.ranges_m.shape
    assert s >= 1 and b >= 1
    assert log.ranges_m.dtype == np.float32 and log.valid.dtype == bool
    assert np.all(np.isfinite(log.ranges_m[log.valid])) and np.all(log.ranges_m[log.valid] >= 0)
    assert np.all(np.isfinite(log.laser_poses)) and np.all(np.isfinite(log.beam_angles_rad))
    assert np.all(np.isfinite(log.stamps)) and np.all(np.diff(log.stamps) > 0)


def read_or_known_error(reader, path: Path):
    try:
        log = reader(path)
    except DynslamError as err:
        text = str(err)
        assert "\n" not in text and str(path) in text
        return None
    assert_valid_log(log)
    return log


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


# ------------------------------------------------------------------------------ text logs


@FUZZ
@given(data=st.binary(max_size=2000))
def test_text_reader_on_arbitrary_bytes(work, data):
    path = work / "bytes.log"
    path.write_bytes(data)
    read_or_known_error(read_text_log, path)


@pytest.fixture(scope="module")
def real_lines() -> list[str]:
    path = DATA / "robotdata1.log"
    if missing_data(["robotdata1.log"]):
        pytest.skip(missing_data(["robotdata1.log"]))
    with open(path) as fh:  # a few dozen real lines, L and O records
        return [next(fh) for _ in range(40)]


TOKENS = ["nan", "inf", "-inf", "-1", "1e300", "1e-400", "-0", "00", "1_0", "0x1f", "\u0663", "L", "O", "#", "",
          "8191", "1e9", "\t", "\x00", "\r"]


@st.composite
def mutated_lines(draw, lines):
    out = list(lines)
    for _ in range(draw(st.integers(1, 4))):
        k = draw(st.integers(0, len(out) - 1))
        line = out[k]
        op = draw(st.sampled_from(["char", "cut", "token", "drop_token", "swap", "duplicate", "delete"]))
        i = draw(st.integers(0, max(len(line) - 1, 0)))
        if op == "char":
            out[k] = line[:i] + draw(st.characters(codec="latin-1")) + line[i + 1:]
        elif op == "cut":
            out[k] = line[:i]
        elif op == "token":
            tokens = line.split()
            j = draw(st.integers(0, max(len(tokens) - 1, 0)))
            tokens[j:j + 1] = [draw(st.sampled_from(TOKENS))]
            out[k] = " ".join(tokens) + "\n"
        elif op == "drop_token":
            tokens = line.split()
            del tokens[draw(st.integers(0, max(len(tokens) - 1, 0))):][:1]
            out[k] = " ".join(tokens) + "\n"
        elif op == "swap":
            j = draw(st.integers(0, len(out) - 1))
            out[k], out[j] = out[j], out[k]
        elif op == "duplicate":
            out.insert(k, line)
        else:
            del out[k]
            if not out:
                break
    return "".join(out)


def test_mutated_real_lines(work, real_lines):
    path = work / "mutated.log"
    path.write_text("".join(real_lines))
    assert read_text_log(path).n_scans > 5  # the unmutated lines read

    @FUZZ
    @given(text=mutated_lines(real_lines))
    def check(text):
        path.write_bytes(text.encode("utf-8"))  # non-ASCII characters become multi-byte garbage
        read_or_known_error(read_text_log, path)

    check()


# ------------------------------------------------------------------------------ MCAP


@pytest.fixture(scope="module")
def mcap_bytes(work) -> bytes:
    path = work / "small.mcap"
    write_mcap_log(demo_scene(n_scans=6, n_beams=20, seed=2).log, path)
    assert read_mcap_log(path).n_scans == 6
    return path.read_bytes()


@st.composite
def mutated_bytes(draw, data: bytes):
    b = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["flip", "truncate", "drop", "insert"]))
        i = draw(st.integers(0, max(len(b) - 1, 0)))
        if op == "flip":
            b[i] ^= draw(st.integers(1, 255))
        elif op == "truncate":
            del b[i:]
        elif op == "drop":
            del b[i:i + draw(st.integers(1, 64))]
        else:
            b[i:i] = draw(st.binary(min_size=1, max_size=16))
        if not b:
            break
    return bytes(b)


def test_mcap_reader_on_mutated_files(work, mcap_bytes):
    path = work / "mutated.mcap"

    @FUZZ
    @given(data=mutated_bytes(mcap_bytes))
    def check(data):
        path.write_bytes(data)
        read_or_known_error(read_mcap_log, path)

    check()


# ------------------------------------------------------------------------------ labels


def test_labels_reader_on_mutated_files(work):
    good = work / "good.labels.npz"
    rng = np.random.default_rng(0)
    write_labels(good, rng.integers(-1, 2, (7, 9)).astype(np.int8), np.arange(7.0), '{"window": 3}')
    data = good.read_bytes()
    path = work / "mutated.labels.npz"

    @FUZZ
    @given(data=mutated_bytes(data))
    def check(data):
        path.write_bytes(data)
        try:
            f = read_labels(path)
        except DynslamError as err:
            assert "\n" not in str(err) and str(path) in str(err)
            return
        assert f.labels.dtype == np.int8 and np.isin(f.labels, (-1, 0, 1)).all()
        assert f.stamps.shape == f.labels.shape[:1] and all(math.isfinite(t) for t in f.stamps)

    check()


def test_labels_file_whose_member_claims_encryption_is_one_line(work):
    """Found by the fuzzer: a flag bit that marks a member encrypted made zipfile raise a bare
    RuntimeError out of read_labels."""
    good = work / "good.labels.npz"
    write_labels(good, np.zeros((3, 4), np.int8), np.arange(3.0), "{}")
    data = bytearray(good.read_bytes())
    for sig, offset in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):  # local header, central directory
        at = data.find(sig)
        while at >= 0:
            data[at + offset] |= 0x01  # general purpose flag bit 0: encrypted
            at = data.find(sig, at + 4)
    bad = work / "encrypted.labels.npz"
    bad.write_bytes(bytes(data))
    with pytest.raises(DynslamError, match="not a labels file") as info:
        read_labels(bad)
    assert "\n" not in str(info.value) and str(bad) in str(info.value)

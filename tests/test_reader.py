from __future__ import annotations

import math

import numpy as np
import pytest

from dynslam_jax import LogFormatError, read_log, write_text_log
from dynslam_jax.io.text import beam_angles

from .conftest import REAL_LOGS


def test_real_logs_load_with_right_counts(real_logs):
    for name, n_scans in REAL_LOGS.items():
        log = real_logs[name]
        assert log.n_scans == n_scans
        assert log.n_beams == 180
        assert log.ranges_m.dtype == np.float32
        # centimetres became metres: every valid return is within the sensor's 80 m
        assert 0 < log.ranges_m[log.valid].max() < 80.0
        assert np.all(np.diff(log.stamps) > 0)
        assert 0.5 < log.valid.mean() <= 1.0


def test_first_record_of_robotdata1(real_logs):
    log = real_logs["robotdata1.log"]
    # L -94.234001 -139.953995 -1.342158 -88.567719 -164.303391 -1.342158 66 66 ...
    np.testing.assert_allclose(log.laser_poses[0], [-0.88567719, -1.64303391, -1.342158])
    assert log.ranges_m[0, 0] == pytest.approx(0.66)
    assert log.stamps[0] == pytest.approx(0.025466)
    np.testing.assert_allclose(log.beam_angles_rad[[0, 90, 179]], [-math.pi / 2, 0.0, math.pi / 2 - math.pi / 180])


def test_no_return_sentinel(real_logs):
    husky = real_logs["run_1.log"]  # 8000 cm means no return
    raw_max = husky.ranges_m.max()
    assert raw_max == pytest.approx(80.0)
    assert not husky.valid[husky.ranges_m >= 80.0].any()


def test_max_range_is_configurable(data_dir):
    short = read_log(data_dir / "robotdata1.log", max_range_m=5.0)
    full = read_log(data_dir / "robotdata1.log")
    assert short.valid.sum() < full.valid.sum()
    assert short.ranges_m[short.valid].max() < 5.0


def test_round_trip(tmp_path, scene):
    path = tmp_path / "scene.log"
    write_text_log(scene.log, path)
    back = read_log(path)
    assert back.n_scans == scene.log.n_scans and back.n_beams == scene.log.n_beams
    np.testing.assert_array_equal(back.valid, scene.log.valid)
    np.testing.assert_allclose(back.ranges_m[back.valid], scene.log.ranges_m[scene.log.valid], atol=1e-6)
    np.testing.assert_allclose(back.laser_poses, scene.log.laser_poses, atol=1e-8)
    np.testing.assert_allclose(back.stamps, scene.log.stamps, atol=1e-6)
    np.testing.assert_allclose(back.beam_angles_rad, beam_angles(180))


def _line(ranges="100 " * 180, stamp="1.0", pose="0 0 0 0 0 0"):
    return f"L {pose} {ranges.strip()} {stamp}\n"


GOOD = _line(stamp="1.0") + "O 1 2 0.1 1.5\n" + _line(stamp="2.0")


@pytest.mark.parametrize(
    "text, line, needle",
    [
        ("", None, "no laser scans"),
        ("# only a comment\n\n", None, "no laser scans"),
        (GOOD + "L 1 2 3\n", 4, "fields"),
        (GOOD + _line(ranges="100 " * 179, stamp="3"), 4, "188 fields here"),
        (GOOD + "O 1 2 3\n", 4, "O record has 5 fields"),
        (GOOD + _line(ranges="100 " * 179 + "abc", stamp="3"), 4, "expected numbers"),
        (GOOD + _line(ranges="100 " * 179 + "nan", stamp="3"), 4, "NaN or infinite"),
        (GOOD + _line(ranges="inf " + "100 " * 179, stamp="3"), 4, "NaN or infinite"),
        (GOOD + _line(ranges="-5 " + "100 " * 179, stamp="3"), 4, "range 1 is negative"),
        (GOOD + _line(stamp="2.0"), 4, "does not increase"),
        (GOOD + _line(stamp="1.5"), 4, "does not increase"),
        (GOOD + "X 1 2 3\n", 4, "starting with L or O"),
        (GOOD + "O 1 2 nan 4\n", 4, "NaN"),
    ],
)
def test_malformed_input_names_file_and_line(tmp_path, text, line, needle):
    path = tmp_path / "bad.log"
    path.write_text(text)
    with pytest.raises(LogFormatError) as info:
        read_log(path)
    err = info.value
    assert err.path == str(path)
    assert err.line == line
    assert needle in str(err)
    assert str(err).startswith(f"{path}:{line}:" if line else f"{path}:")
    assert "\n" not in str(err)


def test_binary_garbage(tmp_path):
    path = tmp_path / "garbage.log"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(LogFormatError, match="not a text log"):
        read_log(path)


def test_missing_file_and_unknown_extension(tmp_path):
    with pytest.raises(LogFormatError, match="no such file"):
        read_log(tmp_path / "absent.log")
    other = tmp_path / "scan.pcap"  # .bag is read since issue 17
    other.write_text(GOOD)
    with pytest.raises(LogFormatError, match="unknown log format"):
        read_log(other)


def test_comments_and_blank_lines_are_skipped(tmp_path):
    path = tmp_path / "ok.log"
    path.write_text("# header\n\n" + GOOD)
    log = read_log(path)
    assert log.n_scans == 2
    np.testing.assert_allclose(log.ranges_m, 1.0)

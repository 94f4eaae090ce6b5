"""Beam geometry from the data (issue 17) and label-preserving conversion to MCAP (issue 16)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from dynslam_jax import classify, read_labels, read_log, write_log
from dynslam_jax.cli import app
from dynslam_jax.io.text import beam_angles

from .conftest import REAL_LOGS
from .scenes import fan, room_log
from .test_rosbag import write_bag

runner = CliRunner()


def test_quarter_degree_270_degree_laser_end_to_end(tmp_path):
    """1081 beams 0.25 degrees apart over 270 degrees, as a CARMEN log and as a ROS 2 bag,
    classified from the command line: labels of the log's shape, the person found, the walls
    kept (with the beams assumed to be a half circle, 1.9% of the wall returns come out
    dynamic)."""
    n = 1081
    angles = fan(n, 1.5 * math.pi)
    log, truth = room_log(angles, n_scans=40, seed=2)
    assert (truth == 1).sum() > 100 and (truth == -1).sum() > 100
    clf, bag = tmp_path / "wide.clf", tmp_path / "wide.db3"
    write_log(log, clf)  # ROBOTLASER1 records: start angle and resolution
    write_bag(bag, log)  # LaserScan: angle_min and angle_increment
    for path in (clf, bag):
        np.testing.assert_allclose(read_log(path).beam_angles_rad, angles, atol=1e-6)
        out = tmp_path / f"{path.suffix[1:]}.npz"
        res = runner.invoke(app, ["classify", str(path), "-o", str(out), "-q", "--window", "5"])
        assert res.exit_code == 0, res.output
        lab = read_labels(out).labels
        assert lab.shape == (40, n)
        np.testing.assert_array_equal(lab == -1, truth == -1)
        assert (lab[truth == 1] == 1).mean() > 0.8
        assert (lab[truth == 0] == 0).mean() > 0.995
        maps = read_labels(out).map_labels  # the map pass on 1081 beams: the walls permanent
        np.testing.assert_array_equal(maps == -1, truth == -1)
        assert (maps[lab == 1] == 1).all() and (maps[truth == 0] == 0).mean() > 0.99


# ------------------------------------------------------------------------------ conversion


def _same_log(a, b) -> None:
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_array_equal(a.ranges_m[a.valid], b.ranges_m[b.valid])
    np.testing.assert_array_equal(a.beam_angles_rad, b.beam_angles_rad)  # exactly: not float32
    np.testing.assert_allclose(a.laser_poses, b.laser_poses, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.stamps, b.stamps)


def test_conversion_to_mcap_preserves_labels_with_no_return_beams(tmp_path):
    log, truth = room_log(beam_angles(180), n_scans=40, seed=8)
    assert (truth == -1).sum() > 200  # beams through the doorway: no return
    text = tmp_path / "room.log"
    write_log(log, text)
    mcap = tmp_path / "room.mcap"
    res = runner.invoke(app, ["convert", str(text), str(mcap)])
    assert res.exit_code == 0, res.output
    a, b = read_log(text), read_log(mcap)
    _same_log(a, b)
    assert np.all(a.ranges_m[~a.valid] >= 80) and np.all(np.isinf(b.ranges_m[~b.valid]))  # the two sentinels
    np.testing.assert_array_equal(classify(a, window=5), classify(b, window=5))


def test_real_log_and_its_mcap_give_the_same_labels(data_dir, tmp_path):
    name = "run_1.log"
    mcap = tmp_path / "run_1.mcap"
    res = runner.invoke(app, ["convert", str(data_dir / name), str(mcap)])
    assert res.exit_code == 0, res.output
    a, b = read_log(data_dir / name), read_log(mcap)
    assert a.n_scans == b.n_scans == REAL_LOGS[name]
    _same_log(a, b)
    # scans 300-599 hold the 4 beams whose labels differed when the MCAP's angles were float32
    np.testing.assert_array_equal(classify(a.slice(300, 600)), classify(b.slice(300, 600)))


@pytest.mark.parametrize("target", ["out.log", "out.clf", "out.mcap"])
def test_convert_writes_every_format_it_reads(tmp_path, target):
    log, _ = room_log(beam_angles(180), n_scans=6, seed=3)
    src = tmp_path / "in.clf"
    write_log(log, src)
    res = runner.invoke(app, ["convert", str(src), str(tmp_path / target)])
    assert res.exit_code == 0, res.output
    back = read_log(tmp_path / target)
    np.testing.assert_array_equal(back.valid, log.valid)
    np.testing.assert_allclose(back.ranges_m[back.valid], log.ranges_m[log.valid], atol=1e-5)

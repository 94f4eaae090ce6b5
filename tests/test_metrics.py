"""Per-beam scores and the score / simulate commands."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from dynslam_jax.cli import app
from dynslam_jax.errors import InputError
from dynslam_jax.io import write_labels
from dynslam_jax.metrics import format_scores, score


def test_perfect_prediction_scores_one():
    rng = np.random.default_rng(0)
    truth = rng.choice([-1, 0, 1], size=(10, 30)).astype(np.int8)
    s = score(truth, truth)
    assert s.sa == s.da == s.aa == s.precision == s.recall == s.f1 == 1.0
    assert s.n_static == int((truth == 0).sum()) and s.n_dynamic == int((truth == 1).sum())


def test_hand_made_prediction():
    truth = np.array([[0, 0, 0, 1, 1, -1]], np.int8)
    pred = np.array([[0, 1, -1, 1, 0, 1]], np.int8)  # -1 counts as removed; truth -1 is ignored
    s = score(truth, pred)
    assert s.sa == pytest.approx(1 / 3)
    assert s.da == pytest.approx(1 / 2) and s.recall == s.da
    assert s.aa == pytest.approx(math.sqrt(1 / 6))
    assert s.precision == pytest.approx(1 / 3)
    assert s.f1 == pytest.approx(0.4)
    assert (s.static_kept, s.dynamic_removed, s.static_removed) == (1, 1, 2)
    assert "33.33" in format_scores(s)


def test_no_dynamic_beam_is_not_a_number_and_json_null():
    truth = np.zeros((2, 4), np.int8)
    pred = np.array([[0, 0, 1, 0], [0, 0, 0, 0]], np.int8)
    s = score(truth, pred)
    assert s.sa == pytest.approx(7 / 8)
    assert math.isnan(s.da) and math.isnan(s.aa) and math.isnan(s.f1)
    assert s.precision == 0.0
    assert json.loads(json.dumps(s.to_dict()))["da"] is None
    with pytest.raises(InputError):
        score(truth, pred[:, :3])


def test_simulate_then_score_commands(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["simulate", "follow", "-o", str(tmp_path), "--seed", "4", "--set", "n_scans=25"])
    assert res.exit_code == 0, res.output
    truth = tmp_path / "follow-seed4.truth.npz"
    assert (tmp_path / "follow-seed4.log").exists() and (tmp_path / "follow-seed4.tum").exists()
    from dynslam_jax.io import read_labels

    t = read_labels(truth)
    pred = t.labels.copy()
    pred[pred == 1] = 0  # miss every dynamic beam
    write_labels(tmp_path / "pred.npz", pred, t.stamps, "{}")
    res = runner.invoke(app, ["score", str(truth), str(tmp_path / "pred.npz"), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["sa"] == 1.0 and out["da"] == 0.0 and out["precision"] is None
    res = runner.invoke(app, ["score", str(truth), str(tmp_path / "pred.npz")])
    assert "SA  static kept" in res.output
    res = runner.invoke(app, ["score", str(truth), str(tmp_path / "missing.npz")])
    assert res.exit_code == 1 and "no such labels file" in res.output
    res = runner.invoke(app, ["simulate", "follow", "-o", str(tmp_path), "--set", "gap_m"])
    assert res.exit_code == 1

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from dynslam_jax import ConfigError, InputError, NumericParams, Params, classify, classify_log
from dynslam_jax.cli import app
from dynslam_jax.config import NUMERIC_UNITS
from dynslam_jax.core.windows import relative_poses, window_indices
from dynslam_jax.pipeline import classify_windows
from dynslam_jax.sim import make_scene

runner = CliRunner()


@pytest.mark.parametrize("n, t", [(21, 20), (30, 20), (100, 5), (2, 1)])
def test_every_scan_is_a_reference_with_t_distinct_companions(n, t):
    ref, nbr = window_indices(n, t)
    np.testing.assert_array_equal(ref, np.arange(n))
    assert nbr.shape == (n, t)
    for k in range(n):
        assert len(set(nbr[k])) == t and k not in nbr[k]
        assert nbr[k].min() >= 0 and nbr[k].max() < n
    # forward windows where they fit
    np.testing.assert_array_equal(nbr[0], np.arange(1, t + 1))


def test_log_shorter_than_window_is_an_error(scene):
    with pytest.raises(InputError, match="at least 41 scans"):
        classify(scene.log, window=40)


def test_relative_poses_invert_the_composition():
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(-500, 500, (10, 2)), rng.uniform(-np.pi, np.pi, 10)])
    rel = relative_poses(poses, np.array([0]), np.arange(1, 10)[None, :])  # (1, 9, 3)
    # recompose: pose_j = pose_0 (+) rel_j
    c, s = np.cos(poses[0, 2]), np.sin(poses[0, 2])
    xy = poses[0, :2] + np.column_stack([c * rel[0, :, 0] - s * rel[0, :, 1], s * rel[0, :, 0] + c * rel[0, :, 1]])
    np.testing.assert_allclose(xy, poses[1:, :2], atol=1e-9)
    np.testing.assert_allclose(np.cos(poses[0, 2] + rel[0, :, 2]), np.cos(poses[1:, 2]), atol=1e-12)


def test_one_compilation_per_shape(real_logs):
    log = real_logs["robotdata1.log"]
    params = Params(chunk_windows=32)
    classify_log(log.slice(0, 100), params)
    before = classify_windows._cache_size()
    # another log (length) with the same beam count, and other numeric parameters
    classify_log(log.slice(200, 333), params)
    classify_log(real_logs["run_1.log"].slice(0, 77), params.replace(delta0_m=0.08, gate_radius_m=0.7, init_threshold=1.5))
    assert classify_windows._cache_size() == before
    # a static parameter does compile anew
    classify_log(log.slice(0, 100), params.replace(init="paper"))
    assert classify_windows._cache_size() == before + 1


def test_numeric_params_change_results_without_recompiling(real_logs):
    log = real_logs["run_1.log"].slice(0, 64)
    a = classify(log, delta0_m=0.05)
    b = classify(log, delta0_m=0.1)
    assert (a != b).any()


def test_a_threshold_no_displacement_can_reach_is_refused(tmp_path):
    """d <= gate / delta0, so a start threshold at or above it labels nothing dynamic: classify
    refuses it (the library and the CLI, before reading); a sweep may cross such points."""
    bad = Params(gate_radius_m=0.5, delta0_m=0.2, init_threshold=3.0)
    assert bad.unreachable().startswith("parameters gate_radius_m=0.5 / delta0_m=0.2 = 2.5 <= init_threshold=3.0")
    assert Params(gate_radius_m=0.5, delta0_m=0.2, init_threshold=2.4).unreachable() is None
    assert bad.replace(init="paper").unreachable() is None  # no threshold start
    assert Params().unreachable() is None and Params.clouds().unreachable() is None
    log = make_scene("corridor", 0, n_scans=12).log
    with pytest.raises(ConfigError, match="no displacement can reach the threshold"):
        classify_log(log, bad)
    res = runner.invoke(app, ["classify", str(tmp_path / "missing.log"), "-o", str(tmp_path / "o.npz"),
                              "--gate-radius-m", "0.5", "--delta0-m", "0.2", "--init-threshold", "3"])
    assert res.exit_code == 1 and "no displacement can reach the threshold" in res.output
    assert not (tmp_path / "o.npz").exists()
    assert Params.clouds(window=3).window == 3 and Params.clouds().delta0_m == 0.03


def test_params_validation_and_files(tmp_path):
    with pytest.raises(ConfigError, match="solver"):
        Params(solver="nope")
    with pytest.raises(ConfigError, match="delta0_m"):
        Params(delta0_m=0.0)
    with pytest.raises(ConfigError, match="unmatched"):
        Params(unmatched="maybe")
    with pytest.raises(ConfigError, match="unknown parameter"):
        Params().replace(colour="red")
    cfg = tmp_path / "p.json"
    cfg.write_text(json.dumps({"window": 7, "delta0_m": 0.1}))
    p = Params.from_file(cfg)
    assert p.window == 7 and p.delta0_m == 0.1 and p.gate_radius_m == Params().gate_radius_m
    toml = tmp_path / "p.toml"
    toml.write_text("window = 9\nsolver = 'icm'\n")
    assert Params.from_file(toml).window == 9
    assert Params.from_dict(json.loads(p.to_json())) == p
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ConfigError, match="bad.json"):
        Params.from_file(bad)
    bad.write_text(json.dumps({"window": "many"}))
    with pytest.raises(ConfigError, match="window"):
        Params.from_file(bad)


def test_numeric_params_are_the_non_static_fields():
    non_static = {name for name, _, static, _ in Params.describe() if not static}
    assert set(NumericParams._fields) <= non_static
    assert set(NUMERIC_UNITS) == set(NumericParams._fields)  # every one has a unit for `sweep --list`
    # the rest are read by the numpy mapper or the point labels, never by the compiled classifier
    mapping = ("icp_", "kiss_", "map_", "grid_", "point_label_")
    assert all(name.startswith(mapping) for name in non_static - set(NumericParams._fields))


def test_all_invalid_scans_give_no_nan(scene):
    import dataclasses

    log = dataclasses.replace(scene.log, valid=scene.log.valid.copy())
    log.valid[5:12] = False  # scans with no return at all
    res = classify_log(log, Params(window=5))
    assert np.all(res.labels[5:12] == -1)
    assert np.all(np.isfinite(res.energy))
    assert np.isin(res.labels, (-1, 0, 1)).all()

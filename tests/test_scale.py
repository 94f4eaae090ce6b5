"""Sweeps in one compiled program, sharding across devices, memory-bounded chunks, many logs."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from dynslam_jax import ConfigError, NumericParams, Params, classify_log, read_labels, write_text_log
from dynslam_jax.batch import is_finished
from dynslam_jax.cli import app
from dynslam_jax.metrics import score
from dynslam_jax.pipeline import chunk_for, classify_log_sweep, classify_windows_sweep, grid_chunk_for, window_bytes
from dynslam_jax.sweep import grid_numeric, parse_grid

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
SWEEP_GRID = ["delta0_m=0.03:0.2:2", "init_threshold=0.8:1.6:2"]  # 4 points: one compiled sweep for the module


@pytest.fixture(scope="module")
def labelled(tmp_path_factory):
    """A small simulated crowd, written as the simulator writes it (log + truth beside it)."""
    from dynslam_jax.sim import make_scene, write_scene

    d = tmp_path_factory.mktemp("scenes")
    sc = make_scene("crowd", 2, n_scans=40)  # 40 windows: the batch shape of the other tests
    paths = write_scene(sc, d, "crowd-seed2", {"scene": "crowd", "seed": 2})
    return sc, paths


def _point_params(params, grid, k):
    return params.replace(**{n: float(v) for n, v in zip(grid.names, grid.points()[k])})


# --------------------------------------------------------------------------- sweeps


def test_sweep_is_one_program_and_each_point_equals_a_separate_run(scene):
    params = Params(window=5)
    grid = parse_grid(SWEEP_GRID, params)
    assert grid.shape == (2, 2) and grid.points().shape == (4, 2)
    res = classify_log_sweep(scene.log, params, grid_numeric(params, grid))
    n_programs = classify_windows_sweep._cache_size()
    # other values, and a grid chunked because of the memory budget: the same program
    # whenever the batch shape is the same
    grid2 = parse_grid(["delta0_m=0.04:0.3:2", "init_threshold=0.5:2.0:2"], params)
    classify_log_sweep(scene.log.slice(0, 33), params, grid_numeric(params, grid2))
    assert classify_windows_sweep._cache_size() == n_programs
    assert res.labels.shape == (4, scene.log.n_scans, scene.log.n_beams)
    shares = []
    for k in range(4):
        alone = classify_log(scene.log, _point_params(params, grid, k))
        np.testing.assert_array_equal(res.labels[k], alone.labels)
        np.testing.assert_array_equal(res.iterations[k], alone.iterations)
        np.testing.assert_allclose(res.energy[k], alone.energy, rtol=2e-4, atol=1e-3)  # float32 sums of ~n^2 terms
        shares.append((alone.labels == 1).mean())
    assert len(set(shares)) > 1  # the grid points do differ


def test_grid_chunked_by_the_memory_budget_gives_the_same_labels(scene):
    params = Params(window=5, chunk_windows=8)
    grid = parse_grid(["gate_radius_m=0.5:1.5:5"], params)
    num = grid_numeric(params, grid)
    whole = classify_log_sweep(scene.log, params, num)
    tight = params.replace(chunk_memory_mb=3)  # 3 MiB: 3 windows x 1 grid point of 180 beams
    assert grid_chunk_for(180, 5, chunk_for(180, tight), tight) == 1
    split = classify_log_sweep(scene.log, tight, num)
    np.testing.assert_array_equal(whole.labels, split.labels)


def test_memory_budget_picks_the_chunks_whatever_the_log_length():
    p = Params(chunk_memory_mb=64, chunk_windows=128)
    per = window_bytes(180)
    w = chunk_for(180, p)
    assert w * per <= 64 * 2**20 < (w + 1) * per
    # two devices: a multiple of two, each device's share within the budget
    w2 = chunk_for(180, p, devices=2)
    assert w2 % 2 == 0 and (w2 // 2) * per <= 64 * 2**20
    assert chunk_for(4096, p, devices=3) == 3  # at least one window per device
    for n_grid in (1, 7, 64, 1000):
        g = grid_chunk_for(180, n_grid, w, p)
        assert 1 <= g <= n_grid
        assert g == 1 or g * w * per <= 64 * 2**20
        assert -(-n_grid // g) * g - n_grid < -(-n_grid // g)  # the last chunk is barely padded
    assert chunk_for(180, Params()) == 128 and grid_chunk_for(180, 64, 128, Params()) == 8


def test_parse_grid_rejects_what_it_cannot_sweep():
    for spec, match in [
        ("window=1:5:3", "static"),
        ("colour=1:2:2", "not a parameter"),
        ("delta0_m=0.1:0.2", "NAME=LO:HI:N"),
        ("delta0_m=0:0.2:3", "delta0_m"),
        ("delta0_m=a:0.2:3", "numbers"),
        ("delta0_m=0.1:0.2:0", "N >= 1"),
    ]:
        with pytest.raises(ConfigError, match=match):
            parse_grid([spec])
    with pytest.raises(ConfigError, match="twice"):
        parse_grid(["delta0_m=0.1:0.2:2", "delta0_m=0.1:0.3:2"])
    g = parse_grid(["sigma_min=0.01:0.01:1"])
    num = grid_numeric(Params(), g)
    assert set(num._fields) == set(NumericParams._fields) and all(np.shape(f) == (1,) for f in num)


def test_sweep_command_labelled_writes_csv_json_and_heatmap(labelled, tmp_path):
    sc, paths = labelled
    out = tmp_path / "s.csv"
    r = runner.invoke(app, ["sweep", str(paths["log"]), "-g", "delta0_m=0.03:0.12:2", "-g", "gate_radius_m=0.6:1.2:2",
                            "-o", str(out), "--set", "window=5", "-q"])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 4 and {"sa", "da", "aa", "dynamic_share", "mean_energy"} <= set(rows[0])
    doc = json.loads(out.with_suffix(".json").read_text())
    assert doc["labelled"] and doc["grid"]["delta0_m"] == [0.03, 0.12] and doc["params"]["window"] == 5
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a row equals scoring a separate classify run at that grid point
    from dynslam_jax import read_log

    log = read_log(paths["log"])
    row = rows[3]
    alone = classify_log(log, Params(window=5, delta0_m=float(row["delta0_m"]), gate_radius_m=float(row["gate_radius_m"])))
    s = score(sc.truth, alone.labels)
    # The same up to rounding: the batched program may sum in another order, which in a rare
    # window leads the greedy solver to another local minimum (here 16 of 7200 beams).
    assert float(row["aa"]) == pytest.approx(s.aa, abs=5e-3)
    assert float(row["dynamic_share"]) == pytest.approx((alone.labels == 1).sum() / (alone.labels >= 0).sum(), abs=5e-3)
    assert "best AA" in r.output


def test_sweep_command_unlabelled_and_list(scene, tmp_path):
    log = tmp_path / "plain.log"
    write_text_log(scene.log, log)
    out = tmp_path / "p.csv"
    r = runner.invoke(app, ["sweep", str(log), "-g", "init_threshold=0.5:2:4", "-o", str(out), "--set", "window=5", "-q"])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 4 and "aa" not in rows[0] and "dynamic_share" in rows[0]
    assert not out.with_suffix(".png").exists()  # 1-D grid: no heatmap
    r = runner.invoke(app, ["sweep", "--list"])
    assert r.exit_code == 0
    lines = r.output.strip().splitlines()
    assert len(lines) == len(NumericParams._fields)
    assert lines[0].startswith(f"gate_radius_m = {Params().gate_radius_m!r} (m)")
    r = runner.invoke(app, ["sweep", str(log), "-g", "window=1:3:3", "-o", str(out)])
    assert r.exit_code == 1 and "static" in r.output and "Traceback" not in r.output


# --------------------------------------------------------------------------- devices

_TWO_DEVICES = f"GRID = {SWEEP_GRID!r}\n" + textwrap.dedent("""
    import sys
    import numpy as np
    import jax
    assert jax.device_count() == 2, jax.devices()
    from dynslam_jax import Params, classify_log
    from dynslam_jax.pipeline import _place, classify_log_sweep, window_mesh
    from dynslam_jax.sim import demo_scene
    from dynslam_jax.sweep import grid_numeric, parse_grid
    mesh = window_mesh(0)
    assert mesh is not None and mesh.size == 2
    assert len(_place(np.zeros((4, 3)), mesh).sharding.device_set) == 2
    log = demo_scene(n_scans=40, seed=3).log
    params = Params(window=5)  # 40 windows: one chunk of 64, padded, 32 on each device
    res = classify_log(log, params)
    sweep = classify_log_sweep(log, params, grid_numeric(params, parse_grid(GRID, params)))
    np.savez(sys.argv[1], labels=res.labels, energy=res.energy, sweep=sweep.labels, maps=res.map_labels)
""")


def test_two_devices_give_the_labels_of_one(scene, tmp_path):
    out = tmp_path / "two.npz"
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", _TWO_DEVICES, str(out)], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    two = np.load(out)
    # the one-device runs have the shapes of test_sweep_is_one_program_... (compiled once)
    params = Params(window=5)
    one = classify_log(scene.log, params)
    np.testing.assert_array_equal(two["labels"], one.labels)
    np.testing.assert_array_equal(two["maps"], one.map_labels)  # the map pass, split across the devices too
    # energies: the same up to float32 rounding (each device vectorises its half-batch its own way)
    np.testing.assert_allclose(two["energy"], one.energy, rtol=1e-5, atol=1e-6)
    sweep = classify_log_sweep(scene.log, params, grid_numeric(params, parse_grid(SWEEP_GRID, params)))
    np.testing.assert_array_equal(two["sweep"], sweep.labels)


def test_more_devices_than_there_are_is_an_error(scene):
    with pytest.raises(ConfigError, match="devices=64"):
        classify_log(scene.log, Params(window=5, devices=64))


# --------------------------------------------------------------------------- many logs


@pytest.fixture()
def fleet(tmp_path, scene):
    d = tmp_path / "logs"
    d.mkdir()
    write_text_log(scene.log, d / "a.log")
    write_text_log(scene.log.slice(0, 33), d / "b.log")  # 33 windows: the same compiled shape as 40
    (d / "bad.log").write_text("L 1 2 3\n")
    (d / "notes.md").write_text("not a log\n")
    return d


def test_directory_with_a_process_pool_skip_and_force(fleet, tmp_path, scene):
    out = tmp_path / "out"
    args = ["classify", str(fleet), "-o", str(out), "-q", "--window", "5", "--no-map-labels"]  # (map labels: elsewhere)
    r = runner.invoke(app, args + ["--jobs", "2"])
    assert r.exit_code == 1, r.output  # bad.log failed
    assert "bad.log:1:" in r.output and "3 logs: 2 classified, 0 skipped, 1 failed" in r.output
    assert sorted(p.name for p in out.iterdir()) == ["a.labels.npz", "b.labels.npz"]
    a = read_labels(out / "a.labels.npz")
    np.testing.assert_array_equal(a.labels, classify_log(scene.log, Params(window=5, map_labels=False)).labels)
    assert a.map_labels is None
    assert read_labels(out / "b.labels.npz").labels.shape == (33, 180)
    # a re-run skips the finished outputs and says so; bad.log is tried again
    stamp = (out / "a.labels.npz").stat().st_mtime_ns
    r = runner.invoke(app, args + ["--jobs", "1"])
    assert r.exit_code == 1
    assert "skipped a.log" in r.output and "skipped b.log" in r.output and "bad.log:1:" in r.output
    assert (out / "a.labels.npz").stat().st_mtime_ns == stamp
    # an output of other parameters is not finished (the batching ones do not count)
    done = Params(window=5, map_labels=False)
    assert is_finished(out / "a.labels.npz", done) and is_finished(out / "a.labels.npz", done.replace(chunk_windows=7))
    assert not is_finished(out / "a.labels.npz", done.replace(window=6))
    assert not is_finished(out / "a.labels.npz", done.replace(delta0_m=0.06))
    # --force redoes them
    r = runner.invoke(app, args + ["--jobs", "1", "--force"])
    assert "skipped a.log" not in r.output and "3 logs: 2 classified, 0 skipped, 1 failed" in r.output
    assert (out / "a.labels.npz").stat().st_mtime_ns != stamp


def test_glob_pattern_and_single_log_unchanged(fleet, tmp_path):
    out = tmp_path / "g"
    r = runner.invoke(app, ["classify", str(fleet / "[ab].log"), "-o", str(out), "-q", "--window", "5"])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == ["a.labels.npz", "b.labels.npz"]
    assert "total (2)" in r.output
    r = runner.invoke(app, ["classify", str(fleet / "*.nothing"), "-o", str(out), "-q"])
    assert r.exit_code == 1 and "matches no log file" in r.output
    # one log: one .npz, one line, no table (as before)
    one = tmp_path / "a.npz"
    r = runner.invoke(app, ["classify", str(fleet / "a.log"), "-o", str(one), "-q", "--window", "5"])
    assert r.exit_code == 0 and one.exists() and "total" not in r.output


def test_ray_missing_is_a_clear_error(fleet, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    r = runner.invoke(app, ["classify", str(fleet), "-o", str(tmp_path / "o"), "-q", "--ray"])
    assert r.exit_code == 1 and "pip install 'dynslam-jax[ray]'" in r.output and "Traceback" not in r.output


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # ray.init starts its daemons (fork + exec)
def test_ray_runs_one_task_per_log(fleet, tmp_path, scene):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)  # the workers inherit PYTHONPATH
    try:
        out = tmp_path / "r"
        r = runner.invoke(app, ["classify", str(fleet), "-o", str(out), "-q", "--window", "5", "--ray"])
    finally:
        ray.shutdown()
    assert r.exit_code == 1, r.output
    assert "bad.log:1:" in r.output and "2 classified" in r.output
    np.testing.assert_array_equal(read_labels(out / "a.labels.npz").labels,
                                  classify_log(scene.log, Params(window=5)).labels)


def test_what_changes_nothing_is_named_and_refused(tmp_path):
    """Parameters the configuration ignores: Params.inert() names them, sweep and tune refuse
    them, dynslam params and sweep --list mark them."""
    from typer.testing import CliRunner

    from dynslam_jax.cli import app
    from dynslam_jax.errors import ConfigError
    from dynslam_jax.tune import tune

    d = Params()
    assert {"max_sweeps", "init", "mf_prior"} <= set(d.inert())
    assert "init_threshold" not in d.inert()  # the field thresholds it under every solver
    off = d.replace(field_weight=0.0)
    assert "init_threshold" in off.inert() and "field_cap" in off.inert()
    assert "init_threshold" not in off.replace(solver="icm").inert()
    assert {"field_weight", "smooth_weight"} <= set(d.replace(solver="threshold").inert())
    assert "delta_per_range" in Params.paper().inert() and "pose_kernel_m" in Params.paper().inert()
    with pytest.raises(ConfigError, match="changes nothing"):
        parse_grid(["field_cap=1:3:2"], off)
    parse_grid(["field_cap=1:3:2"], d)  # acts with the field on
    with pytest.raises(ConfigError, match="changes nothing"):
        tune([], off, names=("field_cap",), steps=1)
    runner = CliRunner()
    res = runner.invoke(app, ["params"])
    assert res.exit_code == 0 and "max_sweeps = 10  [recompiles]  [inert:" in res.output
    res = runner.invoke(app, ["sweep", "--list", "--set", "field_weight=0"])
    assert res.exit_code == 0 and any(l.startswith("field_cap") and "[inert:" in l for l in res.output.splitlines())

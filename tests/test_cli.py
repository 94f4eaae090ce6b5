from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from dynslam_jax import Params, read_labels, write_text_log
from dynslam_jax.cli import app

from .conftest import REAL_LOGS

runner = CliRunner()


def test_classify_both_real_logs_end_to_end(data_dir, tmp_path):
    out = tmp_path / "labels"
    logs = [str(data_dir / name) for name in REAL_LOGS]
    result = runner.invoke(app, ["classify", *logs, "-o", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    for name, n_scans in REAL_LOGS.items():
        f = read_labels(out / f"{name.removesuffix('.log')}.labels.npz")
        assert f.labels.shape == (n_scans, 180) and f.labels.dtype == np.int8
        assert np.isin(f.labels, (-1, 0, 1)).all()
        assert f.stamps.dtype == np.float64 and f.stamps.shape == (n_scans,)
        assert f.params["window"] == 20 and f.params["solver"] == Params().solver
        assert (f.labels >= 0).mean() > 0.5  # every returned beam is labelled 0 or 1


def test_classify_one_log_with_flags_and_config(scene, tmp_path):
    log = tmp_path / "scene.log"
    write_text_log(scene.log, log)
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"window": 6, "delta0_m": 0.07}))
    out = tmp_path / "scene.labels.npz"
    result = runner.invoke(app, ["classify", str(log), "-o", str(out), "-c", str(cfg), "--window", "5", "-q"])
    assert result.exit_code == 0, result.output
    f = read_labels(out)
    assert f.params["window"] == 5 and f.params["delta0_m"] == pytest.approx(0.07)
    assert f.labels.shape == scene.truth.shape
    np.testing.assert_array_equal(f.labels == -1, scene.truth == -1)


def test_missing_file_exits_1_with_one_line_and_no_output(tmp_path):
    out = tmp_path / "x.npz"
    result = runner.invoke(app, ["classify", str(tmp_path / "absent.log"), "-o", str(out), "-q"])
    assert result.exit_code == 1
    assert "absent.log: no such file" in result.output
    assert "Traceback" not in result.output
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_bad_line_exits_1_naming_file_and_line(tmp_path, scene):
    log = tmp_path / "bad.log"
    write_text_log(scene.log, log)
    lines = log.read_text().splitlines()
    lines[7] = lines[7].replace(" ", " x", 1)
    log.write_text("\n".join(lines) + "\n")
    out = tmp_path / "bad.labels.npz"
    result = runner.invoke(app, ["classify", str(log), "-o", str(out), "-q"])
    assert result.exit_code == 1
    assert f"{log}:8:" in result.output and "expected numbers" in result.output
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.log"]


def test_bad_parameter_and_bad_config_exit_1(tmp_path, scene):
    log = tmp_path / "s.log"
    write_text_log(scene.log, log)
    result = runner.invoke(app, ["classify", str(log), "-o", str(tmp_path / "o.npz"), "--solver", "magic"])
    assert result.exit_code == 1 and "solver" in result.output
    cfg = tmp_path / "c.json"
    cfg.write_text("[1, 2]")
    result = runner.invoke(app, ["classify", str(log), "-o", str(tmp_path / "o.npz"), "-c", str(cfg)])
    assert result.exit_code == 1 and "c.json" in result.output
    assert not (tmp_path / "o.npz").exists()


def test_one_bad_log_among_several_still_writes_the_others(tmp_path, scene):
    good = tmp_path / "good.log"
    write_text_log(scene.log, good)
    bad = tmp_path / "bad.log"
    bad.write_text("L 1 2 3\n")
    out = tmp_path / "out"
    result = runner.invoke(app, ["classify", str(good), str(bad), "-o", str(out), "-q", "--window", "5"])
    assert result.exit_code == 1
    assert "bad.log:1:" in result.output
    assert sorted(p.name for p in out.iterdir()) == ["good.labels.npz"]


def test_demo(tmp_path):
    result = runner.invoke(app, ["demo", "-o", str(tmp_path / "demo")])
    assert result.exit_code == 0, result.output
    assert "truly dynamic" in result.stdout
    for phase in ("generating", "classifying", "map labels", "drawing"):  # never silent, on stderr
        assert f"demo: {phase}" in result.stderr, result.stderr
    png = tmp_path / "demo" / "demo.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    f = read_labels(tmp_path / "demo" / "demo.labels.npz")
    assert f.labels.shape == (80, 180)


def test_params_command_lists_every_parameter():
    result = runner.invoke(app, ["params"])
    assert result.exit_code == 0
    for name in ("window", "gate_radius_m", "delta0_m", "solver"):
        assert name in result.output


def test_help_texts_name_only_commands_that_exist_and_every_reader():
    """Each command's help (its text and every option's) names only commands that exist, and
    every log argument lists every registered reader."""
    import re

    import typer.main

    from dynslam_jax.io import READERS

    group = typer.main.get_command(app)
    names = set(group.commands)
    texts = {"": group.help or ""}
    for name, cmd in group.commands.items():
        texts[name] = "\n".join([cmd.help or ""] + [getattr(p, "help", None) or "" for p in cmd.params])
    for name, text in texts.items():
        for found in re.findall(r"`?dynslam ([a-z][a-z0-9-]*)", text):
            assert found in names, f"dynslam {name} --help names 'dynslam {found}', which does not exist"
    log_args = [(name, p) for name, cmd in group.commands.items() for p in cmd.params
                if p.param_type_name == "argument" and p.name in ("logs", "log", "log_path") and name != "show"]
    assert {name for name, _ in log_args} >= {"classify", "sweep", "map", "stream", "convert"}
    for name, p in log_args:
        listed = set(re.findall(r"\.[a-z0-9]+\b", p.help))
        assert set(READERS) <= listed, f"dynslam {name}: {p.name} lists {sorted(listed)}, not every reader"
        assert "bag directory" in p.help

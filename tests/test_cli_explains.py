"""A CLI that explains itself (issue 17): help texts, parameters by stage, suggestions for
unknown parameters, progress with phases, pictures a user can inspect, small output fixes."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from dynslam_jax import ConfigError, Params, write_log
from dynslam_jax.cli import PARAM_STAGES, app, param_stages
from dynslam_jax.io import write_labels
from dynslam_jax.io.text import beam_angles

from .scenes import room_log

runner = CliRunner()
COMMANDS = [c.name or c.callback.__name__ for c in app.registered_commands]
ANSI = re.compile(r"\x1b\[[0-9;?]*[a-zA-Z]")


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    """A 40-scan room log (180 beams) and its truth: classified with --window 5, the shape the
    other CLI tests compile too."""
    log, truth = room_log(beam_angles(180), n_scans=40, seed=9)
    path = tmp_path_factory.mktemp("room") / "room.log"
    write_log(log, path)
    return path, log, truth


# ------------------------------------------------------------------------------ help


@pytest.mark.parametrize("columns", ["80", "120"])
@pytest.mark.parametrize("command", COMMANDS)
def test_every_help_has_an_example_and_nothing_cut(command, columns):
    res = runner.invoke(app, [command, "--help"], env={"COLUMNS": columns})
    assert res.exit_code == 0, res.output
    assert re.search(r"Examples?\s", res.output), f"{command} --help has no example"
    assert "…" not in res.output, f"{command} --help cuts a default or a name at {columns} columns"
    assert "<bool>" not in res.output
    assert max(len(line) for line in res.output.splitlines()) <= int(columns)
    # the description wraps at the terminal's width, not at the docstring's line breaks, and
    # no example line runs over into the next one
    text = res.output.split("╭")[0].splitlines()
    for line, nxt in zip(text, text[1:]):
        if not nxt.strip() or nxt.startswith("   "):
            continue
        assert not (line.strip() and line.startswith("   ")), f"{command}: example wraps at {columns}: {line!r} / {nxt!r}"
        if line.strip():
            fits = len(line.rstrip()) + 1 + len(nxt.split()[0]) < int(columns)
            assert not fits, f"{command}: line broken mid-phrase at {columns}: {line!r} / {nxt!r}"


def test_top_level_help_lists_every_command_without_types_for_flags():
    res = runner.invoke(app, ["--help"], env={"COLUMNS": "100"})
    assert res.exit_code == 0 and "<bool>" not in res.output and "…" not in res.output
    for command in COMMANDS:
        assert f" {command} " in res.output


def test_help_does_not_import_jax_numpy_or_the_readers():
    """--help starts in a few tenths of a second: no JAX, no numpy, no log readers (mcap)."""
    import subprocess
    import sys

    heavy = ("jax", "numpy", "mcap", "dynslam_jax.io")
    code = ("import sys\nfrom typer.testing import CliRunner\nfrom dynslam_jax.cli import app\n"
            "for args in (['--help'], ['classify', '--help'], ['map', '--help']):\n"
            "    res = CliRunner().invoke(app, args)\n    assert res.exit_code == 0, res.output\n"
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r} or m.startswith('dynslam_jax.io')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", f"dynslam --help or a command's help imports {out.stdout.strip()}"


def test_help_lists_the_new_formats_and_the_laser_option():
    res = runner.invoke(app, ["convert", "--help"], env={"COLUMNS": "120"})
    for needle in (".bag", ".db3", "CARMEN", "--laser"):
        assert needle in res.output
    res = runner.invoke(app, ["classify", "--help"], env={"COLUMNS": "120"})
    assert "--laser" in res.output and "ROBOTLASER1" in res.output and "--plot" in res.output


# ------------------------------------------------------------------------------ params


def test_params_by_stage_with_the_tags_explained():
    res = runner.invoke(app, ["params"])
    assert res.exit_code == 0
    out = res.output
    assert "(static)" not in out
    assert "Tags: [recompiles]" in out and "[sweep]" in out
    headings = [h for h, _ in param_stages()]
    present = [h for h, first in PARAM_STAGES if first in {f for f, *_ in Params.describe()}]
    assert headings == present
    listed = re.findall(r"^  (\w+) = ", out, flags=re.M)
    assert listed == [name for name, *_ in Params.describe()]  # each once, in order
    assert re.search(r"^  unmatched = 'static'  \[recompiles\]$", out, flags=re.M)
    assert re.search(rf"^  delta0_m = {re.escape(repr(Params().delta0_m))}  \[sweep\]$", out, flags=re.M)
    assert re.search(r"^  icp_kernel_m = 0\.05$", out, flags=re.M)  # mapping: never compiled
    # a stage heading precedes its parameters
    assert out.index("\nfeatures\n") < out.index("  delta0_m = ") < out.index("\nmapping")


def test_unknown_parameters_get_a_suggestion(tmp_path, room):
    with pytest.raises(ConfigError, match=r"^unknown parameter delta0; did you mean delta0_m\?$"):
        Params().replace(delta0=0.1)
    with pytest.raises(ConfigError, match=r"^cfg: unknown parameters delta0 \(did you mean delta0_m\?\), zzz; see dynslam params$"):
        Params.from_dict({"delta0": 0.1, "zzz": 1}, source="cfg")
    res = runner.invoke(app, ["sweep", str(room[0]), "--grid", "delta0_m=0.02:0.04:2", "-o", str(tmp_path / "s.csv"),
                              "--set", "windw=5"])
    assert res.exit_code == 1 and "--set: unknown parameter windw; did you mean window?" in res.output
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({"gate_radius": 1.0}))
    res = runner.invoke(app, ["classify", str(room[0]), "-o", str(tmp_path / "o.npz"), "-c", str(cfg)])
    assert res.exit_code == 1 and "unknown parameter gate_radius; did you mean gate_radius_m?" in res.output
    assert not (tmp_path / "o.npz").exists()


def test_set_reads_on_off_parameters_as_words():
    """--set gives strings: every command's --set (sweep, stream) goes through Params.from_dict,
    which reads true/false for an on/off parameter and refuses anything else."""
    from dynslam_jax.cli import set_params as _set_params

    assert _set_params(Params(), ["pair_normalise=false", "window=7"]).pair_normalise is False
    assert _set_params(Params(pair_normalise=False), ["pair_normalise=True"]).pair_normalise is True
    with pytest.raises(ConfigError, match=r"^--set: parameter pair_normalise='maybe': expected true or false$"):
        _set_params(Params(), ["pair_normalise=maybe"])
    res = runner.invoke(app, ["sweep", "--list", "--set", "pair_normalise=false"])
    assert res.exit_code == 0, res.output


# ------------------------------------------------------------------------------ progress


def _frames(output: str) -> list[str]:
    """The progress display's successive lines, control codes removed."""
    return [line.strip() for line in re.split(r"[\r\n]", ANSI.sub("", output)) if line.strip()]


def test_classify_progress_names_phases_and_counts_scans_to_the_total(tmp_path):
    log, _ = room_log(beam_angles(180), n_scans=150, seed=1)
    path = tmp_path / "long.log"
    write_log(log, path)
    res = runner.invoke(app, ["classify", str(path), "-o", str(tmp_path / "l.npz"), "--window", "5",
                              "--chunk-windows", "64"], env={"FORCE_COLOR": "1", "COLUMNS": "120"})
    assert res.exit_code == 0, res.output
    frames = _frames(res.output)
    phases = [f.split()[1] for f in frames if f.startswith("long.log ") and len(f.split()) > 1]
    order = [p for k, p in enumerate(phases) if k == 0 or p != phases[k - 1]]
    assert order[:6] == ["starting", "reading", "compiling", "classifying", "map", "writing"], order  # 'map labels'
    counts = [tuple(map(int, m)) for m in re.findall(r"(\d+)/(\d+) scans", "\n".join(frames))]
    assert {t for _, t in counts} == {150}  # counted in scans, never '?'
    assert (64, 150) in counts and (128, 150) in counts and counts[-1] == (150, 150)  # reaches the total
    assert "/?" not in res.output
    assert "long.log: 150 scans" in res.output


def test_progress_goes_to_stderr_as_plain_lines_when_not_a_terminal(tmp_path, room):
    """Piped (no terminal): one plain progress line per phase on standard error, no bar; the
    result line on standard output only."""
    res = runner.invoke(app, ["classify", str(room[0]), "-o", str(tmp_path / "r.npz"), "--window", "5"],
                        env={"TERM": "dumb", "FORCE_COLOR": None, "TTY_COMPATIBLE": None})
    assert res.exit_code == 0, res.output
    err = res.stderr.splitlines()
    for phase in ("reading", "compiling", "classifying 0/40 scans", "map labels", "writing"):
        assert any(line.startswith(f"room.log: {phase}") for line in err), (phase, err)
    assert all(line.startswith("room.log: ") for line in err), err
    assert "━" not in res.stderr and "\x1b" not in res.stderr  # no bar, no escape codes
    assert "room.log: 40 scans" in res.stdout and "room.log: 40 scans" not in res.stderr
    assert not any(line.startswith("room.log: reading") for line in res.stdout.splitlines())


def test_map_progress_names_its_phases(tmp_path, room):
    cfg = tmp_path / "w.json"
    cfg.write_text(json.dumps({"window": 5}))
    res = runner.invoke(app, ["map", str(room[0]), "-o", str(tmp_path / "map"), "-c", str(cfg)],
                        env={"FORCE_COLOR": "1", "COLUMNS": "120"})
    assert res.exit_code == 0, res.output
    text = "\n".join(_frames(res.output))
    for phase in ("reading", "compiling", "classifying", "registering", "building the grid", "writing"):
        assert f"room.log {phase}" in text, phase
    assert "40/40 scans" in text
    # map_labels.png shows the grid at 40 px per metre or more
    import matplotlib.image as mpimg

    w_cells, _, cell_m = re.search(r"grid (\d+) x (\d+) cells of ([\d.]+) m", res.output).groups()
    width_px = mpimg.imread(tmp_path / "map" / "map_labels.png").shape[1]
    assert width_px >= 40 * int(w_cells) * float(cell_m)


# ------------------------------------------------------------------------------ pictures


def test_picture_scale_zoom_and_legend_outside_the_data():
    import matplotlib.pyplot as plt

    from dynslam_jax.viz import MIN_PX, PX_PER_M, label_figure

    log, truth = room_log(beam_angles(180), n_scans=40, seed=9, dt_s=3.5)  # the robot drives 41 m
    fig, axes, scale = label_figure(log, truth, truth=truth)
    try:
        fig.canvas.draw()
        ax = axes[0]
        x0, x1 = ax.get_xlim()
        assert x1 - x0 > 40
        px = ax.transData.transform([[0, 0], [1, 0]])
        assert scale >= PX_PER_M and px[1, 0] - px[0, 0] == pytest.approx(scale, rel=0.02)  # >= 40 px per metre
        box = ax.get_window_extent()
        for a in axes:
            legend = a.get_legend().get_window_extent()
            assert not legend.overlaps(box) and legend.y0 >= box.y1 - 1  # above the data, not over it
    finally:
        plt.close(fig)
    fig, axes, zoom = label_figure(log, truth, scans=slice(10, 14))
    try:
        x0, x1 = axes[0].get_xlim()
        y0, y1 = axes[0].get_ylim()
        assert max(x1 - x0, y1 - y0) * zoom >= MIN_PX - 1  # a few scans fill a big picture
        assert zoom > scale
    finally:
        plt.close(fig)


def test_pictures_are_cropped_to_what_the_scans_see_and_drawn_in_the_labels_frame(tmp_path, room):
    """A few sparse far returns do not set a picture's bounds; a picture is drawn in the poses it
    is given (the labels file's: the frame the classifier used), and classify writes them."""
    import dataclasses

    import matplotlib.pyplot as plt

    from dynslam_jax import classify_log, read_labels, read_log
    from dynslam_jax.viz import extent, label_figure

    path, log, truth = room
    far = log.valid.copy()
    ranges = log.ranges_m.copy()
    ranges[::7, 3], far[::7, 3] = 39.0, True  # one beam in 7 scans reaches 39 m (0.1 % of the returns)
    sparse = dataclasses.replace(log, ranges_m=ranges, valid=far)
    x0, x1, y0, y1 = extent(sparse, slice(None))
    whole = extent(sparse, slice(None), crop=0.0)
    assert max(x1 - x0, y1 - y0) < 20 and max(whole[1] - whole[0], whole[3] - whole[2]) > 35
    from matplotlib.offsetbox import AnchoredOffsetbox

    from dynslam_jax.viz import scale_bar_m

    assert [scale_bar_m(w) for w in (0.3, 4.0, 16.0, 41.0, 180.0)] == [0.05, 0.5, 2.0, 5.0, 20.0]
    shifted = log.laser_poses + np.array([100.0, -50.0, 0.0])
    fig, axes, _ = label_figure(log, truth, poses=shifted)
    try:
        (a0, a1), (b0, b1) = axes[0].get_xlim(), axes[0].get_ylim()
        assert a0 > 95 and b1 < -40  # the shifted frame, not the log's
        bars = [c for c in axes[0].artists if isinstance(c, AnchoredOffsetbox)]
        assert len(bars) == 1  # a scale bar
    finally:
        plt.close(fig)
    out = tmp_path / "r.npz"
    assert runner.invoke(app, ["classify", str(path), "-o", str(out), "-q", "--window", "5"]).exit_code == 0
    res = classify_log(read_log(path), Params(window=5))
    np.testing.assert_allclose(read_labels(out).poses, res.poses, rtol=0, atol=1e-12)  # the map poses
    assert res.poses.shape == (log.n_scans, 3) and np.isfinite(res.poses).all()


def test_classify_plot_and_show(tmp_path, room):
    import matplotlib.image as mpimg

    path, log, truth = room
    out, png = tmp_path / "room.labels.npz", tmp_path / "room.png"
    res = runner.invoke(app, ["classify", str(path), "-o", str(out), "-q", "--window", "5", "--plot", str(png)])
    assert res.exit_code == 0, res.output
    assert f"picture {png}" in res.output
    h, w = mpimg.imread(png).shape[:2]
    assert w >= 1200  # a 16 m room at >= 40 px/m, scaled up to 1200 px
    zoom = tmp_path / "zoom.png"
    res = runner.invoke(app, ["show", str(out), str(path), "-o", str(zoom), "--scans", "5:9"])
    assert res.exit_code == 0, res.output
    assert "scans 5-8" in res.output
    import dynslam_jax.viz as viz
    from dynslam_jax.viz import label_figure

    seen = {}
    real_plot = viz.plot_labels
    viz.plot_labels = lambda *a, **kw: seen.update(kw) or real_plot(*a, **kw)
    try:  # --around X,Y,R: the square of half-side R around (X, Y)
        res = runner.invoke(app, ["show", str(out), str(path), "-o", str(tmp_path / "near.png"), "--around", "5,0,2"])
    finally:
        viz.plot_labels = real_plot
    assert res.exit_code == 0, res.output
    assert seen["bounds"] == (3.0, 7.0, -2.0, 2.0) and seen["poses"] is not None

    fig, axes, _ = label_figure(log, truth, bounds=(3.0, 7.0, -2.0, 2.0))
    assert axes[0].get_xlim() == (3.0, 7.0) and axes[0].get_ylim() == (-2.0, 2.0)
    import matplotlib.pyplot as plt

    plt.close(fig)
    res = runner.invoke(app, ["show", str(out), str(path), "-o", str(tmp_path / "x.png"), "--around", "5,0,-1"])
    assert res.exit_code == 1 and "--around '5,0,-1': expected X,Y or X,Y,R" in res.output
    second = tmp_path / "second.log"
    second.write_bytes(path.read_bytes())
    truth_npz = tmp_path / "truth.npz"
    write_labels(truth_npz, truth, log.stamps, "{}")
    two = tmp_path / "two.png"
    res = runner.invoke(app, ["show", str(out), str(path), "-o", str(two), "--truth", str(truth_npz)])
    assert res.exit_code == 0, res.output
    assert mpimg.imread(two).shape[1] > w  # two panels
    for args, needle in [
        (["show", str(out), str(path), "-o", str(tmp_path / "x.png"), "--scans", "9:5"], "--scans '9:5': expected A:B"),
        (["show", str(out), str(path), "-o", str(tmp_path / "x.jpg")], "expected a .png file"),
        (["classify", str(path), str(second), "-o", str(tmp_path / "d"), "--plot", str(tmp_path / "x.png")],
         "--plot draws the labels of one log"),
    ]:
        res = runner.invoke(app, args)
        assert res.exit_code == 1 and needle in res.output and "Traceback" not in res.output, res.output
        assert not (tmp_path / "x.png").exists() and not (tmp_path / "x.jpg").exists() and not (tmp_path / "d").exists()
    other, _ = room_log(beam_angles(90), n_scans=40, seed=9)
    wrong = tmp_path / "other.log"
    write_log(other, wrong)
    res = runner.invoke(app, ["show", str(out), str(wrong), "-o", str(tmp_path / "x.png")])
    assert res.exit_code == 1 and "labels have shape (40, 180)" in res.output


# ------------------------------------------------------------------------------ small items


def test_score_json_ends_with_a_newline(tmp_path):
    lab = np.zeros((3, 4), np.int8)
    write_labels(tmp_path / "a.npz", lab, np.arange(3.0), "{}")
    res = runner.invoke(app, ["score", str(tmp_path / "a.npz"), str(tmp_path / "a.npz"), "--json"])
    assert res.exit_code == 0 and res.output.endswith("}\n")
    json.loads(res.output)


def test_sweep_files_end_lines_with_lf_and_the_heatmap_tells_cells_apart(tmp_path, monkeypatch):
    import matplotlib.axes

    from dynslam_jax.sweep import Grid, SweepResult, cell_decimals, write_sweep

    assert cell_decimals(np.array([0.9903, 0.9931])) == 4
    assert cell_decimals(np.array([0.2, 0.9])) == 2
    assert cell_decimals(np.array([0.5, 0.5])) == 2
    grid = Grid(("delta0_m", "gate_radius_m"), (np.array([0.02, 0.04]), np.array([0.5, 1.0])))
    aas = [0.9903, 0.9911, 0.9925, 0.9931]
    rows = [{"delta0_m": d, "gate_radius_m": g, "aa": a} for (d, g), a in zip(grid.points(), aas)]
    texts: list[str] = []
    real_text = matplotlib.axes.Axes.text
    monkeypatch.setattr(matplotlib.axes.Axes, "text", lambda self, x, y, s, *a, **k: (texts.append(s), real_text(self, x, y, s, *a, **k))[1])
    paths = write_sweep(SweepResult(grid, rows, True, []), tmp_path / "s.csv", Params())
    assert sorted(texts) == ["0.9903", "0.9911", "0.9925", "0.9931"]
    csv_bytes = (tmp_path / "s.csv").read_bytes()
    assert b"\r" not in csv_bytes and csv_bytes.endswith(b"\n") and csv_bytes.count(b"\n") == 5
    assert (tmp_path / "s.json").read_text().endswith("}\n")
    assert [p.suffix for p in paths] == [".csv", ".json", ".png"]


def test_the_readme_api_snippet_runs_as_written(tmp_path, monkeypatch, capsys):
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme[readme.index("## Python API"):]
    code = section[section.index("```python") + len("```python"):section.index("```", section.index("```python") + 9)]
    assert "shared/data" not in code and "make_scene" in code  # a generated scene, no data needed
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert 0.9 < float(printed[0]) <= 1.0  # the AA of the crowd scene
    assert (tmp_path / "crowd.clf").is_file()

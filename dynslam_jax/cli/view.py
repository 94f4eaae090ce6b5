"""``dynslam params`` and ``dynslam show``."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import typer

from .common import app, check_output, fail, LASER_HELP, params_from


#: Stages of ``dynslam params``: (heading, first parameter of the stage) in declaration order;
#: a parameter belongs to the last stage that starts at or before it (a heading whose first
#: parameter does not exist is skipped).
PARAM_STAGES = (
    ("reading: how a log's readers pick and clip the data", "max_range_m"),
    ("3D point clouds", "cloud_players"),
    ("windows and association", "window"),
    ("poses: the log's own scans correct its odometry (before the windows)", "laser_time_offset_s"),
    ("players", "unmatched"),
    ("features", "delta0_m"),
    ("initial labels", "init"),
    ("energy terms", "pair_weight"),
    ("differentiable classifier (dynslam tune)", "mf_temperature"),
    ("minimiser: solver, static group, bounds", "solver"),
    ("map labels: the whole log, through the same energy (after the windows)", "map_labels"),
    ("execution: batching and devices", "chunk_windows"),
    ("mapping (dynslam map: numpy after classification, never compiled)", "icp_metric"),
)
#: Stages whose parameters never enter a compiled program, and single parameters that do not.
_UNCOMPILED_STAGES = ("reading", "mapping")
_UNCOMPILED = ("icp_voxel_m", "cloud_sampling", "map_keyframe_m", "map_keyframe_rad", "map_keyframe_s", "map_loop_m", "map_loop_edges",
               "map_reach_m")


def param_stages() -> list[tuple[str, list[tuple[str, Any, str, str]]]]:
    """[(stage heading, [(name, default, tag, doc), ...]), ...] of every parameter, in order.

    ``tag`` is 'recompiles' (a new value compiles a new program), 'sweep' (a number the
    compiled program takes as an array: dynslam sweep varies it in one compilation) or ''
    (read outside the compiled program)."""
    from ..config import NumericParams, Params

    starts = {first: heading for heading, first in PARAM_STAGES}
    stages: list[tuple[str, list]] = []
    for name, default, static, doc in Params.describe():
        if name in starts or not stages:
            stages.append((starts.get(name, PARAM_STAGES[0][0]), []))
        heading = stages[-1][0]
        compiled = not heading.startswith(_UNCOMPILED_STAGES) and name not in _UNCOMPILED
        tag = "sweep" if name in NumericParams._fields else ("recompiles" if static and compiled else "")
        stages[-1][1].append((name, default, tag, LASER_HELP if name == "scan_topic" else doc))
    return stages


@app.command("params")
def list_params(
    config: Optional[Path] = typer.Option(None, "--config", "-c", help="Judge what is inert for this configuration "
                                                                        "(JSON or TOML) instead of the defaults."),
) -> None:
    """List every parameter by stage, with its default and meaning.

    [recompiles] marks a parameter whose new value compiles a new program (seconds, once per
    value); [sweep] one the compiled program takes as a number, so [cyan]dynslam sweep[/cyan]
    varies it without recompiling. Untagged ones are read outside the compiled program.

    [bold]Examples[/bold]

      dynslam params

      dynslam params | grep -A1 delta0_m

      # which parameters act under that configuration
      dynslam params --config paper.json

      # set any as a flag
      dynslam classify run.log -o run.npz --delta0-m 0.05 --window 10
    """
    typer.echo("Every parameter by stage: NAME = DEFAULT, then its meaning. Set them as classify flags "
               "(--delta0-m 0.05), in a --config JSON/TOML file, or with sweep --set NAME=VALUE.")
    typer.echo("Tags: [recompiles] a new value compiles a new program (seconds, once per value); "
               "[sweep] a number the compiled program takes as an array, so dynslam sweep varies it "
               "without recompiling; untagged: read outside the compiled program; [inert: why] changes "
               "nothing in this configuration (sweep and tune refuse it).")
    from ..config import Params

    inert = params_from(config, {}).inert() if config else Params().inert()
    if config:
        typer.echo(f"(inert judged for the configuration {config})")
    for heading, rows in param_stages():
        typer.echo(f"\n{heading}")
        for name, default, tag, doc in rows:
            tags = ([tag] if tag else []) + ([f"inert: {inert[name]}"] if name in inert else [])
            typer.echo(f"  {name} = {default!r}" + "".join(f"  [{t}]" for t in tags))
            typer.echo(f"      {doc}")


# ------------------------------------------------------------------------------ show


def _around(text: str) -> tuple[float, float, float, float]:
    """``--around X,Y[,R]`` as picture bounds (x0, x1, y0, y1) in metres."""
    import math

    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals) or (len(vals) == 3 and vals[2] <= 0):
        fail(f"--around {text!r}: expected X,Y or X,Y,R in metres (R > 0), e.g. -2,-2,3")
    x, y, r = (*vals, 5.0) if len(vals) == 2 else vals
    return x - r, x + r, y - r, y + r


@app.command("show")
def show(
    labels: Path = typer.Argument(..., metavar="LABELS.npz", help="Labels from dynslam classify.", show_default=False),
    log_path: Path = typer.Argument(..., metavar="LOG", help="The log they label (read as it was classified: the "
                                    "labels file's max_range_m, scan_topic, ...).", show_default=False),
    output: Path = typer.Option(..., "--output", "-o", metavar="PNG", help="Picture to write (.png)."),
    scans: str = typer.Option("", "--scans", metavar="A:B", show_default=False,
                              help="Only scans A to B-1 (zoomed in to at least 1200 pixels across)."),
    truth: Optional[Path] = typer.Option(None, "--truth", show_default=False,
                                         help="True labels .npz (from dynslam simulate): a second panel."),
    px_per_m: float = typer.Option(40.0, "--px-per-m", help="Least scale of the picture, pixels per metre."),
    around: str = typer.Option("", "--around", metavar="X,Y[,R]", show_default=False,
                               help="Only the square of half-side R metres (default 5) around the point X, Y "
                                    "(metres, the labels' frame)."),
) -> None:
    """Draw labels on their log: static (permanent) returns grey, dynamic red, transient orange
    (map labels: not moving, but not a permanent part of the world), the laser path blue.

    The picture is sized by the ground it shows (40 pixels per metre or more, so a person is
    a visible cluster on a 40 m map; at most 6000 pixels a side), the legend above the data.

    [bold]Examples[/bold]

      dynslam show robotdata1.labels.npz robotdata1.log -o r1.png

      dynslam show robotdata1.labels.npz robotdata1.log -o r1-zoom.png \\
          --scans 389:419

      dynslam show robotdata1.labels.npz robotdata1.log -o r1-door.png \\
          --around -2,-2,3

      dynslam show sim/crowd-seed11.labels.npz sim/crowd-seed11.log \\
          --truth sim/crowd-seed11.truth.npz -o crowd.png
    """
    import math

    from ..errors import InputError
    from ..io import read_labels, read_log
    from ..viz import parse_scans, plot_labels

    if output.suffix.lower() != ".png":
        fail(f"--output {output}: expected a .png file")
    if not (math.isfinite(px_per_m) and px_per_m > 0):
        fail(f"--px-per-m {px_per_m:g}: expected a positive number")
    check_output(output)
    lab = read_labels(labels)
    keys = ("max_range_m", "min_range_m", "scan_topic", "odom_topic", "odom_frame")
    opts = {k: lab.params[k] for k in keys if k in lab.params}
    log = read_log(log_path, **opts)
    if lab.labels.shape != (log.n_scans, log.n_beams):
        raise InputError(f"{labels}: labels have shape {lab.labels.shape}; {log_path} has {log.n_scans} scans x "
                         f"{log.n_beams} beams; expected the labels of this log")
    tru = tru_map = None
    if truth is not None:
        t_file = read_labels(truth)
        tru, tru_map = t_file.labels, t_file.map_labels
        if tru.shape != lab.labels.shape:
            raise InputError(f"{truth}: true labels have shape {tru.shape}, the labels {lab.labels.shape}; expected the same")
    sel = parse_scans(scans, log.n_scans) if scans else None
    plot_labels(log, lab.labels, output, truth=tru, title=log_path.name, scans=sel, px_per_m=px_per_m,
                map_labels=lab.map_labels, map_truth=tru_map, poses=lab.poses,  # the labels' own frame
                bounds=_around(around) if around else None)
    picked = range(log.n_scans)[sel or slice(None)]
    dyn = int((lab.labels[sel or slice(None)] == 1).sum())
    typer.echo(f"{log_path.name}: scans {picked.start}-{picked.stop - 1}, {dyn} dynamic returns -> {output}")

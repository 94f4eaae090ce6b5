"""``dynslam classify`` and ``dynslam convert``."""

from __future__ import annotations

import inspect
import time
from pathlib import Path
from typing import Any, Optional

import typer

from .common import app, check_output, echo_error, fail, LASER_HELP, LOG_INPUTS, params_from, Phases, pipeline_callbacks


# ------------------------------------------------------------------------------ classify


def _classify_impl(logs: list[Path], output: Path, config: Optional[Path], quiet: bool, jobs: Optional[int] = None,
                   ray: bool = False, ray_address: Optional[str] = None, force: bool = False,
                   plot: Optional[Path] = None, plot_scans: str = "", preset: str = "auto", **flags: Any) -> None:
    from ..batch import expand_logs
    from ..config import PRESETS, Params

    if preset != "auto" and preset not in PRESETS:
        fail(f"--preset {preset!r}: expected auto or one of {', '.join(PRESETS)}")
    if preset != "auto" and config:
        fail("--preset and --config: give one of them (a config file holds every parameter it sets)")
    params = params_from(config, flags, default=PRESETS["defaults" if preset == "auto" else preset]())
    # auto: a point-cloud input starts from the cloud preset (the user's flags still apply)
    cloud_params = params_from(None, flags, default=Params.clouds()) if preset == "auto" and not config else None
    paths, many = expand_logs(logs)
    if why := params.unreachable():
        fail(why)  # before reading any log
    _check_plot(plot, plot_scans, several=len(paths) > 1 or many)
    if len(paths) > 1 or many:
        if output.exists() and not output.is_dir():
            fail(f"{output}: with several logs the output must be a directory")
        check_output(output, directory=True)
        _classify_many(paths, output, params, quiet, jobs, ray, ray_address, force, cloud_params)
        return
    if output.is_dir():
        fail(f"{output}: is a directory; for one log the output is an .npz or .mcap file")
    check_output(output)  # before the work, not after it
    if any(r.status == "failed" for r in _classify_here(paths, [output], params, quiet, plot, plot_scans,
                                                        cloud_params)):
        raise typer.Exit(1)


def _check_plot(plot: Optional[Path], plot_scans: str, *, several: bool) -> None:
    """classify --plot: one log, a .png that can be written (checked before the work)."""
    if plot is None:
        if plot_scans:
            fail(f"--plot-scans {plot_scans}: expected --plot PNG as well")
        return
    if several:
        fail("--plot draws the labels of one log; classify several logs without it and draw each with dynslam show")
    if plot.suffix.lower() != ".png":
        fail(f"--plot {plot}: expected a .png file")
    check_output(plot)


def _done_line(name: str, scans: int, share: float, seconds: float, target, transient: float | None = None,
               clouds: bool = False) -> str:
    maps = f", {transient:.1%} not permanent" if transient is not None else ""
    what = "point clouds, " if clouds else ""
    return f"{name}: {what}{scans} scans, {share:.1%} of returns dynamic{maps}, {seconds:.1f} s -> {target}"


def _classify_here(paths: list[Path], targets: list[Path], params, quiet: bool, plot: Optional[Path] = None,
                   plot_scans: str = "", cloud_params=None) -> list:
    """Classify logs one after the other in this process, with a progress line per log (phases
    reading, compiling, classifying, writing; scans counted to the total). ``plot``: a
    picture of the (one) log's labels, ``plot_scans`` 'A:B' of its scans."""
    from ..batch import LogResult, classify_file
    from ..errors import DynslamError
    from ..log import CloudLog

    results = []
    with Phases(quiet) as bar:
        for path, target in zip(paths, targets):
            task = bar.add(path.name)
            progress, phase = pipeline_callbacks(bar, task)
            t0 = time.perf_counter()
            try:
                log, result = classify_file(path, target, params, progress, phase, cloud_params=cloud_params)
                if plot is not None:
                    from ..viz import parse_scans, plot_labels

                    phase("drawing")
                    scans = parse_scans(plot_scans, log.n_scans) if plot_scans else None
                    plot_labels(log, result.labels, plot, title=path.name, scans=scans, map_labels=result.map_labels,
                                poses=result.poses)
            except DynslamError as err:
                results.append(LogResult(str(path), str(target), "failed", seconds=time.perf_counter() - t0,
                                         error=str(err)))
                bar.remove(task)
                echo_error(str(err), bar.bar)
                continue
            lab = result.labels
            dyn, ret = int((lab == 1).sum()), int((lab >= 0).sum())
            transient = -1 if result.map_labels is None else int((result.map_labels == 1).sum())
            seconds = time.perf_counter() - t0
            results.append(LogResult(str(path), str(target), "done", log.n_scans, dyn, ret, seconds, transient=transient))
            bar.remove(task)
            clouds = isinstance(log, CloudLog)
            if clouds and cloud_params is not None and result.params == cloud_params:
                bar.result(f"{path.name}: point clouds: preset 'clouds' (Params.clouds(); --preset defaults for "
                           f"the 2D defaults)")
            bar.result(_done_line(path.name, log.n_scans, dyn / max(ret, 1), seconds, target,
                                  transient / max(ret, 1) if transient >= 0 else None, clouds)
                       + (f", picture {plot}" if plot is not None else ""))
    return results


def _classify_many(paths: list[Path], output: Path, params, quiet: bool, jobs: Optional[int], ray: bool,
                   ray_address: Optional[str], force: bool, cloud_params=None) -> None:
    """Several logs into the directory ``output``: skip finished ones, run the rest (here, on
    a process pool or on Ray), then print a summary table; exit 1 if any log failed."""
    from rich.console import Console
    from rich.table import Table

    from ..batch import default_jobs, is_finished, run_many, skipped, summarise

    console = Console(highlight=False, soft_wrap=True)
    t_start = time.perf_counter()
    targets = [output / f"{p.stem}.labels.npz" for p in paths]
    stems: dict[Path, Path] = {}
    for p, t in zip(paths, targets):
        if t in stems:
            fail(f"{p} and {stems[t]} would both write {t}; give logs with distinct names")
        stems[t] = p
    try:
        output.mkdir(exist_ok=True)  # check_output has seen its parent
    except OSError as err:
        fail(f"{output}: cannot create the output directory ({err.strerror})")
    results, todo = [], []
    for p, t in zip(paths, targets):
        if not force and is_finished(t, params, cloud_params):
            results.append(skipped(p, t))
            console.print(f"skipped {p.name}: {t} is done with these parameters (--force redoes it)", markup=False)
        else:
            todo.append((p, t))
    n_jobs = jobs if jobs is not None else default_jobs(len(todo))

    def report(r) -> None:
        if r.status == "failed":
            echo_error(r.error)
        else:
            console.print(_done_line(Path(r.path).name, r.scans, r.dynamic / max(r.returns, 1), r.seconds, r.target,
                                     r.transient / max(r.returns, 1) if r.transient >= 0 else None), markup=False)

    if todo and n_jobs == 1 and not (ray or ray_address):
        results += _classify_here([p for p, _ in todo], [t for _, t in todo], params, quiet,
                                  cloud_params=cloud_params)
    elif todo:
        results += run_many(todo, params, jobs=n_jobs, ray=ray, ray_address=ray_address, on_result=report,
                            cloud_params=cloud_params)
    order = {t: k for k, t in enumerate(targets)}
    results.sort(key=lambda r: order[Path(r.target)])
    total = summarise(results)
    table = Table(title=f"{total['logs']} logs: {total['done']} classified, {total['skipped']} skipped, "
                        f"{total['failed']} failed, {time.perf_counter() - t_start:.1f} s wall")
    for col, just in (("log", "left"), ("scans", "right"), ("dynamic share", "right"), ("seconds", "right"),
                      ("status", "left")):
        table.add_column(col, justify=just)
    for r in results:
        share = f"{r.dynamic / r.returns:.1%}" if r.status == "done" and r.returns else ""
        table.add_row(Path(r.path).name, str(r.scans) if r.status == "done" else "", share,
                      f"{r.seconds:.1f}" if r.status != "skipped" else "", r.status)
    table.add_section()
    share = total["dynamic_share"]
    table.add_row(f"total ({total['logs']})", str(total["scans"]), "" if share != share else f"{share:.1%}",
                  f"{total['seconds']:.1f}", f"{total['failed']} failed")
    console.print(table)
    if total["failed"]:
        raise typer.Exit(1)


def _classify_signature() -> inspect.Signature:
    """classify's parameters: the fixed ones, then one --flag per field of Params."""
    from ..config import Params

    params = [
        inspect.Parameter("logs", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=list[Path],
                          default=typer.Argument(..., help=f"Log files ({LOG_INPUTS}), directories of them, glob patterns.", show_default=False)),
        inspect.Parameter("output", inspect.Parameter.KEYWORD_ONLY, annotation=Path,
                          default=typer.Option(..., "--output", "-o", help="Labels .npz or labelled .mcap (one log), or a directory of .npz (several).")),
        inspect.Parameter("config", inspect.Parameter.KEYWORD_ONLY, annotation=Optional[Path],
                          default=typer.Option(None, "--config", "-c", help="JSON or TOML file of parameters; flags override it.")),
        inspect.Parameter("preset", inspect.Parameter.KEYWORD_ONLY, annotation=str,
                          default=typer.Option("auto", "--preset", help="Starting values: 'auto' (clouds for "
                                               "point-cloud inputs, else defaults), 'defaults' (tuned on 2D scans), "
                                               "'clouds' (3D point clouds: Params.clouds()) or 'paper' "
                                               "(Params.paper()); flags override them.")),
        inspect.Parameter("quiet", inspect.Parameter.KEYWORD_ONLY, annotation=bool,
                          default=typer.Option(False, "--quiet", "-q", help="No progress bar.")),
        inspect.Parameter("plot", inspect.Parameter.KEYWORD_ONLY, annotation=Optional[Path],
                          default=typer.Option(None, "--plot", show_default=False, metavar="PNG",
                                               help="One log: also draw its labels (static grey, dynamic red) to this "
                                                    "PNG, 40 pixels per metre or more (see dynslam show).",
                                               rich_help_panel="Picture")),
        inspect.Parameter("plot_scans", inspect.Parameter.KEYWORD_ONLY, annotation=str,
                          default=typer.Option("", "--plot-scans", show_default=False, metavar="A:B",
                                               help="Draw only scans A to B-1 (zoomed in).", rich_help_panel="Picture")),
        inspect.Parameter("jobs", inspect.Parameter.KEYWORD_ONLY, annotation=Optional[int],
                          default=typer.Option(None, "--jobs", "-j", show_default=False,
                                               help="Several logs: worker processes (1: one after the other in this "
                                                    "process) \\[default: half the CPU cores]",
                                               rich_help_panel="Many logs")),
        inspect.Parameter("ray", inspect.Parameter.KEYWORD_ONLY, annotation=bool,
                          default=typer.Option(False, "--ray", help="Several logs: one Ray task per log on a local Ray "
                                               "instance (needs the ray extra: pip install dynslam-jax\\[ray]).", rich_help_panel="Many logs")),
        inspect.Parameter("ray_address", inspect.Parameter.KEYWORD_ONLY, annotation=Optional[str],
                          default=typer.Option(None, "--ray-address", show_default=False,
                                               help="Several logs: run the tasks on the Ray cluster at this address "
                                                    "(e.g. auto, ray://head:10001).", rich_help_panel="Many logs")),
        inspect.Parameter("force", inspect.Parameter.KEYWORD_ONLY, annotation=bool,
                          default=typer.Option(False, "--force", help="Several logs: redo the logs whose output is "
                                               "already written with these parameters.", rich_help_panel="Many logs")),
    ]
    for name, default, _static, doc in Params.describe():
        kind = type(default)
        flag = f"--{name.replace('_', '-')}"
        if kind is bool:
            flag = f"{flag}/--no-{name.replace('_', '-')}"
        names = [flag]
        if name == "solver":
            from ..solvers import SOLVERS

            doc = f"{doc}: {', '.join(SOLVERS)}"
        if name == "scan_topic":
            names.append("--laser")
            doc = LASER_HELP
        params.append(inspect.Parameter(
            name, inspect.Parameter.KEYWORD_ONLY, annotation=Optional[kind],
            # on/off flags have a --no- form: their own panel, so that its column does not
            # squeeze the long names of the others
            default=typer.Option(None, *names, help=f"{doc} \\[default: {default!r}]", show_default=False,
                                 rich_help_panel="On/off parameters" if kind is bool else "Parameters"),
        ))
    return inspect.Signature(params)


def classify(**kwargs: Any) -> None:
    """Label every beam of each log: 0 static, 1 dynamic, -1 no return.

    [bold]Examples[/bold]

      dynslam classify robotdata1.log -o robotdata1.labels.npz

      dynslam classify logs/*.log -o labels/ --window 10 --delta0-m 0.08

      # every log in the directory
      dynslam classify logs/ -o labels/ --jobs 4

      dynslam classify 'fleet/**/*.log' -o labels/ --ray-address auto

      dynslam classify run.mcap -o run.labelled.mcap --scan-topic /scan

      # a point cloud: the clouds preset, picked from the input
      dynslam classify lidar.mcap -o lidar.labels.npz --cloud-players 2048

    Two labels per beam: [cyan]labels[/cyan] (1: moving within its window of scans) and
    [cyan]map_labels[/cyan] (1: not a permanent part of the world: moving now, or where other
    times of the log see free space -- furniture moved, people who stood and left; off with
    --no-map-labels).

    An .mcap output is a copy of the input plus [cyan]/scan/static[/cyan],
    [cyan]/scan/dynamic[/cyan], [cyan]/scan/permanent[/cyan] and [cyan]/scan/transient[/cyan]
    (LaserScan, the other beams +inf), or for point clouds [cyan]<topic>/labelled[/cyan]
    (PointCloud2 with a label field).

    The .npz holds [cyan]labels[/cyan] and [cyan]map_labels[/cyan] int8 (n_scans, n_beams),
    [cyan]stamps[/cyan] float64 and [cyan]params[/cyan] (the JSON of every parameter used).

    Several logs (files, a directory or a quoted glob) go to a directory of
    [cyan]<stem>.labels.npz[/cyan]: one task per log (a process pool, or Ray with --ray); a bad
    log is reported by name and the others still run (exit status 1); outputs already written
    with the same parameters are skipped (--force redoes them); a summary table ends the run.
    """
    logs, output, config, quiet = (kwargs.pop(k) for k in ("logs", "output", "config", "quiet"))
    run = {k: kwargs.pop(k) for k in ("jobs", "ray", "ray_address", "force", "plot", "plot_scans", "preset")}
    _classify_impl(logs, output, config, quiet, **run, **kwargs)


classify.__signature__ = _classify_signature()  # type: ignore[attr-defined]
app.command("classify")(classify)


# ------------------------------------------------------------------------------ convert


@app.command()
def convert(
    log: Path = typer.Argument(..., help="Input log (.log, .txt, .clf: CMU or CARMEN text; .mcap; .bag, .db3, a ROS 2 bag directory: ROS bags).",
                               show_default=False),
    output: Path = typer.Argument(..., help="Output log (.mcap: ROS 2; .clf: CARMEN, metres; .log, .txt: CMU, centimetres).",
                                  show_default=False),
    max_range_m: float = typer.Option(80.0, help="Ranges at or above this are no return (the LaserScan's range_max)."),
    min_range_m: float = typer.Option(0.0, help="Ranges at or below this are no return (the LaserScan's range_min)."),
    scan_topic: str = typer.Option("", "--scan-topic", "--laser", help=LASER_HELP[0].upper() + LASER_HELP[1:] + "."),
    odom_topic: str = typer.Option("", help="MCAP or bag input: Odometry or tf topic ('' : guessed)."),
) -> None:
    """Convert a laser log between formats, e.g. a text log to a ROS 2 MCAP.

    [bold]Examples[/bold]

      dynslam convert robotdata1.log robotdata1.mcap

      dynslam convert intel.clf intel.mcap --laser FLASER

      dynslam convert run.bag run.clf --scan-topic /front/scan

    A .clf holds FLASER records (ROBOTLASER1 for other beam geometries) and ODOM; a .log
    the CMU robotdata records (180-degree scans from -90 degrees only).

    The MCAP holds /scan (sensor_msgs/LaserScan, no return as +inf), /odom
    (nav_msgs/Odometry), /tf (odom -> base_link) and /tf_static (base_link -> laser).
    """
    from ..io import read_log, write_log
    from ..io.mcap import write_mcap_log

    check_output(output)
    data = read_log(log, max_range_m=max_range_m, min_range_m=min_range_m,
                    scan_topic=scan_topic, odom_topic=odom_topic)
    if output.suffix.lower() == ".mcap":
        write_mcap_log(data, output, range_min_m=min_range_m, range_max_m=max_range_m)
    else:
        write_log(data, output)
    typer.echo(f"{log.name}: {data.n_scans} scans x {data.n_beams} beams -> {output}")

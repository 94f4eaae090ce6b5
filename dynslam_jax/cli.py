"""The ``dynslam`` command line (typer). Known errors print one line and exit 1."""

from __future__ import annotations

import functools
import inspect
import sys
import time
from pathlib import Path
from typing import Any, Optional

import typer
import typer.core

from .io import READERS

#: what a log argument accepts, for the help texts (the registered readers)
_LOG_INPUTS = f"{', '.join(READERS)}, or a ROS 2 bag directory"


def _no_bool_metavar(params: list) -> list:
    """On/off flags without a type in the help (typer would show '<bool>' for them)."""
    for param in params:
        if getattr(param, "is_flag", False) and param.metavar is None:
            param.metavar = ""
    return params


def _reflow(doc: str) -> str:
    """A command's help as rich shows it: the lines of each paragraph joined (rich keeps a
    docstring's line breaks, which break lines mid-phrase at another width); a paragraph of
    indented lines (examples) stays as written."""
    paragraphs = inspect.cleandoc(doc).split("\n\n")
    out = []
    for para in paragraphs:
        lines = para.split("\n")
        if all(line.startswith((" ", "\b")) for line in lines if line.strip()):
            out.append(para)
        else:
            out.append(" ".join(line.strip() for line in lines))
    return "\n\n".join(out)


class _Command(typer.core.TyperCommand):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if self.help:
            self.help = _reflow(self.help)

    def get_params(self, ctx):
        return _no_bool_metavar(super().get_params(ctx))


class _Group(typer.core.TyperGroup):
    def get_params(self, ctx):
        return _no_bool_metavar(super().get_params(ctx))


app = typer.Typer(
    name="dynslam",
    help="Find the moving objects in laser scans (landscape theory of aggregation, JAX).",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
    cls=_Group,
)


# ------------------------------------------------------------------------------ compilation cache


def cache_dir() -> Path:
    """Where the CLI keeps JAX's persistent compilation cache: ``$DYNSLAM_CACHE_DIR/jax`` if
    that is set, else ``dynslam-jax/jax`` in the user's cache directory (``$XDG_CACHE_HOME`` or
    ``~/.cache`` on Linux, ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows)."""
    import os

    root = os.environ.get("DYNSLAM_CACHE_DIR")
    if root:
        return Path(root) / "jax"
    if sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    elif sys.platform.startswith("win"):
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "dynslam-jax" / "jax"


def _use_compilation_cache(no_cache: bool) -> None:
    """Turn on JAX's persistent compilation cache for this process (every compiled program,
    however quick to compile, is kept), so that a later command with programs of the same
    shapes loads them instead of compiling (3-4 s of a first ``dynslam classify``). Off with
    ``--no-cache`` or ``DYNSLAM_NO_CACHE=1``. The library never turns it on by itself."""
    import os

    if no_cache or os.environ.get("DYNSLAM_NO_CACHE", "").strip() not in ("", "0"):
        return
    settings = {"jax_compilation_cache_dir": str(cache_dir()), "jax_persistent_cache_min_compile_time_secs": 0.0,
                "jax_persistent_cache_min_entry_size_bytes": 0}
    for name, value in settings.items():
        # JAX reads them at import (this process's, if it has not imported JAX yet: a command's
        # --help never does; the worker processes of `classify --jobs`)
        os.environ[name.upper()] = str(value)
        if "jax" in sys.modules:
            sys.modules["jax"].config.update(name, value)


@app.callback()
def _options(
    no_cache: bool = typer.Option(
        False, "--no-cache",
        help="Compile every program afresh: do not read or write the compilation cache (also "
             "DYNSLAM_NO_CACHE=1). The cache is dynslam-jax/jax in the user's cache directory (on Linux "
             "~/.cache), or $DYNSLAM_CACHE_DIR/jax.",
    ),
) -> None:
    """Find the moving objects in laser scans (landscape theory of aggregation, JAX)."""
    _use_compilation_cache(no_cache)


def _error(message: str, bar=None) -> None:
    """Print ``error: message`` on standard error (results and summaries go to standard output).

    ``bar``: a rich Progress that may be live (:func:`_above_bar`)."""
    _above_bar(f"error: {message}", bar, err=True)


def _above_bar(text: str, bar=None, *, err: bool) -> None:
    """``text`` on standard error (``err``) or output. ``bar``: a rich Progress that may be live on
    standard error; it is lifted for the line and drawn again below it, so that on a terminal
    the line does not run into the bar (and is not redirected into the bar's console)."""
    live = getattr(bar, "live", None)
    if live is None or not live.is_started:
        typer.echo(text, err=err)
        return
    transient, overflow = live.transient, live.vertical_overflow
    live.transient = True  # so that stop() erases the bar
    live.stop()
    live.transient, live.vertical_overflow = transient, overflow
    try:
        typer.echo(text, err=err)
    finally:
        live.start(refresh=True)


def _fail(message: str) -> None:
    _error(message)
    raise typer.Exit(1)


def _check_output(path: Path, *, directory: bool = False) -> None:
    """The output rule of every command, applied before any work (fails with one line).

    A file's directory must exist. An output that is itself a directory (``map``, ``simulate``,
    ``demo``, ``classify`` of several logs) may be created, but not its missing parents: a typo
    in a path gives an error, not a tree of new directories. Either must be writable.
    """
    from .errors import DynslamError, OutputError
    from .io.atomic import check_writable

    try:
        check_writable(path, directory=directory)  # a file in the way, no permission
        parent = path.parent if str(path.parent) else Path(".")
        if directory and not path.exists() and not parent.is_dir():
            raise OutputError(f"{path}: the directory {parent} does not exist; expected an existing directory "
                              f"to create {path.name} in (missing parents are not created)")
    except DynslamError as err:
        _fail(str(err))


def _params(config: Optional[Path], flags: dict[str, Any], *, default=None):
    from .config import Params

    base = Params.from_file(config) if config else (default or Params())
    given = {k: v for k, v in flags.items() if v is not None}
    return base.replace(**given) if given else base


# ------------------------------------------------------------------------------ progress


class _Phases:
    """Progress lines of long commands, on standard error: ``NAME  PHASE  ━━━━━━  done/total scans  0:00:05``.

    Each log gets a task; :meth:`phase` names what it is doing (reading, compiling, classifying,
    registering, writing) and :meth:`scans` counts scans towards a known total. On a terminal a
    rich bar, redrawn at every change (the last state shown is the last one reached); when
    standard error is not a terminal (a pipe, a file, CI), plain lines: one per phase and one
    every :attr:`EVERY_S` seconds of counting. Results go to standard output (:meth:`result`).
    """

    EVERY_S = 2.0  #: seconds between the plain lines of one phase's count

    def __init__(self, quiet: bool):
        from rich.console import Console
        from rich.progress import BarColumn, Progress, ProgressColumn, TextColumn
        from rich.text import Text

        class Elapsed(ProgressColumn):
            """Time since the log's task began (rich's own column stops when a phase's bar is full)."""

            def render(self, task) -> Text:
                s = int(time.monotonic() - task.fields["t0"])
                return Text(f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}", style="progress.elapsed")

        console = Console(stderr=True)  # this command's terminal, not one rich saw earlier in the process
        self.plain = not quiet and not console.is_terminal
        self.bar = Progress(
            TextColumn("{task.fields[name]}"), TextColumn("[bold]{task.fields[phase]:<17}"), BarColumn(),
            TextColumn("{task.fields[count]}"), Elapsed(), disable=quiet or self.plain, transient=False,
            console=console, redirect_stdout=False,  # results stay on standard output
        )
        self._last: dict[int, float] = {}

    def __enter__(self) -> "_Phases":
        self.bar.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self.bar.__exit__(*exc)

    def _line(self, task: int) -> None:
        f = next(t for t in self.bar.tasks if t.id == task).fields
        elapsed = time.monotonic() - f["t0"]
        typer.echo(f"{f['name']}: {f['phase']}" + (f" {f['count']}" if f["count"] else "") + f" ({elapsed:.0f} s)",
                   err=True)
        self._last[task] = time.monotonic()

    def add(self, name: str) -> int:
        return self.bar.add_task("", total=None, name=name, phase="starting", count="", t0=time.monotonic())

    def phase(self, task: int, name: str, total: int | None = None) -> None:
        """A new phase: its bar restarts, counting to ``total`` scans (None: no count)."""
        self.bar.update(task, phase=name, total=total, completed=0, count="" if total is None else f"0/{total} scans")
        self.bar.refresh()
        if self.plain:
            self._line(task)

    def scans(self, task: int, done: int, total: int) -> None:
        _check_interrupted()
        self.bar.update(task, total=total, completed=done, count=f"{done}/{total} scans")
        self.bar.refresh()
        if self.plain and time.monotonic() - self._last.get(task, 0.0) >= self.EVERY_S:
            self._line(task)

    def remove(self, task: int) -> None:
        self.bar.remove_task(task)
        self.bar.refresh()
        self._last.pop(task, None)

    def result(self, text: str) -> None:
        """A result line on standard output, above a live bar."""
        _above_bar(text, self.bar, err=False)


def _pipeline_callbacks(bar: _Phases, task: int):
    """(progress, phase) callbacks for :func:`dynslam_jax.batch.classify_file`: 'compiling'
    until the first batch of windows is back (it includes the compilation), then
    'classifying'; the count is scans."""
    state = {"phase": ""}

    def progress(done: int, total: int) -> None:
        if done > 0 and state["phase"] == "compiling":
            state["phase"] = "classifying"
            bar.phase(task, "classifying", total)
        bar.scans(task, done, total)

    def phase(name: str) -> None:
        state["phase"] = "compiling" if name == "classifying" else name
        bar.phase(task, state["phase"])

    return progress, phase


# ------------------------------------------------------------------------------ classify


def _classify_impl(logs: list[Path], output: Path, config: Optional[Path], quiet: bool, jobs: Optional[int] = None,
                   ray: bool = False, ray_address: Optional[str] = None, force: bool = False,
                   plot: Optional[Path] = None, plot_scans: str = "", preset: str = "auto", **flags: Any) -> None:
    from .batch import expand_logs
    from .config import PRESETS, Params
    from .errors import DynslamError

    if preset != "auto" and preset not in PRESETS:
        _fail(f"--preset {preset!r}: expected auto or one of {', '.join(PRESETS)}")
    if preset != "auto" and config:
        _fail("--preset and --config: give one of them (a config file holds every parameter it sets)")
    try:
        params = _params(config, flags, default=PRESETS["defaults" if preset == "auto" else preset]())
        # auto: a point-cloud input starts from the cloud preset (the user's flags still apply)
        cloud_params = _params(None, flags, default=Params.clouds()) if preset == "auto" and not config else None
        paths, many = expand_logs(logs)
    except DynslamError as err:
        _fail(str(err))
    if why := params.unreachable():
        _fail(why)  # before reading any log
    _check_plot(plot, plot_scans, several=len(paths) > 1 or many)
    if len(paths) > 1 or many:
        if output.exists() and not output.is_dir():
            _fail(f"{output}: with several logs the output must be a directory")
        _check_output(output, directory=True)
        _classify_many(paths, output, params, quiet, jobs, ray, ray_address, force, cloud_params)
        return
    if output.is_dir():
        _fail(f"{output}: is a directory; for one log the output is an .npz or .mcap file")
    _check_output(output)  # before the work, not after it
    if any(r.status == "failed" for r in _classify_here(paths, [output], params, quiet, plot, plot_scans,
                                                        cloud_params)):
        raise typer.Exit(1)


def _check_plot(plot: Optional[Path], plot_scans: str, *, several: bool) -> None:
    """classify --plot: one log, a .png that can be written (checked before the work)."""
    if plot is None:
        if plot_scans:
            _fail(f"--plot-scans {plot_scans}: expected --plot PNG as well")
        return
    if several:
        _fail("--plot draws the labels of one log; classify several logs without it and draw each with dynslam show")
    if plot.suffix.lower() != ".png":
        _fail(f"--plot {plot}: expected a .png file")
    _check_output(plot)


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
    from .batch import LogResult, classify_file
    from .errors import DynslamError
    from .log import CloudLog

    results = []
    with _Phases(quiet) as bar:
        for path, target in zip(paths, targets):
            task = bar.add(path.name)
            progress, phase = _pipeline_callbacks(bar, task)
            t0 = time.perf_counter()
            try:
                log, result = classify_file(path, target, params, progress, phase, cloud_params=cloud_params)
                if plot is not None:
                    from .viz import parse_scans, plot_labels

                    phase("drawing")
                    scans = parse_scans(plot_scans, log.n_scans) if plot_scans else None
                    plot_labels(log, result.labels, plot, title=path.name, scans=scans, map_labels=result.map_labels,
                                poses=result.poses)
            except DynslamError as err:
                results.append(LogResult(str(path), str(target), "failed", seconds=time.perf_counter() - t0,
                                         error=str(err)))
                bar.remove(task)
                _error(str(err), bar.bar)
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

    from .batch import default_jobs, is_finished, run_many, skipped, summarise
    from .errors import DynslamError

    console = Console(highlight=False, soft_wrap=True)
    t_start = time.perf_counter()
    targets = [output / f"{p.stem}.labels.npz" for p in paths]
    stems: dict[Path, Path] = {}
    for p, t in zip(paths, targets):
        if t in stems:
            _fail(f"{p} and {stems[t]} would both write {t}; give logs with distinct names")
        stems[t] = p
    try:
        output.mkdir(exist_ok=True)  # _check_output has seen its parent
    except OSError as err:
        _fail(f"{output}: cannot create the output directory ({err.strerror})")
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
            _error(r.error)
        else:
            console.print(_done_line(Path(r.path).name, r.scans, r.dynamic / max(r.returns, 1), r.seconds, r.target,
                                     r.transient / max(r.returns, 1) if r.transient >= 0 else None), markup=False)

    if todo and n_jobs == 1 and not (ray or ray_address):
        results += _classify_here([p for p, _ in todo], [t for _, t in todo], params, quiet,
                                  cloud_params=cloud_params)
    elif todo:
        try:
            results += run_many(todo, params, jobs=n_jobs, ray=ray, ray_address=ray_address, on_result=report,
                                cloud_params=cloud_params)
        except DynslamError as err:
            _fail(str(err))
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


_LASER_HELP = ("the laser: a LaserScan topic of an MCAP file or bag, or a CARMEN log's laser record type "
               "(FLASER, RLASER, RAWLASER1..4, ROBOTLASER1..2); '' picks the only one")


def _classify_signature() -> inspect.Signature:
    """classify's parameters: the fixed ones, then one --flag per field of Params."""
    from .config import Params

    params = [
        inspect.Parameter("logs", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=list[Path],
                          default=typer.Argument(..., help=f"Log files ({_LOG_INPUTS}), directories of them, glob patterns.", show_default=False)),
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
            from .solvers import SOLVERS

            doc = f"{doc}: {', '.join(SOLVERS)}"
        if name == "scan_topic":
            names.append("--laser")
            doc = _LASER_HELP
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
    scan_topic: str = typer.Option("", "--scan-topic", "--laser", help=_LASER_HELP[0].upper() + _LASER_HELP[1:] + "."),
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
    from .errors import DynslamError
    from .io import read_log, write_log
    from .io.mcap import write_mcap_log

    _check_output(output)
    try:
        data = read_log(log, max_range_m=max_range_m, min_range_m=min_range_m,
                        scan_topic=scan_topic, odom_topic=odom_topic)
        if output.suffix.lower() == ".mcap":
            write_mcap_log(data, output, range_min_m=min_range_m, range_max_m=max_range_m)
        else:
            write_log(data, output)
    except DynslamError as err:
        _fail(str(err))
    typer.echo(f"{log.name}: {data.n_scans} scans x {data.n_beams} beams -> {output}")


# ------------------------------------------------------------------------------ demo


@app.command()
def demo(
    output: Path = typer.Option(Path("dynslam-demo"), "--output", "-o", help="Directory for the picture and labels."),
    seed: int = typer.Option(0, help="Seed of the generated scene."),
) -> None:
    """Generate a small scene (a room, a walking person), classify it and draw it.

    Needs no data: prints how many beams were found dynamic (and not permanent) against the
    truth, and writes [cyan]demo.png[/cyan] and [cyan]demo.labels.npz[/cyan] into the output
    directory.

    [bold]Examples[/bold]

      dynslam demo

      dynslam demo -o /tmp/demo --seed 3
    """
    from .config import Params
    from .errors import DynslamError
    from .io import write_labels
    from .pipeline import classify_log
    from .sim import demo_scene
    from .viz import plot_labels

    from .io.atomic import all_or_nothing

    _check_output(output, directory=True)
    params = Params()
    try:
        with _Phases(quiet=False) as bar:  # on standard error: the first command a user runs is not silent
            task = bar.add("demo")
            bar.phase(task, "generating")
            scene = demo_scene(seed=seed)
            t0 = time.perf_counter()
            progress, phase = _pipeline_callbacks(bar, task)
            phase("classifying")
            progress(0, scene.log.n_scans)
            result = classify_log(scene.log, params, progress=progress, phase=phase)
            bar.phase(task, "drawing")
            with all_or_nothing(output):
                write_labels(output / "demo.labels.npz", result.labels, scene.log.stamps, params.to_json(),
                             map_labels=result.map_labels, poses=result.poses)
                picture = plot_labels(scene.log, result.labels, output / "demo.png", truth=scene.truth, title="demo",
                                      map_labels=result.map_labels, map_truth=scene.map_truth, poses=result.poses)
            bar.remove(task)
    except DynslamError as err:
        _fail(str(err))
    lab, truth = result.labels, scene.truth
    beams = int((truth >= 0).sum())
    tp = int(((lab == 1) & (truth == 1)).sum())
    fp = int(((lab == 1) & (truth == 0)).sum())
    typer.echo(f"demo scene: {scene.log.n_scans} scans x {scene.log.n_beams} beams, {beams} returns, "
               f"classified in {time.perf_counter() - t0:.1f} s")
    typer.echo(f"truly dynamic: {int((truth == 1).sum())}; labelled dynamic: {int((lab == 1).sum())} "
               f"({tp} of them truly dynamic, {fp} static)")
    typer.echo(f"static beams kept: {int(((lab == 0) & (truth == 0)).sum())} of {int((truth == 0).sum())}")
    if result.map_labels is not None:
        maps, mt = result.map_labels, scene.map_truth
        typer.echo(f"map labels: {int((maps == 1).sum())} not permanent ({int(((maps == 1) & (mt == 1)).sum())} of "
                   f"them truly not), {int(((maps == 0) & (mt == 0)).sum())} of {int((mt == 0).sum())} permanent beams kept")
    typer.echo(f"picture: {picture}")
    typer.echo(f"labels: {output / 'demo.labels.npz'}")


# ------------------------------------------------------------------------------ simulate


def _key_values(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            _fail(f"--set {item!r}: expected KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


@app.command()
def simulate(
    scene: Optional[str] = typer.Argument(None, help="Scene family (see --list).", show_default=False),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="Directory for the log, truth and poses."),
    seed: int = typer.Option(0, help="Seed: the same seed gives the same scene."),
    set_: list[str] = typer.Option([], "--set", help="Scene parameter KEY=VALUE (repeatable; see --list)."),
    list_: bool = typer.Option(False, "--list", help="List the scene families and their parameters, and exit."),
) -> None:
    """Generate a labelled synthetic scene.

    Writes [cyan]SCENE-seedN.log[/cyan] (CARMEN text log, odometry poses: every command reads
    it; [cyan]SCENE-seedN.mcap[/cyan] instead for a sensor the text log cannot hold, e.g. a
    270 deg field of view), [cyan]SCENE-seedN.truth.npz[/cyan] (true labels and map labels,
    the labels contract) and [cyan]SCENE-seedN.tum[/cyan] (true laser poses, TUM: t x y z qx
    qy qz qw).

    [bold]Examples[/bold]

      dynslam simulate crowd -o scenes --seed 3

      dynslam simulate street -o scenes --set car_speed_mps=15 --set n_cars=12

      dynslam simulate rooms -o scenes --seed 3 --set sensor=default

      # a 16-ring lidar: .mcap + per-point truth
      dynslam simulate lab3d -o scenes --seed 11
    """
    from .errors import DynslamError
    from .sim import SCENES, make_scene, scene_params, write_scene
    from .sim.lidar3d import FAMILIES_3D

    if list_:
        for name, fam in SCENES.items():
            typer.echo(f"{name}: {fam.doc}")
            typer.echo("    " + ", ".join(f"{k}={v!r}" for k, v in scene_params(name).items()))
        for name in FAMILIES_3D:
            typer.echo(f"{name}3d: a 16-ring lidar (PointCloud2 on /points, drifting odometry on /odom) in a "
                       f"{name} (sim.lidar3d); per-point truth")
            typer.echo("    n_scans=100, rings=16 (16, 32 or 64)")
        return
    if scene is None or output is None:
        _fail("expected a SCENE and --output DIR (or --list)")
    overrides = _key_values(set_)
    _check_output(output, directory=True)
    if scene.endswith("3d") and scene[:-2] in FAMILIES_3D:
        _simulate_3d(scene, seed, output, overrides)
        return
    try:
        sc = make_scene(scene, seed, **overrides)
        stem = f"{scene}-seed{seed}"
        paths = write_scene(sc, output, stem, {"scene": scene, "seed": seed, "overrides": overrides, "truth": True})
    except DynslamError as err:
        _fail(str(err))
    except OSError as err:
        _fail(f"{output}: cannot write ({err.strerror})")
    returns = int((sc.truth >= 0).sum())
    typer.echo(f"{scene} seed {seed}: {sc.log.n_scans} scans x {sc.log.n_beams} beams, {returns} returns, "
               f"{int((sc.truth == 1).sum())} dynamic, {int((sc.map_truth == 1).sum())} not permanent")
    for kind, path in paths.items():
        typer.echo(f"{kind}: {path}")


def _simulate_3d(scene: str, seed: int, output: Path, overrides: dict[str, str]) -> None:
    """dynslam simulate for a ring-lidar family: SCENE-seedN.mcap and SCENE-seedN.truth.npz."""
    from .errors import DynslamError
    from .sim.io import write_ring_scene
    from .sim.lidar3d import ring_scene

    known = {"n_scans": int, "rings": int}
    unknown = set(overrides) - set(known)
    if unknown:
        _fail(f"--set {sorted(unknown)[0]}: {scene} takes {', '.join(known)}")
    try:
        opts = {k: known[k](v) for k, v in overrides.items()}
    except ValueError:
        _fail(f"--set: expected whole numbers for {', '.join(overrides)}")
    try:
        sc = ring_scene(scene[:-2], seed, **opts)
        paths = write_ring_scene(sc, output, f"{scene}-seed{seed}",
                                 {"scene": scene, "seed": seed, "overrides": overrides, "truth": True})
    except DynslamError as err:
        _fail(str(err))
    except OSError as err:
        _fail(f"{output}: cannot write ({err.strerror})")
    n = sum(len(c) for c in sc.clouds)
    moving = sum(int((t == 1).sum()) for t in sc.truth)
    typer.echo(f"{scene} seed {seed}: {len(sc.clouds)} clouds, {n} points, {moving} on moving objects")
    for kind, path in paths.items():
        typer.echo(f"{kind}: {path}")


# ------------------------------------------------------------------------------ score


@app.command()
def score(
    truth: Path = typer.Argument(..., help="True labels (.npz, the labels contract)."),
    pred: Path = typer.Argument(..., help="Predicted labels (.npz, e.g. from dynslam classify)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
) -> None:
    """Score predicted labels against the truth: SA, DA, AA, precision, recall, F1.

    A beam counts as kept only if labelled 0; only beams with a return in the truth count.
    Where both files hold map labels (the truth from dynslam simulate, the prediction from
    dynslam classify), those are scored too, against the map truth. Point clouds (both
    files with point labels) are scored per point.

    [bold]Example[/bold]

      dynslam score scenes/crowd-seed3.truth.npz \\
          labels/crowd-seed3.labels.npz --json
    """
    import json

    import numpy as np

    from .errors import DynslamError
    from .io import read_labels
    from .metrics import format_scores, score as score_labels

    try:
        t, p = read_labels(truth), read_labels(pred)
        if t.point_labels is not None and p.point_labels is not None:  # point clouds: every point
            counts = ([len(a) for a in t.point_labels], [len(a) for a in p.point_labels])
            if counts[0] != counts[1]:
                raise DynslamError(f"{pred}: point labels of {len(counts[1])} clouds do not match the truth "
                                   f"{truth} ({len(counts[0])} clouds); expected the same points per cloud")
            s = score_labels(np.concatenate(t.point_labels)[None], np.concatenate(p.point_labels)[None])
            typer.echo(json.dumps({"points": s.to_dict()}, sort_keys=True) if as_json
                       else "point labels (every point of every cloud)\n" + format_scores(s))
            return
        if t.labels.shape != p.labels.shape:
            raise DynslamError(
                f"{pred}: labels have shape {p.labels.shape}, the truth {truth} {t.labels.shape}; expected the same"
            )
        s = score_labels(t.labels, p.labels)
        m = score_labels(t.map_labels, p.map_labels) if t.map_labels is not None and p.map_labels is not None else None
    except DynslamError as err:
        _fail(str(err))
    if as_json:
        out = s.to_dict()
        if m is not None:
            out["map_labels"] = m.to_dict()
        typer.echo(json.dumps(out, sort_keys=True))
    else:
        typer.echo(("labels (moving within their window)\n" if m is not None else "") + format_scores(s))
        if m is not None:
            typer.echo("\nmap labels (not a permanent part of the world)\n" + format_scores(m))


# ------------------------------------------------------------------------------ sweep


@app.command("sweep")
def sweep_command(
    logs: Optional[list[Path]] = typer.Argument(None, help=f"Log files ({_LOG_INPUTS}; laser scans).", show_default=False),
    grid: list[str] = typer.Option([], "--grid", "-g", help="NAME=LO:HI:N, N values from LO to HI (repeatable: a product grid)."),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="CSV to write (a .json and, for 2-D grids, a .png beside it)."),
    truth: list[Path] = typer.Option([], "--truth", help="True labels .npz of each log, in order (default: <stem>.truth.npz beside the log, if there)."),
    config: Optional[Path] = typer.Option(None, "--config", "-c", help="JSON or TOML file of the other parameters."),
    set_: list[str] = typer.Option([], "--set", help="Other parameter NAME=VALUE (repeatable), e.g. window=10."),
    list_: bool = typer.Option(False, "--list", help="List the numeric parameters (default, unit; inert ones "
                                                     "for --config/--set marked) and exit."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Classify logs over a grid of numeric parameters in one compiled program.

    Numeric parameters travel as arrays, so the whole grid is vmapped (no recompilation per
    grid point). With true labels (the simulator's [cyan]<stem>.truth.npz[/cyan] beside each
    log, or --truth) each grid point gets SA, DA, AA, precision and F1 (all logs' beams
    pooled) and, against the map truth, map_sa, map_da, map_aa; always the share of returns
    labelled dynamic, the share not permanent and the mean window energy. The map labels take
    one pass per grid point after the grid's windows (--set map_labels=false: none).

    [bold]Examples[/bold]

      dynslam sweep --list

      dynslam sweep scenes/crowd-seed3.log -o crowd.csv \\
          --grid delta0_m=0.02:0.2:8 --grid gate_radius_m=0.5:1.5:8

      dynslam sweep robotdata1.log -o r1.csv \\
          -g init_threshold=0.5:3:16 --set window=10
    """
    import math

    from .errors import DynslamError, InputError
    from .io import read_labels, read_log
    from .sweep import numeric_parameters, parse_grid, sweep_logs, write_sweep

    if list_:
        try:
            base = _params(config, {})
            if set_:
                base = _set_params(base, set_)
        except DynslamError as err:
            _fail(str(err))
        inert = base.inert()
        for name, default, unit, doc in numeric_parameters():
            note = f"  [inert: {inert[name]}]" if name in inert else ""
            typer.echo(f"{name} = {default!r} ({unit}){note}  {doc}")
        return
    if not logs or output is None or not grid:
        _fail("expected LOG..., --grid NAME=LO:HI:N and --output OUT.csv (or --list)")
    if output.suffix.lower() in (".json", ".png"):
        _fail(f"{output}: the sweep writes a .csv with a .json and a .png beside it; expected a name "
              f"that is none of those two, e.g. {output.with_suffix('.csv')}")
    _check_output(output)  # OUT.json and OUT.png go beside it
    try:
        base = _params(config, {})
        if set_:
            base = _set_params(base, set_)
        g = parse_grid(grid, base)
        if truth and len(truth) != len(logs):
            raise InputError(f"{len(truth)} --truth files for {len(logs)} logs; give one per log, in order")
        read, truths, map_truths = [], [], []
        for k, path in enumerate(logs):
            log = read_log(path, max_range_m=base.max_range_m, min_range_m=base.min_range_m, scan_topic=base.scan_topic,
                           odom_topic=base.odom_topic, odom_frame=base.odom_frame)
            beside = path.with_name(f"{path.stem}.truth.npz")
            t_path = truth[k] if truth else (beside if beside.exists() else None)
            read.append(log)
            t_file = read_labels(t_path) if t_path is not None else None
            truths.append(t_file.labels if t_file is not None else None)
            map_truths.append(t_file.map_labels if t_file is not None else None)
        if any(t is not None for t in truths) and not all(t is not None for t in truths):
            missing = [str(p) for p, t in zip(logs, truths) if t is None]
            raise InputError(f"true labels for some logs but not for {', '.join(missing)}; give all or none (--truth)")
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        t0 = time.perf_counter()
        with Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), disable=quiet) as bar:
            task = bar.add_task("sweep", total=None)
            result = sweep_logs(read, truths, base, g, map_truths=map_truths,
                                progress=lambda done, total: bar.update(task, completed=done, total=total))
        seconds = time.perf_counter() - t0
        paths = write_sweep(result, output, base)
    except DynslamError as err:
        _fail(str(err))
    n_scans = sum(log.n_scans for log in read)
    typer.echo(f"{len(result.rows)} grid points ({' x '.join(map(str, g.shape))} of {', '.join(g.names)}) "
               f"x {len(read)} log(s), {n_scans} scans: {seconds:.1f} s")
    key = "aa" if result.labelled else None
    if key:
        best = max(result.rows, key=lambda r: -math.inf if math.isnan(r[key]) else r[key])
        typer.echo("best AA {:.4f} (SA {:.4f}, DA {:.4f}) at ".format(best["aa"], best["sa"], best["da"])
                   + ", ".join(f"{n}={best[n]:.6g}" for n in g.names))
    typer.echo("wrote " + ", ".join(str(p) for p in paths))


# ------------------------------------------------------------------------------ tune


@app.command()
def tune(
    output: Path = typer.Option(..., "--output", "-o", help="JSON config to write (for dynslam classify --config)."),
    scenes: str = typer.Option("", help="Training scene families, comma separated (default: those the shipped "
                                        "defaults were tuned on, dynslam_jax.tune.TRAIN_SCENES; all: dynslam "
                                        "simulate --list)."),
    seeds: str = typer.Option("1,2,3", help="Training seeds, comma separated (keep 11 and up for held-back scoring)."),
    names: str = typer.Option("", help="Parameters to tune, comma separated (default: those of the start's "
                                       "association; see docs/simulation_and_tuning.md)."),
    start: str = typer.Option("defaults", help="Numeric start: 'defaults' (the shipped defaults) or 'paper' "
                                             "(the default pipeline with the paper's values and energy)."),
    steps: int = typer.Option(300, help="Adam steps."),
    batch: int = typer.Option(32, help="Windows of 180 beams per step (fewer for larger scans)."),
    lr: float = typer.Option(0.1, help="Adam learning rate (on log-parameters)."),
    every: int = typer.Option(2, help="Use every N-th window of each training scene."),
    config: Optional[Path] = typer.Option(None, "--config", "-c", help="Starting parameters (JSON or TOML), "
                                                                        "instead of --start."),
    seed: int = typer.Option(0, help="Seed of the batch sampling."),
    objective: str = typer.Option("labels", help="What the loss scores: 'labels' (the window labels against "
                                                 "the instantaneous truth), 'map' (the map labels against the map "
                                                 "truth, the map energy's numbers by default) or 'both'."),
    map_static_weight: float = typer.Option(1.0, help="Map objective: weight of the permanent beams against the "
                                                      "transient ones (experiments/make_map_defaults.py uses 4)."),
) -> None:
    """Tune numeric parameters by gradient descent on labelled synthetic scenes.

    A differentiable surrogate of the classifier -- the same features and energy, the solver
    replaced by mean-field marginals with implicit gradients -- is fitted to the true labels with
    Adam. The written config is complete: `dynslam classify --config` runs it as it was tuned.
    With --start paper and the other options at their defaults this is the run that produced the
    shipped defaults (experiments/make_defaults.py; about 25 minutes on 2 cores). --objective
    map tunes the map energy's numbers against the map truth (its motion field fed with the
    window's P(dynamic)); experiments/make_map_defaults.py is that run on the training families
    and the revisit pair, with --map-static-weight 4 and --steps 400 --lr 0.05.

    [bold]Examples[/bold]

      dynslam tune -o tuned.json --start paper --steps 200 && \\
          dynslam classify run.log -o run.npz --config tuned.json

      dynslam tune -o map.json --objective map \\
          --scenes revisit,rooms --steps 100
    """
    import math

    from .config import Params
    from .errors import DynslamError
    from .io.atomic import check_writable
    from .tune import MAP_TUNED, OBJECTIVES, TRAIN_SCENES, paper_start, scene_windows, tune as run_tune, tuned_names
    from .tune import write_params

    if objective not in OBJECTIVES:
        _fail(f"--objective {objective!r}: expected one of {', '.join(OBJECTIVES)}")
    if not (math.isfinite(map_static_weight) and map_static_weight > 0):
        _fail(f"--map-static-weight {map_static_weight:g}: expected a positive number")
    if steps < 0 or batch < 1 or every < 1 or not (math.isfinite(lr) and lr > 0):
        _fail(f"--steps {steps}, --batch {batch}, --every {every}, --lr {lr:g}: expected steps >= 0, batch >= 1, "
              f"every >= 1 and a finite lr > 0")
    if start not in ("defaults", "paper"):
        _fail(f"--start {start!r}: expected 'defaults' or 'paper'")
    try:
        check_writable(output)
        base = _params(config, {}) if config else (paper_start() if start == "paper" else Params())
        seed_list = [int(s) for s in seeds.split(",") if s.strip()]
        scene_list = [s.strip() for s in scenes.split(",") if s.strip()] or list(TRAIN_SCENES)
        defaults = {"labels": tuned_names(base), "map": MAP_TUNED, "both": tuned_names(base) + MAP_TUNED}[objective]
        name_list = tuple(n.strip() for n in names.split(",") if n.strip()) or defaults
        train = scene_windows(scene_list, seed_list, base, every=every, map_truth=objective != "labels")
        n_windows = sum(len(g.dist) for g in train)
        typer.echo(f"training on {n_windows} windows of {', '.join(scene_list)} (seeds {seeds}), "
                   f"{base.association} association, tuning {', '.join(name_list)}")
        every_step = max(steps // 10, 1)
        result = run_tune(train, base, names=name_list, steps=steps, batch=batch, lr=lr, seed=seed, objective=objective,
                          map_static_weight=map_static_weight, callback=lambda k, loss, v: (_check_interrupted(), typer.echo(f"step {k + 1:4d}  loss {loss:.4f}")
                                                       if (k + 1) % every_step == 0 else None))
        write_params(output, result.params)
    except ValueError as err:
        _fail(f"expected comma-separated integers for --seeds: {err}")
    except DynslamError as err:
        _fail(str(err))
    for n in name_list:
        typer.echo(f"{n}: {getattr(base, n):g} -> {getattr(result.params, n):.6g}")
    typer.echo(f"wrote {output}: the {base.association} pipeline with the tuned values (every other parameter as "
               f"the start); `dynslam classify --config {output}` uses it")


# ------------------------------------------------------------------------------ map


@app.command("map")
def map_command(
    log_path: Path = typer.Argument(..., metavar="LOG", help=f"Log file ({_LOG_INPUTS}).", show_default=False),
    output: Path = typer.Option(..., "--output", "-o", help="Directory for the outputs (created if missing)."),
    labels: Optional[Path] = typer.Option(None, "--labels", help="Labels .npz from `dynslam classify` (else the log is classified first)."),
    no_filter: bool = typer.Option(False, "--no-filter", help="Map with every beam, the moving ones too."),
    keep: str = typer.Option("permanent", "--keep", help="The beams mapped: 'permanent' (map labels 0: not moving, "
                             "and no other time of the log sees free space there) or 'static' (labels 0: not "
                             "moving within their window)."),
    odometry: str = typer.Option("numpy-icp", "--odometry", help="numpy-icp or kiss-icp."),
    config: Optional[Path] = typer.Option(None, "--config", "-c", help="JSON or TOML file of parameters (classification and mapping)."),
    scan_topic: str = typer.Option("", "--scan-topic", "--laser", show_default=False,
                                   help=_LASER_HELP[0].upper() + _LASER_HELP[1:] + " (else the config's scan_topic)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Register the scans on their permanent beams and build an occupancy grid.

    [bold]Examples[/bold]

      dynslam map robotdata1.log -o map-r1/

      dynslam map robotdata1.log -o map-r1-static/ --keep static

      dynslam map robotdata1.log -o map-r1-all/ --no-filter --odometry kiss-icp

    By default the beams mapped are the permanent ones (map labels 0); --keep static maps the
    beams that do not move within their window (labels 0), which keeps what stood still and
    left. Writes [cyan]trajectory.tum[/cyan] (laser poses, metres), [cyan]map.pgm[/cyan] +
    [cyan]map.yaml[/cyan] (ROS map_server), [cyan]map.png[/cyan] and [cyan]map_labels.png[/cyan]
    (mapped beams blue, the others red). The progress line names the phase: reading,
    compiling, classifying, registering (ICP, counted in scans), building the grid, writing.
    """
    import numpy as np

    from .errors import DynslamError, InputError
    from .io import read_labels, read_log
    from .mapping.odometry import BACKENDS

    if odometry not in BACKENDS:
        _fail(f"--odometry {odometry!r}: expected one of {', '.join(BACKENDS)}")
    if keep not in ("permanent", "static"):
        _fail(f"--keep {keep!r}: expected 'permanent' or 'static'")
    _check_output(output, directory=True)
    note = ""
    try:
        params = _params(config, {"scan_topic": scan_topic or None})
        with _Phases(quiet) as bar:
            task = bar.add(log_path.name)
            bar.phase(task, "reading")
            log = read_log(log_path, max_range_m=params.max_range_m, min_range_m=params.min_range_m,
                           scan_topic=params.scan_topic, odom_topic=params.odom_topic, odom_frame=params.odom_frame)
            lab = None
            if labels is not None:
                found = read_labels(labels)
                lab = found.labels
                if lab.shape != (log.n_scans, log.n_beams):
                    raise InputError(f"{labels}: labels have shape {lab.shape}; {log_path} has "
                                     f"{log.n_scans} scans x {log.n_beams} beams")
                if keep == "permanent":
                    if found.map_labels is not None:
                        lab = found.map_labels
                    else:
                        note = f"; {labels.name} has no map labels: its static beams mapped"
            t0 = time.perf_counter()
            if lab is None and not no_filter:
                from .pipeline import classify_log

                progress, phase = _pipeline_callbacks(bar, task)
                phase("classifying")
                progress(0, log.n_scans)
                res = classify_log(log, params.replace(map_labels=keep == "permanent"), progress=progress, phase=phase)
                lab = res.map_labels if keep == "permanent" else res.labels
            t_classify = time.perf_counter() - t0
            from .mapping import build_map, map_quality
            from .mapping.writers import write_map_outputs

            t1 = time.perf_counter()
            result = build_map(log, lab, filtered=not no_filter, backend=odometry, params=params,
                               progress=lambda done, total: bar.scans(task, done, total),
                               phase=lambda name: bar.phase(task, name, log.n_scans if name == "registering" else None))
            t_map = time.perf_counter() - t1
            bar.phase(task, "writing")
            paths = write_map_outputs(output, log, result)  # all files (and the directory) or none
            bar.remove(task)
    except DynslamError as err:
        _fail(str(err))
    q = map_quality(result.grid)
    h, w = result.grid.log_odds.shape
    res_m = result.odometry.residual_m
    kept = "every beam" if no_filter else ("permanent beams" if keep == "permanent" and not note else "static beams")
    typer.echo(f"{log_path.name}: {log.n_scans} scans, {kept}, {odometry}"
               + (f"; classified in {t_classify:.1f} s" if t_classify > 0.05 else "") + note)
    typer.echo(f"registered {int(result.odometry.registered.sum())} of {log.n_scans - 1} scans in {t_map:.1f} s "
               f"(with the grid); mean ICP residual "
               + (f"{np.nanmean(res_m):.3f} m" if np.isfinite(res_m).any() else "n/a"))
    typer.echo(f"grid {w} x {h} cells of {result.grid.resolution_m} m; {q['uncertain_share']:.1%} of the observed "
               f"cells neither free nor occupied")
    typer.echo("wrote " + ", ".join(str(p) for p in paths))


# ------------------------------------------------------------------------------ stream


def _set_params(base, items: list[str]):
    """``base`` with ``--set NAME=VALUE`` overrides (each VALUE read as its field's type by
    ``Params.from_dict``; unknown names get a suggestion)."""
    from .config import Params

    return Params.from_dict({**base.to_dict(), **_key_values(items)}, source="--set")


def _ms(seconds) -> str:
    import numpy as np

    v = np.asarray(seconds) * 1e3
    if not v.size:
        return "n/a"
    return f"mean {v.mean():.1f} ms, p99 {np.percentile(v, 99):.1f} ms, worst {v.max():.1f} ms"


@app.command("stream")
def stream_command(
    log_path: Path = typer.Argument(..., metavar="IN", help=f"Log to replay ({_LOG_INPUTS}).", show_default=False),
    output: Path = typer.Option(..., "--output", "-o", help="The labelled MCAP (.mcap), written as the labels come."),
    rate: float = typer.Option(1.0, "--rate", help="Replay speed: 1 the recorded rate, 2 twice as fast, 0 as fast "
                               "as possible."),
    map_: bool = typer.Option(False, "--map", help="Register the static beams online (numpy ICP) and publish the "
                              "occupancy grid on /map."),
    map_every: int = typer.Option(10, "--map-every", help="With --map: publish the grid every this many scans."),
    serve: bool = typer.Option(False, "--serve", help="Serve the labelled scans, pose and grid to Foxglove over a "
                               "WebSocket (needs the live extra: pip install dynslam-jax\\[live])."),
    host: str = typer.Option("127.0.0.1", "--host", help="With --serve: the address to listen on."),
    port: int = typer.Option(8765, "--port", help="With --serve: the port (0: any free port)."),
    wait: float = typer.Option(0.0, "--wait", help="With --serve: wait up to this many seconds for Foxglove to "
                               "subscribe before the replay starts."),
    config: Optional[Path] = typer.Option(None, "--config", "-c", help="JSON or TOML file of parameters."),
    set_: list[str] = typer.Option([], "--set", help="Parameter NAME=VALUE (repeatable; dynslam params lists them)."),
) -> None:
    """Replay a log at its recorded rate, label each scan online, write the labels as they come.

    [bold]Examples[/bold]

      # at the recorded rate
      dynslam stream robotdata1.log -o r1.stream.mcap

      # as fast as possible
      dynslam stream robotdata1.log -o r1.stream.mcap --rate 0

      # no waiting
      dynslam stream run.mcap -o run.stream.mcap --set window_placement=past

      # open ws://127.0.0.1:8765 in Foxglove
      dynslam stream robotdata1.log -o r1.mcap --map --serve --wait 30

    Each scan is labelled as soon as its window is complete: with centred windows (the default)
    t/2 scans after it, with [cyan]--set window_placement=past[/cyan] at once. The labels are
    those of [cyan]dynslam classify[/cyan] with the same parameters. The MCAP holds /scan,
    [cyan]/scan/static[/cyan], [cyan]/scan/dynamic[/cyan] (sensor_msgs/LaserScan, the other beams
    +inf), /tf, /tf_static and with --map [cyan]/map[/cyan] (nav_msgs/OccupancyGrid); it is
    written as the labels come, under a temporary name, and appears when the log ends.

    Prints the time per scan (mean, p99, worst), the latency from a scan's arrival to its labels,
    and whether the work kept up with the laser.
    """
    import math

    import numpy as np

    from .config import Params
    from .errors import DynslamError
    from .io import read_log
    from .online import Stream
    from .online.replay import replay

    if output.suffix.lower() != ".mcap":
        _fail(f"{output}: the stream's output is an MCAP; expected a name ending in .mcap")
    if not (math.isfinite(rate) and rate >= 0):
        _fail(f"--rate {rate}: expected 0 (as fast as possible) or a positive speed-up")
    if map_every < 1:
        _fail(f"--map-every {map_every}: expected a positive number of scans")
    _check_output(output)
    outputs: list = []
    ok = False
    try:
        params = _set_params(Params.from_file(config) if config else Params(), set_)
        log = read_log(log_path, max_range_m=params.max_range_m, min_range_m=params.min_range_m,
                       scan_topic=params.scan_topic, odom_topic=params.odom_topic, odom_frame=params.odom_frame)
        stream = Stream(params, beam_angles_rad=log.beam_angles_rad, source=str(log_path))
        from .pipeline import check_length
        from .online.outputs import McapOutput

        check_length(log.n_scans, params.window, str(log_path))
        mapper = None
        if map_:
            from .online.mapper import OnlineMapper

            mapper = OnlineMapper(log.beam_angles_rad, params)
        live = None
        if serve:
            from .online.live import LiveView

            live = LiveView(log.beam_angles_rad, host=host, port=port)
            outputs.append(live)
            typer.echo(f"live view: {live.url} (Foxglove: Open connection, Foxglove WebSocket)")
        outputs.append(McapOutput(output, log.beam_angles_rad, range_min_m=params.min_range_m,
                                  range_max_m=params.max_range_m, params_json=params.to_json(), source=str(log_path)))
        if live is not None and wait > 0 and not live.wait_for_client(wait):
            typer.echo(f"no client subscribed within {wait:g} s; replaying anyway")
        compile_s = stream.compile()  # before the laser starts, not while its scans queue up
        pace = "as fast as possible" if rate == 0 else f"at {rate:g}x the recorded rate"
        typer.echo(f"{log_path.name}: {log.n_scans} scans x {log.n_beams} beams {pace}; window {params.window} "
                   f"{params.window_placement}: each scan is labelled {stream.latency_scans} scans after it arrives "
                   f"(compiled in {compile_s:.1f} s)")
        stats = replay(log, stream, outputs, rate=rate, mapper=mapper, map_every=map_every, stop=_check_interrupted,
                       progress=_stream_ticker(log_path.name))
        ok = True
    except DynslamError as err:
        _fail(str(err))
    finally:
        for out in outputs:
            out.close(ok)
    laser_hz = 1.0 / stats.period_s if stats.period_s > 0 else math.inf
    typer.echo(f"labelled {log.n_scans} scans in {stats.wall_s:.1f} s ({log.n_scans / stats.wall_s:.0f} scans/s), "
               f"{stats.dynamic / max(stats.returns, 1):.1%} of returns dynamic -> {output}")
    typer.echo(f"classification per scan: {_ms(stats.push_s)}")
    typer.echo(f"all work per scan (labels, {'map, ' if map_ else ''}outputs): {_ms(stats.step_s)}")
    wait_s = stream.latency_scans * stats.period_s
    typer.echo(f"latency scan -> labels: {_ms(stats.latency_s)} (the window waits {stream.latency_scans} scans"
               + (f", {wait_s * 1e3:.0f} ms at this rate)" if rate > 0 else ")"))
    behind = float(np.max(stats.behind_s(), initial=0.0))
    judged = "" if rate > 0 else " at the recorded rate"
    typer.echo(f"kept up with the laser ({laser_hz:.1f} scans/s{judged}): {'yes' if stats.kept_up() else 'no'} "
               f"(at most {behind * 1e3:.0f} ms behind; a scan every {stats.period_s * 1e3:.0f} ms)")


def _stream_ticker(name: str, every_s: float = _Phases.EVERY_S):
    """``replay``'s progress callback: a line on standard error every ``every_s`` seconds and at
    the end -- scans labelled, their rate, the latest latency from arrival to labels."""
    state = {"t0": time.monotonic(), "last": 0.0}

    def tick(done: int, total: int, latency_s: float) -> None:
        now = time.monotonic()
        if now - state["last"] < every_s and done < total:
            return
        state["last"] = now
        rate = done / max(now - state["t0"], 1e-9)
        typer.echo(f"{name}: {done}/{total} scans labelled, {rate:.1f} scans/s, latency {latency_s * 1e3:.0f} ms",
                   err=True)

    return tick


@app.command("eval-traj")
def eval_traj(
    truth: Path = typer.Argument(..., metavar="TRUTH.tum", help="Reference trajectory (TUM).", show_default=False),
    estimate: Path = typer.Argument(..., metavar="EST.tum", help="Estimated trajectory (TUM).", show_default=False),
    max_diff_s: float = typer.Option(0.01, "--max-diff", help="Time stamps closer than this are associated (s)."),
) -> None:
    """ATE (after a rigid 2D alignment) and RPE (delta 1 frame) of EST against TRUTH.

    The same figures as [cyan]evo_ape tum TRUTH EST -a[/cyan] and [cyan]evo_rpe tum TRUTH EST[/cyan]
    (translation part; RPE rotation in degrees as with [cyan]-r angle_deg[/cyan]), in the plane.

    [bold]Example[/bold]

      dynslam simulate crowd -o sim && dynslam map sim/crowd-seed0.log -o map && \\
          dynslam eval-traj sim/crowd-seed0.tum map/trajectory.tum
    """
    from .errors import DynslamError
    from .io.tum import read_tum
    from .mapping.metrics import trajectory_errors

    try:
        ts, tp = read_tum(truth)
        es, ep = read_tum(estimate)
        try:
            res = trajectory_errors(ts, tp, es, ep, max_diff_s=max_diff_s)
        except ValueError as err:
            raise DynslamError(f"{truth} vs {estimate}: {err}") from None
    except DynslamError as err:
        _fail(str(err))
    typer.echo(f"{res.n_pairs} associated poses (of {len(ts)} and {len(es)})")
    names = ("rmse", "mean", "median", "std", "min", "max", "sse")
    typer.echo(f"{'':10s}" + "".join(f"{n:>10s}" for n in names))
    for label, stats in (("ATE m", res.ate_m), ("RPE m", res.rpe_m), ("RPE deg", res.rpe_deg)):
        typer.echo(f"{label:10s}" + "".join(f"{stats[n]:10.4f}" for n in names))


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
    from .config import NumericParams, Params

    starts = {first: heading for heading, first in PARAM_STAGES}
    stages: list[tuple[str, list]] = []
    for name, default, static, doc in Params.describe():
        if name in starts or not stages:
            stages.append((starts.get(name, PARAM_STAGES[0][0]), []))
        heading = stages[-1][0]
        compiled = not heading.startswith(_UNCOMPILED_STAGES) and name not in _UNCOMPILED
        tag = "sweep" if name in NumericParams._fields else ("recompiles" if static and compiled else "")
        stages[-1][1].append((name, default, tag, _LASER_HELP if name == "scan_topic" else doc))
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
    from .config import Params
    from .errors import DynslamError

    try:
        inert = _params(config, {}).inert() if config else Params().inert()
    except DynslamError as err:
        _fail(str(err))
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
        _fail(f"--around {text!r}: expected X,Y or X,Y,R in metres (R > 0), e.g. -2,-2,3")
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

    from .errors import DynslamError, InputError
    from .io import read_labels, read_log
    from .viz import parse_scans, plot_labels

    if output.suffix.lower() != ".png":
        _fail(f"--output {output}: expected a .png file")
    if not (math.isfinite(px_per_m) and px_per_m > 0):
        _fail(f"--px-per-m {px_per_m:g}: expected a positive number")
    _check_output(output)
    try:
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
    except DynslamError as err:
        _fail(str(err))
    picked = range(log.n_scans)[sel or slice(None)]
    dyn = int((lab.labels[sel or slice(None)] == 1).sum())
    typer.echo(f"{log_path.name}: scans {picked.start}-{picked.stop - 1}, {dyn} dynamic returns -> {output}")


_interrupted = False  # set by a Ctrl-C during a command; see _interruptible


def _check_interrupted() -> None:
    """Raise KeyboardInterrupt if Ctrl-C came during the command. Long loops call this between
    steps: a KeyboardInterrupt raised while native (XLA) code calls back into Python can be
    swallowed there, and this flag is not."""
    if _interrupted:
        raise KeyboardInterrupt


def _interruptible(fn):
    """Ctrl-C inside a command: one line on stderr and exit status 130. Outputs are written
    atomically, so an interrupted command leaves none half-written (and no temporary)."""
    import gc
    import signal

    def on_sigint(signum, frame):
        global _interrupted
        _interrupted = True
        # Inside a garbage-collector callback (JAX frees XLA buffers from one) an exception
        # cannot propagate: Python prints it as a traceback and goes on. There the flag alone
        # stops the command, at its next progress step (_check_interrupted).
        callbacks = {getattr(cb, "__code__", None) for cb in gc.callbacks}
        f = frame
        while f is not None:
            if f.f_code in callbacks:
                return
            f = f.f_back
        raise KeyboardInterrupt

    @functools.wraps(fn)
    def run(*args: Any, **kwargs: Any) -> Any:
        global _interrupted
        _interrupted = False
        # only where Ctrl-C would interrupt anyway (not where SIGINT is ignored, e.g. nohup)
        ours = signal.getsignal(signal.SIGINT) is signal.default_int_handler
        previous = signal.signal(signal.SIGINT, on_sigint) if ours else None
        try:
            return fn(*args, **kwargs)  # a command that finished has written whole outputs: success
        except KeyboardInterrupt:
            typer.echo("interrupted: nothing half-written was left; run the command again", err=True)
            raise typer.Exit(130) from None
        finally:
            if ours:
                signal.signal(signal.SIGINT, previous)

    return run


def _warnings_as_lines(fn):
    """A :class:`~dynslam_jax.DynslamWarning` during a command prints as one
    ``warning: ...`` line on standard error, every time it is raised."""
    import warnings

    from .errors import DynslamWarning

    @functools.wraps(fn)
    def run(*args: Any, **kwargs: Any) -> Any:
        with warnings.catch_warnings():
            warnings.simplefilter("always", DynslamWarning)
            previous = warnings.showwarning

            def show(message, category, filename, lineno, file=None, line=None):
                if issubclass(category, DynslamWarning):
                    typer.echo(f"warning: {message}", err=True)
                else:
                    previous(message, category, filename, lineno, file, line)

            warnings.showwarning = show
            return fn(*args, **kwargs)

    return run


for _info in app.registered_commands:
    _info.callback = _warnings_as_lines(_interruptible(_info.callback))
    _info.cls = _Command


def main() -> None:
    """The console script. Ctrl-C exits 130 (typer turns it into that status inside a command;
    this catches it outside one); outputs are atomic, so nothing half-written is left."""
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()

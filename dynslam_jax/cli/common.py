"""What every ``dynslam`` command shares: the typer app, help reflow, the compilation cache,
error lines, the output rule, progress, Ctrl-C and warnings."""

from __future__ import annotations

import functools
import inspect
import sys
import time
from pathlib import Path
from typing import Any, Optional

import typer
import typer.core

#: what a log argument accepts, for the help texts: the extensions of dynslam_jax.io.READERS,
#: written out so that a command's --help does not import the readers (and numpy, mcap);
#: tests/test_cli.py checks that they are the registered readers
LOG_INPUTS = ".log, .txt, .clf, .mcap, .bag, .db3, or a ROS 2 bag directory"


def _no_bool_metavar(params: list) -> list:
    """On/off flags without a type in the help (typer would show '<bool>' for them)."""
    for param in params:
        if getattr(param, "is_flag", False) and param.metavar is None:
            param.metavar = ""
    return params


def reflow(doc: str) -> str:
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


class Command(typer.core.TyperCommand):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if self.help:
            self.help = reflow(self.help)

    def get_params(self, ctx):
        return _no_bool_metavar(super().get_params(ctx))


class Group(typer.core.TyperGroup):
    def get_params(self, ctx):
        return _no_bool_metavar(super().get_params(ctx))


app = typer.Typer(
    name="dynslam",
    help="Find the moving objects in laser scans (landscape theory of aggregation, JAX).",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
    cls=Group,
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


_executables: Path | None = None  # where this command keeps compiled executables (None: off)


def with_executables(fn):
    """Run a command with :mod:`dynslam_jax.executables` kept in the cache directory (set by the
    app's callback; off with --no-cache), and the library's default (off) after it."""
    @functools.wraps(fn)
    def run(*args: Any, **kwargs: Any) -> Any:
        from .. import executables

        with executables.using(_executables):
            return fn(*args, **kwargs)

    return run


def _use_compilation_cache(no_cache: bool) -> None:
    """Turn on JAX's persistent compilation cache for this process (every compiled program,
    however quick to compile, is kept), so that a later command with programs of the same
    shapes loads them instead of compiling, and :mod:`dynslam_jax.executables` beside it
    (``executables/``: the classifier's programs, loaded without tracing or lowering them; off
    alone with ``DYNSLAM_NO_EXECUTABLES=1``). Off with ``--no-cache`` or ``DYNSLAM_NO_CACHE=1``.
    The library never turns them on by itself."""
    import os

    global _executables
    _executables = None
    if no_cache or os.environ.get("DYNSLAM_NO_CACHE", "").strip() not in ("", "0"):
        return
    if os.environ.get("DYNSLAM_NO_EXECUTABLES", "").strip() in ("", "0"):  # (=1: JAX's cache alone)
        _executables = cache_dir().parent / "executables"  # (dynslam_jax.executables: no tracing on a hit)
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
        help="Compile every program afresh: do not read or write the caches of compiled programs (also "
             "DYNSLAM_NO_CACHE=1). They are dynslam-jax/jax and dynslam-jax/executables in the user's cache "
             "directory (on Linux ~/.cache), or under $DYNSLAM_CACHE_DIR.",
    ),
) -> None:
    """Find the moving objects in laser scans (landscape theory of aggregation, JAX)."""
    _use_compilation_cache(no_cache)


def echo_error(message: str, bar=None) -> None:
    """Print ``error: message`` on standard error (results and summaries go to standard output).

    ``bar``: a rich Progress that may be live (:func:`above_bar`)."""
    above_bar(f"error: {message}", bar, err=True)


def above_bar(text: str, bar=None, *, err: bool) -> None:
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


def fail(message: str) -> None:
    echo_error(message)
    raise typer.Exit(1)


def check_output(path: Path, *, directory: bool = False) -> None:
    """The output rule of every command, applied before any work (fails with one line).

    A file's directory must exist. An output that is itself a directory (``map``, ``simulate``,
    ``demo``, ``classify`` of several logs) may be created, but not its missing parents: a typo
    in a path gives an error, not a tree of new directories. Either must be writable.
    """
    from ..errors import OutputError
    from ..io.atomic import check_writable

    check_writable(path, directory=directory)  # a file in the way, no permission
    parent = path.parent if str(path.parent) else Path(".")
    if directory and not path.exists() and not parent.is_dir():
        raise OutputError(f"{path}: the directory {parent} does not exist; expected an existing directory "
                          f"to create {path.name} in (missing parents are not created)")


def params_from(config: Optional[Path], flags: dict[str, Any], *, default=None):
    from ..config import Params

    base = Params.from_file(config) if config else (default or Params())
    given = {k: v for k, v in flags.items() if v is not None}
    return base.replace(**given) if given else base


# ------------------------------------------------------------------------------ progress


class Phases:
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

    def __enter__(self) -> "Phases":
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
        check_interrupted()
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
        above_bar(text, self.bar, err=False)


def pipeline_callbacks(bar: Phases, task: int):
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


LASER_HELP = ("the laser: a LaserScan topic of an MCAP file or bag, or a CARMEN log's laser record type "
               "(FLASER, RLASER, RAWLASER1..4, ROBOTLASER1..2); '' picks the only one")


def key_values(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            fail(f"--set {item!r}: expected KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


def set_params(base, items: list[str]):
    """``base`` with ``--set NAME=VALUE`` overrides (each VALUE read as its field's type by
    ``Params.from_dict``; unknown names get a suggestion)."""
    from ..config import Params

    return Params.from_dict({**base.to_dict(), **key_values(items)}, source="--set")


def ms(seconds) -> str:
    import numpy as np

    v = np.asarray(seconds) * 1e3
    if not v.size:
        return "n/a"
    return f"mean {v.mean():.1f} ms, p99 {np.percentile(v, 99):.1f} ms, worst {v.max():.1f} ms"


_interrupted = False  # set by a Ctrl-C during a command; see interruptible


def check_interrupted() -> None:
    """Raise KeyboardInterrupt if Ctrl-C came during the command. Long loops call this between
    steps: a KeyboardInterrupt raised while native (XLA) code calls back into Python can be
    swallowed there, and this flag is not."""
    if _interrupted:
        raise KeyboardInterrupt


def interruptible(fn):
    """Ctrl-C inside a command: one line on stderr and exit status 130. Outputs are written
    atomically, so an interrupted command leaves none half-written (and no temporary)."""
    import gc
    import signal

    def on_sigint(signum, frame):
        global _interrupted
        _interrupted = True
        # Inside a garbage-collector callback (JAX frees XLA buffers from one) an exception
        # cannot propagate: Python prints it as a traceback and goes on. There the flag alone
        # stops the command, at its next progress step (check_interrupted).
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


def errors_as_lines(fn):
    """The one handler of the errors a user can cause: a :class:`~dynslam_jax.DynslamError` from
    the library or a command prints as ``error: ...`` on standard error and exits 1 (no
    traceback; outputs are atomic, so none is left half-written)."""
    from ..errors import DynslamError

    @functools.wraps(fn)
    def run(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except DynslamError as err:
            echo_error(str(err))
            raise typer.Exit(1) from None

    return run


def warnings_as_lines(fn):
    """A :class:`~dynslam_jax.DynslamWarning` during a command prints as one
    ``warning: ...`` line on standard error, every time it is raised."""
    import warnings

    from ..errors import DynslamWarning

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


def main() -> None:
    """The console script. Ctrl-C exits 130 (typer turns it into that status inside a command;
    this catches it outside one); outputs are atomic, so nothing half-written is left."""
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)

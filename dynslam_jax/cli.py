"""The ``dynslam`` command line (typer). Known errors print one line and exit 1."""

from __future__ import annotations

import inspect
import sys
import time
from pathlib import Path
from typing import Any, Optional

import typer

app = typer.Typer(
    name="dynslam",
    help="Find the moving objects in laser scans (landscape theory of aggregation, JAX).",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
)


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(1)


def _params(config: Optional[Path], flags: dict[str, Any]):
    from .config import Params

    base = Params.from_file(config) if config else Params()
    given = {k: v for k, v in flags.items() if v is not None}
    return base.replace(**given) if given else base


# ------------------------------------------------------------------------------ classify


def _classify_impl(logs: list[Path], output: Path, config: Optional[Path], quiet: bool, **flags: Any) -> None:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .errors import DynslamError
    from .io import read_log, write_labels
    from .pipeline import classify_log

    try:
        params = _params(config, flags)
    except DynslamError as err:
        _fail(str(err))
    several = len(logs) > 1
    if several:
        if output.exists() and not output.is_dir():
            _fail(f"{output}: with several logs the output must be a directory")
        try:
            output.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            _fail(f"{output}: cannot create the output directory ({err.strerror})")
    elif output.is_dir():
        _fail(f"{output}: is a directory; for one log the output is an .npz file")
    failures = 0
    with Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        disable=quiet, transient=False, console=None,
    ) as bar:
        for path in logs:
            target = output / f"{path.stem}.labels.npz" if several else output
            task = bar.add_task(path.name, total=None)
            try:
                t0 = time.perf_counter()
                log = read_log(path, max_range_m=params.max_range_m, min_range_m=params.min_range_m)
                bar.update(task, total=log.n_scans)
                result = classify_log(log, params, progress=lambda done, total: bar.update(task, completed=done))
                write_labels(target, result.labels, log.stamps, params.to_json())
            except DynslamError as err:
                failures += 1
                bar.console.print(f"error: {err}", markup=False, highlight=False, soft_wrap=True)
                bar.remove_task(task)
                continue
            lab = result.labels
            share = (lab == 1).sum() / max((lab >= 0).sum(), 1)
            bar.remove_task(task)
            bar.console.print(
                f"{path.name}: {log.n_scans} scans, {share:.1%} of returns dynamic, "
                f"{time.perf_counter() - t0:.1f} s -> {target}", markup=False, highlight=False, soft_wrap=True)
    if failures:
        raise typer.Exit(1)


def _classify_signature() -> inspect.Signature:
    """classify's parameters: the fixed ones, then one --flag per field of Params."""
    from .config import Params

    params = [
        inspect.Parameter("logs", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=list[Path],
                          default=typer.Argument(..., help="Log files (.log, .txt, .clf).", show_default=False)),
        inspect.Parameter("output", inspect.Parameter.KEYWORD_ONLY, annotation=Path,
                          default=typer.Option(..., "--output", "-o", help="Labels .npz (one log) or directory (several).")),
        inspect.Parameter("config", inspect.Parameter.KEYWORD_ONLY, annotation=Optional[Path],
                          default=typer.Option(None, "--config", "-c", help="JSON or TOML file of parameters; flags override it.")),
        inspect.Parameter("quiet", inspect.Parameter.KEYWORD_ONLY, annotation=bool,
                          default=typer.Option(False, "--quiet", "-q", help="No progress bar.")),
    ]
    for name, default, _static, doc in Params.describe():
        kind = type(default)
        flag = f"--{name.replace('_', '-')}"
        if kind is bool:
            flag = f"{flag}/--no-{name.replace('_', '-')}"
        if name == "solver":
            from .solvers import SOLVERS

            doc = f"{doc}: {', '.join(SOLVERS)}"
        params.append(inspect.Parameter(
            name, inspect.Parameter.KEYWORD_ONLY, annotation=Optional[kind],
            default=typer.Option(None, flag, help=f"{doc} \\[default: {default}]",
                                 show_default=False, rich_help_panel="Parameters"),
        ))
    return inspect.Signature(params)


def classify(**kwargs: Any) -> None:
    """Label every beam of each log: 0 static, 1 dynamic, -1 no return.

    [bold]Examples[/bold]

      dynslam classify robotdata1.log -o robotdata1.labels.npz

      dynslam classify logs/*.log -o labels/ --window 10 --delta0-m 0.08

    The .npz holds [cyan]labels[/cyan] int8 (n_scans, n_beams), [cyan]stamps[/cyan] float64
    and [cyan]params[/cyan] (the JSON of every parameter used).
    """
    logs, output, config, quiet = (kwargs.pop(k) for k in ("logs", "output", "config", "quiet"))
    _classify_impl(logs, output, config, quiet, **kwargs)


classify.__signature__ = _classify_signature()  # type: ignore[attr-defined]
app.command("classify")(classify)


# ------------------------------------------------------------------------------ demo


@app.command()
def demo(
    output: Path = typer.Option(Path("dynslam-demo"), "--output", "-o", help="Directory for the picture and labels."),
    seed: int = typer.Option(0, help="Seed of the generated scene."),
) -> None:
    """Generate a small scene (a room, a walking person), classify it and draw it.

    Needs no data: prints how many beams were found dynamic against the truth.
    """
    from .config import Params
    from .errors import DynslamError
    from .io import write_labels
    from .pipeline import classify_log
    from .sim import demo_scene
    from .viz import plot_labels

    try:
        output.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        _fail(f"{output}: cannot create the output directory ({err.strerror})")
    scene = demo_scene(seed=seed)
    params = Params()
    t0 = time.perf_counter()
    try:
        result = classify_log(scene.log, params)
        write_labels(output / "demo.labels.npz", result.labels, scene.log.stamps, params.to_json())
        picture = plot_labels(scene.log, result.labels, output / "demo.png", truth=scene.truth, title="demo")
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
    typer.echo(f"picture: {picture}")
    typer.echo(f"labels: {output / 'demo.labels.npz'}")


@app.command("params")
def list_params() -> None:
    """List every parameter with its default and meaning."""
    from .config import Params

    for name, default, static, doc in Params.describe():
        typer.echo(f"{name} = {default!r}{'  (static)' if static else ''}\n    {doc}")


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()

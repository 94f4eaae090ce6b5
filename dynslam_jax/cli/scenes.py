"""``dynslam demo``, ``simulate``, ``score``, ``sweep`` and ``tune``: generated scenes, scores, tuning."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from .common import app, check_interrupted, check_output, fail, key_values, LOG_INPUTS, params_from, Phases, pipeline_callbacks, set_params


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
    from ..config import Params
    from ..io import write_labels
    from ..pipeline import classify_log
    from ..sim import demo_scene
    from ..viz import plot_labels

    from ..io.atomic import all_or_nothing

    check_output(output, directory=True)
    params = Params()
    with Phases(quiet=False) as bar:  # on standard error: the first command a user runs is not silent
        task = bar.add("demo")
        bar.phase(task, "generating")
        scene = demo_scene(seed=seed)
        t0 = time.perf_counter()
        progress, phase = pipeline_callbacks(bar, task)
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
    from ..errors import DynslamError
    from ..sim import SCENES, make_scene, scene_params, write_scene
    from ..sim.lidar3d import FAMILIES_3D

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
        fail("expected a SCENE and --output DIR (or --list)")
    overrides = key_values(set_)
    check_output(output, directory=True)
    if scene.endswith("3d") and scene[:-2] in FAMILIES_3D:
        _simulate_3d(scene, seed, output, overrides)
        return
    try:
        sc = make_scene(scene, seed, **overrides)
        stem = f"{scene}-seed{seed}"
        paths = write_scene(sc, output, stem, {"scene": scene, "seed": seed, "overrides": overrides, "truth": True})
    except DynslamError as err:
        fail(str(err))
    except OSError as err:
        fail(f"{output}: cannot write ({err.strerror})")
    returns = int((sc.truth >= 0).sum())
    typer.echo(f"{scene} seed {seed}: {sc.log.n_scans} scans x {sc.log.n_beams} beams, {returns} returns, "
               f"{int((sc.truth == 1).sum())} dynamic, {int((sc.map_truth == 1).sum())} not permanent")
    for kind, path in paths.items():
        typer.echo(f"{kind}: {path}")


def _simulate_3d(scene: str, seed: int, output: Path, overrides: dict[str, str]) -> None:
    """dynslam simulate for a ring-lidar family: SCENE-seedN.mcap and SCENE-seedN.truth.npz."""
    from ..errors import DynslamError
    from ..sim.io import write_ring_scene
    from ..sim.lidar3d import ring_scene

    known = {"n_scans": int, "rings": int}
    unknown = set(overrides) - set(known)
    if unknown:
        fail(f"--set {sorted(unknown)[0]}: {scene} takes {', '.join(known)}")
    try:
        opts = {k: known[k](v) for k, v in overrides.items()}
    except ValueError:
        fail(f"--set: expected whole numbers for {', '.join(overrides)}")
    try:
        sc = ring_scene(scene[:-2], seed, **opts)
        paths = write_ring_scene(sc, output, f"{scene}-seed{seed}",
                                 {"scene": scene, "seed": seed, "overrides": overrides, "truth": True})
    except DynslamError as err:
        fail(str(err))
    except OSError as err:
        fail(f"{output}: cannot write ({err.strerror})")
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

    from ..errors import DynslamError
    from ..io import read_labels
    from ..metrics import format_scores, score as score_labels

    t, p = read_labels(truth), read_labels(pred)
    if t.point_labels is not None and p.point_labels is not None:  # point clouds: every point
        counts = ([len(a) for a in t.point_labels], [len(a) for a in p.point_labels])
        if counts[0] != counts[1]:
            raise DynslamError(f"{pred}: point labels of {len(counts[1])} clouds do not match the truth "
                               f"{truth} ({len(counts[0])} clouds); expected the same points per cloud")
        s = score_labels(np.concatenate(t.point_labels)[None], np.concatenate(p.point_labels)[None])
        m = None
        if t.point_map_labels is not None and p.point_map_labels is not None:  # classified with --map-labels
            m = score_labels(np.concatenate(t.point_map_labels)[None], np.concatenate(p.point_map_labels)[None])
        if as_json:
            typer.echo(json.dumps({"points": s.to_dict(), **({"point_map_labels": m.to_dict()} if m else {})},
                                  sort_keys=True))
        else:
            typer.echo("point labels (every point of every cloud)\n" + format_scores(s))
            if m is not None:
                typer.echo("\npoint map labels (not a permanent part of the world)\n" + format_scores(m))
        return
    if t.labels.shape != p.labels.shape:
        raise DynslamError(
            f"{pred}: labels have shape {p.labels.shape}, the truth {truth} {t.labels.shape}; expected the same"
        )
    s = score_labels(t.labels, p.labels)
    m = score_labels(t.map_labels, p.map_labels) if t.map_labels is not None and p.map_labels is not None else None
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
    logs: Optional[list[Path]] = typer.Argument(None, help=f"Log files ({LOG_INPUTS}; laser scans).", show_default=False),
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

    from ..errors import InputError
    from ..io import read_labels, read_log
    from ..sweep import numeric_parameters, parse_grid, sweep_logs, write_sweep

    if list_:
        base = params_from(config, {})
        if set_:
            base = set_params(base, set_)
        inert = base.inert()
        for name, default, unit, doc in numeric_parameters():
            note = f"  [inert: {inert[name]}]" if name in inert else ""
            typer.echo(f"{name} = {default!r} ({unit}){note}  {doc}")
        return
    if not logs or output is None or not grid:
        fail("expected LOG..., --grid NAME=LO:HI:N and --output OUT.csv (or --list)")
    if output.suffix.lower() in (".json", ".png"):
        fail(f"{output}: the sweep writes a .csv with a .json and a .png beside it; expected a name "
              f"that is none of those two, e.g. {output.with_suffix('.csv')}")
    check_output(output)  # OUT.json and OUT.png go beside it
    base = params_from(config, {})
    if set_:
        base = set_params(base, set_)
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

    from ..config import Params
    from ..errors import DynslamError
    from ..io.atomic import check_writable
    from ..tune import MAP_TUNED, OBJECTIVES, TRAIN_SCENES, paper_start, scene_windows, tune as run_tune, tuned_names
    from ..tune import write_params

    if objective not in OBJECTIVES:
        fail(f"--objective {objective!r}: expected one of {', '.join(OBJECTIVES)}")
    if not (math.isfinite(map_static_weight) and map_static_weight > 0):
        fail(f"--map-static-weight {map_static_weight:g}: expected a positive number")
    if steps < 0 or batch < 1 or every < 1 or not (math.isfinite(lr) and lr > 0):
        fail(f"--steps {steps}, --batch {batch}, --every {every}, --lr {lr:g}: expected steps >= 0, batch >= 1, "
              f"every >= 1 and a finite lr > 0")
    if start not in ("defaults", "paper"):
        fail(f"--start {start!r}: expected 'defaults' or 'paper'")
    try:
        check_writable(output)
        base = params_from(config, {}) if config else (paper_start() if start == "paper" else Params())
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
                          map_static_weight=map_static_weight, callback=lambda k, loss, v: (check_interrupted(), typer.echo(f"step {k + 1:4d}  loss {loss:.4f}")
                                                       if (k + 1) % every_step == 0 else None))
        write_params(output, result.params)
    except ValueError as err:
        fail(f"expected comma-separated integers for --seeds: {err}")
    except DynslamError as err:
        fail(str(err))
    for n in name_list:
        typer.echo(f"{n}: {getattr(base, n):g} -> {getattr(result.params, n):.6g}")
    typer.echo(f"wrote {output}: the {base.association} pipeline with the tuned values (every other parameter as "
               f"the start); `dynslam classify --config {output}` uses it")


# ------------------------------------------------------------------------------ map

"""``dynslam map``, ``stream`` and ``eval-traj``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from .common import app, check_interrupted, check_output, fail, LASER_HELP, LOG_INPUTS, ms, params_from, Phases, pipeline_callbacks, set_params


@app.command("map")
def map_command(
    log_path: Path = typer.Argument(..., metavar="LOG", help=f"Log file ({LOG_INPUTS}).", show_default=False),
    output: Path = typer.Option(..., "--output", "-o", help="Directory for the outputs (created if missing)."),
    labels: Optional[Path] = typer.Option(None, "--labels", help="Labels .npz from `dynslam classify` (else the log is classified first)."),
    no_filter: bool = typer.Option(False, "--no-filter", help="Map with every beam, the moving ones too."),
    keep: str = typer.Option("permanent", "--keep", help="The beams mapped: 'permanent' (map labels 0: not moving, "
                             "and no other time of the log sees free space there) or 'static' (labels 0: not "
                             "moving within their window)."),
    odometry: str = typer.Option("numpy-icp", "--odometry", help="numpy-icp or kiss-icp."),
    config: Optional[Path] = typer.Option(None, "--config", "-c", help="JSON or TOML file of parameters (classification and mapping)."),
    scan_topic: str = typer.Option("", "--scan-topic", "--laser", show_default=False,
                                   help=LASER_HELP[0].upper() + LASER_HELP[1:] + " (else the config's scan_topic)."),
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

    from ..errors import InputError
    from ..io import read_labels, read_log
    from ..mapping.odometry import BACKENDS

    if odometry not in BACKENDS:
        fail(f"--odometry {odometry!r}: expected one of {', '.join(BACKENDS)}")
    if keep not in ("permanent", "static"):
        fail(f"--keep {keep!r}: expected 'permanent' or 'static'")
    check_output(output, directory=True)
    note = ""
    params = params_from(config, {"scan_topic": scan_topic or None})
    with Phases(quiet) as bar:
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
            from ..pipeline import classify_log

            progress, phase = pipeline_callbacks(bar, task)
            phase("classifying")
            progress(0, log.n_scans)
            res = classify_log(log, params.replace(map_labels=keep == "permanent"), progress=progress, phase=phase)
            lab = res.map_labels if keep == "permanent" else res.labels
        t_classify = time.perf_counter() - t0
        from ..mapping import build_map, map_quality
        from ..mapping.writers import write_map_outputs

        t1 = time.perf_counter()
        result = build_map(log, lab, filtered=not no_filter, backend=odometry, params=params,
                           progress=lambda done, total: bar.scans(task, done, total),
                           phase=lambda name: bar.phase(task, name, log.n_scans if name == "registering" else None))
        t_map = time.perf_counter() - t1
        bar.phase(task, "writing")
        paths = write_map_outputs(output, log, result)  # all files (and the directory) or none
        bar.remove(task)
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


@app.command("stream")
def stream_command(
    log_path: Path = typer.Argument(..., metavar="IN", help=f"Log to replay ({LOG_INPUTS}).", show_default=False),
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
    exact: bool = typer.Option(False, "--exact", help="Align each new pair of scans padded to the batch's chunk "
                               "of 32 pairs: classify's labels bit for bit, about 6-9 ms more a scan (default: "
                               "each pair alone, labels equal to classify's on 99.999 % of beams)."),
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
    those of [cyan]dynslam classify[/cyan] with the same parameters on all but about 1 beam in 100,000
    (each new pair of scans is aligned alone, which rounds differently; [cyan]--exact[/cyan]: bit
    for bit, slower). The MCAP holds /scan,
    [cyan]/scan/static[/cyan], [cyan]/scan/dynamic[/cyan] (sensor_msgs/LaserScan, the other beams
    +inf), /tf, /tf_static and with --map [cyan]/map[/cyan] (nav_msgs/OccupancyGrid); it is
    written as the labels come, under a temporary name, and appears when the log ends.

    Prints the time per scan (mean, p99, worst), the latency from a scan's arrival to its labels,
    and whether the work kept up with the laser.
    """
    import math

    import numpy as np

    from ..config import Params
    from ..errors import DynslamError
    from ..io import read_log
    from ..online import Stream
    from ..online.replay import replay

    if output.suffix.lower() != ".mcap":
        fail(f"{output}: the stream's output is an MCAP; expected a name ending in .mcap")
    if not (math.isfinite(rate) and rate >= 0):
        fail(f"--rate {rate}: expected 0 (as fast as possible) or a positive speed-up")
    if map_every < 1:
        fail(f"--map-every {map_every}: expected a positive number of scans")
    check_output(output)
    outputs: list = []
    ok = False
    try:
        params = set_params(Params.from_file(config) if config else Params(), set_)
        log = read_log(log_path, max_range_m=params.max_range_m, min_range_m=params.min_range_m,
                       scan_topic=params.scan_topic, odom_topic=params.odom_topic, odom_frame=params.odom_frame)
        stream = Stream(params, beam_angles_rad=log.beam_angles_rad, source=str(log_path), exact=exact)
        from ..pipeline import check_length
        from ..online.outputs import McapOutput

        check_length(log.n_scans, params.window, str(log_path))
        mapper = None
        if map_:
            from ..online.mapper import OnlineMapper

            mapper = OnlineMapper(log.beam_angles_rad, params)
        live = None
        if serve:
            from ..online.live import LiveView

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
        stats = replay(log, stream, outputs, rate=rate, mapper=mapper, map_every=map_every, stop=check_interrupted,
                       progress=_stream_ticker(log_path.name))
        ok = True
    except DynslamError as err:
        fail(str(err))
    finally:
        for out in outputs:
            out.close(ok)
    laser_hz = 1.0 / stats.period_s if stats.period_s > 0 else math.inf
    typer.echo(f"labelled {log.n_scans} scans in {stats.wall_s:.1f} s ({log.n_scans / stats.wall_s:.0f} scans/s), "
               f"{stats.dynamic / max(stats.returns, 1):.1%} of returns dynamic -> {output}")
    typer.echo(f"classification per scan: {ms(stats.push_s)}")
    typer.echo(f"all work per scan (labels, {'map, ' if map_ else ''}outputs): {ms(stats.step_s)}")
    wait_s = stream.latency_scans * stats.period_s
    typer.echo(f"latency scan -> labels: {ms(stats.latency_s)} (the window waits {stream.latency_scans} scans"
               + (f", {wait_s * 1e3:.0f} ms at this rate)" if rate > 0 else ")"))
    behind = float(np.max(stats.behind_s(), initial=0.0))
    judged = "" if rate > 0 else " at the recorded rate"
    typer.echo(f"kept up with the laser ({laser_hz:.1f} scans/s{judged}): {'yes' if stats.kept_up() else 'no'} "
               f"(at most {behind * 1e3:.0f} ms behind; a scan every {stats.period_s * 1e3:.0f} ms)")


def _stream_ticker(name: str, every_s: float = Phases.EVERY_S):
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
    from ..errors import DynslamError
    from ..io.tum import read_tum
    from ..mapping.metrics import trajectory_errors

    ts, tp = read_tum(truth)
    es, ep = read_tum(estimate)
    try:
        res = trajectory_errors(ts, tp, es, ep, max_diff_s=max_diff_s)
    except ValueError as err:
        raise DynslamError(f"{truth} vs {estimate}: {err}") from None
    typer.echo(f"{res.n_pairs} associated poses (of {len(ts)} and {len(es)})")
    names = ("rmse", "mean", "median", "std", "min", "max", "sse")
    typer.echo(f"{'':10s}" + "".join(f"{n:>10s}" for n in names))
    for label, stats in (("ATE m", res.ate_m), ("RPE m", res.rpe_m), ("RPE deg", res.rpe_deg)):
        typer.echo(f"{label:10s}" + "".join(f"{stats[n]:10.4f}" for n in names))

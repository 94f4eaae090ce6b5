"""Many logs: one task per log, in this process, on a local process pool or on Ray.

A bad log never stops the others: each task returns a :class:`LogResult` (``status``
'done', 'skipped' or 'failed', with the error naming the file). Outputs already written with
the same parameters are skipped (:func:`is_finished`), so a re-run redoes only what failed or
is missing. JAX is not fork-safe, so the local pool starts its workers with 'spawn'.
"""

from __future__ import annotations

import glob
import json
import os
import time
from pathlib import Path
from typing import Callable, Iterable, NamedTuple, Sequence

import numpy as np

from .config import Params
from .errors import ConfigError, DynslamError, InputError

__all__ = [
    "LogResult", "expand_logs", "classify_file", "cloud_point_labels", "is_finished", "run_task", "run_many", "default_jobs", "skipped",
    "summarise", "EXECUTION_FIELDS", "RAY_MISSING",
]

#: Parameters that change how the work is batched, never the labels; a finished output
#: written with other values of these is still finished.
EXECUTION_FIELDS = ("chunk_windows", "chunk_memory_mb", "devices")

RAY_MISSING = "--ray needs Ray, an optional extra: pip install 'dynslam-jax[ray]'"


class LogResult(NamedTuple):
    """The outcome of one log's task."""

    path: str
    target: str
    status: str  # 'done', 'skipped' or 'failed'
    scans: int = 0
    dynamic: int = 0  # beams labelled dynamic
    returns: int = 0  # beams with a return (labelled 0 or 1)
    seconds: float = 0.0
    error: str = ""  # the one-line message of a failed log
    transient: int = -1  # beams with map label 1 (-1: no map labels)


def _is_glob(arg: str) -> bool:
    return any(c in arg for c in "*?[")


def expand_logs(args: Sequence[str | Path]) -> tuple[list[Path], bool]:
    """The logs that ``args`` name: files as given, the log files (by extension, sorted) inside
    each directory, and the matches (sorted) of each glob pattern; duplicates dropped. A ROS 2
    bag directory (``metadata.yaml`` inside) is one log, given or found.

    Returns the paths and whether any argument was a directory or a pattern (then the
    output is a directory even for one match). A file that does not exist is kept, so that
    reading it reports it by name.

    Raises:
      InputError: a directory with no log file, or a pattern that matches none.
    """
    from .io import READERS, is_bag_directory

    def is_log(q: Path) -> bool:
        return (q.is_file() and q.suffix.lower() in READERS) or is_bag_directory(q)

    out: list[Path] = []
    many = False
    for arg in args:
        p = Path(arg)
        if is_bag_directory(p):  # a ROS 2 bag is a directory, and one log
            out.append(p)
        elif p.is_dir():
            many = True
            found = sorted(q for q in p.iterdir() if is_log(q))
            if not found:
                raise InputError(f"{p}: no log file in the directory (expected {', '.join(READERS)})")
            out += found
        elif not p.exists() and _is_glob(str(arg)):
            many = True
            found = sorted(Path(q) for q in glob.glob(str(arg), recursive=True) if is_log(Path(q)))
            if not found:
                raise InputError(f"{arg}: the pattern matches no log file (expected {', '.join(READERS)})")
            out += found
        else:
            out.append(p)
    seen: set[Path] = set()
    unique = [p for p in out if not (p.resolve() in seen or seen.add(p.resolve()))]
    return unique, many


def read_cloud_log(path: Path, params: Params):
    """The point clouds of a ROS recording (``.mcap``, ``.bag``, ``.db3``) as a
    :class:`~dynslam_jax.io.ros_read.CloudRead`: read by ``io``, downsampled and given poses
    (the recording's odometry, else KISS-ICP) by :func:`dynslam_jax.clouds.cloud_log`."""
    from .clouds import cloud_log
    from .io import open_recording
    from .io.ros_read import CloudRead, read_clouds

    with open_recording(path) as src:
        msgs = read_clouds(src, cloud_topic=params.cloud_topic, odom_topic=params.odom_topic,
                           odom_frame=params.odom_frame, max_range_m=params.max_range_m, min_range_m=params.min_range_m)
    # the projective association measures the players against range images, not candidates
    projective = params.association == "projective"
    log = cloud_log(msgs, n_players=params.cloud_players, match_factor=0 if projective else params.cloud_match_factor,
                    images=projective, sampling=params.cloud_sampling,
                    max_range_m=params.max_range_m, min_range_m=params.min_range_m, icp_voxel_m=params.icp_voxel_m)
    return CloudRead(log=log, topic=msgs.topic, ordinals=msgs.ordinals, frame_id=msgs.frame_id, clouds=msgs.clouds,
                     kept=msgs.kept)


def cloud_point_labels(read, labels: np.ndarray, *, margin_m: float = 0.0, level_planes: bool = True,
                       level_players: bool = True) -> list[np.ndarray]:
    """Per scan (m_all,) int8 labels of every point of each input cloud, in the message's
    order, from the players' ``labels`` (n_scans, n_players): each point read gets its
    nearest player's label, or dynamic where a dynamic player is within ``margin_m`` of that
    (``point_label_margin_m``), except on level planes (``level_planes``, where the log has
    range images: floors and ceilings keep the nearest level player's label, with
    ``level_players`` False the nearest player's; :func:`dynslam_jax.clouds.point_labels`), the
    others -1."""
    from .clouds import RingLayout, level_points, point_labels

    players, ok = read.log.players()
    images = read.log.images if level_planes and margin_m > 0.0 else None
    layout = None if images is None else RingLayout(np.asarray(images.elevations_rad), images.cells.shape[2])
    out = []
    for k, (cloud, keep) in enumerate(zip(read.clouds, read.kept)):
        lab = np.full(len(keep), -1, np.int8)
        q = players[k][ok[k]]
        level = None if images is None else level_points(cloud, images.cells[k], layout)
        player_level = None if images is None or not level_players else level_points(q, images.cells[k], layout)
        lab[keep] = point_labels(cloud, q, labels[k][ok[k]], margin_m=margin_m, level=level, player_level=player_level)
        out.append(lab)
    return out


def classify_file(path: Path, target: Path, params: Params, progress: Callable[[int, int], None],
                  phase: Callable[[str], None] | None = None, cloud_params: Params | None = None):
    """Read one log (text, or a ROS recording's scans or clouds), classify it, write ``target``.

    ``target`` ending in .mcap gets a labelled MCAP (a copy of an MCAP input with the labels
    and map labels as new topics; any other input converted with them); anything else the
    labels .npz (``labels`` and, with ``map_labels`` on, ``map_labels``).
    ``progress(done, total)`` counts scans; ``phase(name)`` is told 'reading', 'classifying',
    'map labels' and 'writing' as they start. ``cloud_params``: the parameters for a
    point-cloud input (None: ``params``; the CLI's ``--preset auto`` gives ``Params.clouds()``
    with the user's flags); which were used is the result's ``params``. Returns the log and
    its :class:`~dynslam_jax.pipeline.Classification`.
    """
    from .io import RECORDINGS, log_suffix, open_recording, read_log, write_labels
    from .io.mcap import write_labelled_copy, write_mcap_log
    from .io.ros_read import read_scans, recording_kind
    from .pipeline import classify_cloud_log, classify_log

    phase = phase or (lambda name: None)
    phase("reading")
    suffix, to_mcap = log_suffix(path), target.suffix.lower() == ".mcap"
    ranges = dict(max_range_m=params.max_range_m, min_range_m=params.min_range_m)
    topics = dict(odom_topic=params.odom_topic, odom_frame=params.odom_frame)
    read, kind = None, "scan"
    if suffix in RECORDINGS:
        with open_recording(path) as src:
            kind = recording_kind(src, scan_topic=params.scan_topic, cloud_topic=params.cloud_topic)
            if kind == "scan":
                read = read_scans(src, scan_topic=params.scan_topic, **ranges, **topics)
        if kind == "cloud":
            params = cloud_params or params
            if to_mcap and suffix != ".mcap":
                raise InputError(f"{target}: labelled point clouds are written as a copy of an .mcap input only; "
                                 f"write the labels of {path.name} to an .npz")
            read = read_cloud_log(path, params)
        log = read.log
    else:
        log = read_log(path, scan_topic=params.scan_topic, **ranges, **topics)
    phase("classifying")
    progress(0, log.n_scans)
    if kind == "cloud":
        result = classify_cloud_log(log, params, progress=progress)
    else:
        result = classify_log(log, params, progress=progress, phase=phase)
    phase("writing")
    points = cloud_point_labels(read, result.labels, margin_m=result.params.point_label_margin_m) \
        if kind == "cloud" else None
    point_maps = cloud_point_labels(read, result.map_labels, margin_m=result.params.point_label_margin_m) \
        if kind == "cloud" and result.map_labels is not None else None
    if to_mcap:
        if read is not None and suffix == ".mcap":
            write_labelled_copy(path, target, read, result.labels, map_labels=result.map_labels,
                                params_json=params.to_json(), point_labels=points, point_map_labels=point_maps)
        else:
            write_mcap_log(log, target, labels=result.labels, map_labels=result.map_labels,
                           range_min_m=params.min_range_m, range_max_m=params.max_range_m, params_json=params.to_json())
    else:
        write_labels(target, result.labels, log.stamps, params.to_json(), map_labels=result.map_labels,
                     poses=result.poses, point_labels=points, point_map_labels=point_maps)
    return log, result


def _label_params(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in EXECUTION_FIELDS}


def is_finished(target: Path, params: Params, cloud_params: Params | None = None) -> bool:
    """Whether ``target`` is a labels file written with ``params`` (or ``cloud_params``: a
    cloud log's; outputs are atomic, so one that exists is whole); the batching fields
    (:data:`EXECUTION_FIELDS`) do not count."""
    from .io import read_labels

    if not target.is_file():
        return False
    try:
        written = read_labels(target).params
    except DynslamError:
        return False
    return any(_label_params(written) == _label_params(json.loads(p.to_json()))
               for p in (params, cloud_params) if p is not None)


def run_task(path: str, target: str, params: Params, cloud_params: Params | None = None) -> LogResult:
    """Classify one log into ``target``; a failure is returned, not raised (it is one log's)."""
    t0 = time.perf_counter()
    try:
        _log, res = classify_file(Path(path), Path(target), params, lambda done, total: None,
                                  cloud_params=cloud_params)
    except DynslamError as err:
        return LogResult(path, target, "failed", seconds=time.perf_counter() - t0, error=str(err))
    except Exception as err:  # noqa: BLE001 -- an unexpected failure is still this log's alone
        return LogResult(path, target, "failed", seconds=time.perf_counter() - t0,
                         error=f"{path}: {type(err).__name__}: {err}")
    lab = res.labels
    transient = -1 if res.map_labels is None else int((res.map_labels == 1).sum())
    return LogResult(path, target, "done", scans=int(lab.shape[0]), dynamic=int((lab == 1).sum()),
                     returns=int((lab >= 0).sum()), seconds=time.perf_counter() - t0, transient=transient)


def default_jobs(n_logs: int) -> int:
    """Worker processes when ``--jobs`` is not given: half the CPU cores (each JAX process
    already runs its compiled programs on several threads), at least one, at most one per log."""
    return max(1, min(n_logs, (os.cpu_count() or 1) // 2))


def run_many(
    tasks: Sequence[tuple[Path, Path]],
    params: Params,
    *,
    jobs: int = 1,
    ray: bool = False,
    ray_address: str | None = None,
    on_result: Callable[[LogResult], None] = lambda r: None,
    cloud_params: Params | None = None,
) -> list[LogResult]:
    """Run :func:`run_task` for every (log, target) of ``tasks``; ``on_result`` is called as
    each finishes (in finishing order). Returns the results in the order of ``tasks``.

    With ``ray`` (or a ``ray_address``) each log is one Ray task (``ray.init`` is called unless
    Ray is already initialised); else ``jobs`` > 1 spawns a local process pool, and
    ``jobs == 1`` runs here, one log after the other. ``cloud_params``: as for
    :func:`classify_file`.

    Raises:
      ConfigError: Ray asked for but not installed, or ``jobs`` < 1.
    """
    if jobs < 1:
        raise ConfigError(f"--jobs {jobs}: expected at least 1")
    if ray or ray_address:
        results = _run_ray(tasks, params, ray_address, on_result, cloud_params)
    elif jobs > 1 and len(tasks) > 1:
        results = _run_pool(tasks, params, jobs, on_result, cloud_params)
    else:
        results = []
        for path, target in tasks:
            results.append(run_task(str(path), str(target), params, cloud_params))
            on_result(results[-1])
    order = {str(t): k for k, (_p, t) in enumerate(tasks)}
    return sorted(results, key=lambda r: order[r.target])


def _run_pool(tasks, params, jobs, on_result, cloud_params=None) -> list[LogResult]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    results = []
    with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(run_task, str(p), str(t), params, cloud_params): (p, t) for p, t in tasks}
        for fut in as_completed(futures):
            p, t = futures[fut]
            try:
                r = fut.result()
            except Exception as err:  # noqa: BLE001 -- a worker died (killed, out of memory)
                r = LogResult(str(p), str(t), "failed", error=f"{p}: the worker process failed ({type(err).__name__}: {err})")
            results.append(r)
            on_result(r)
    return results


def _run_ray(tasks, params, address, on_result, cloud_params=None) -> list[LogResult]:
    try:
        import ray
    except ImportError:
        raise ConfigError(RAY_MISSING) from None
    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1)(run_task)
        pending = {remote.remote(str(p), str(t), params, cloud_params): (p, t) for p, t in tasks}
        results = []
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                p, t = pending.pop(ref)
                try:
                    r = ray.get(ref)
                except Exception as err:  # noqa: BLE001 -- the task's worker died
                    r = LogResult(str(p), str(t), "failed", error=f"{p}: the Ray task failed ({type(err).__name__}: {err})")
                results.append(r)
                on_result(r)
        return results
    finally:
        if started:
            ray.shutdown()


def skipped(path: Path, target: Path) -> LogResult:
    return LogResult(str(path), str(target), "skipped")


def summarise(results: Iterable[LogResult]) -> dict:
    """Totals over ``results``: logs, scans, dynamic share of returns, seconds, failures."""
    results = list(results)
    done = [r for r in results if r.status == "done"]
    returns = sum(r.returns for r in done)
    return {
        "logs": len(results),
        "done": len(done),
        "skipped": sum(r.status == "skipped" for r in results),
        "failed": sum(r.status == "failed" for r in results),
        "scans": sum(r.scans for r in done),
        "dynamic_share": sum(r.dynamic for r in done) / returns if returns else float("nan"),
        "seconds": sum(r.seconds for r in results),
    }

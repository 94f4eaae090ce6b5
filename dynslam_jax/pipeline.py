"""Log -> windows -> batched features and solve -> per-beam labels. No printing, no files."""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Callable, NamedTuple

import jax
import numpy as np

from jax.sharding import Mesh, NamedSharding, PartitionSpec

from . import executables
from .config import NumericParams, Params
from .core.features import point_features
from .core.projective import match_features
from .cloud_map import classify_cloud_map_windows, cloud_map_pass
from .core.range_image import align_to_image, cloud_matches
from .core.permanence import map_matches
from .core.windows import (CloudWindowBatch, MapBatch, PointWindowBatch, WindowBatch, gather_cloud_windows,
                           gather_map_windows, gather_point_windows, gather_windows, turn_per_scan, window_indices)
from .errors import ConfigError, InputError
from .log import CloudLog, LaserLog
from .poses import prepare_log
from .classifier import (ASSOC_OPTIONS, SOLVE_OPTIONS, label_map, label_window, map_options, player_evidence,
                         static_options, window_features_for)
from .solvers.methods import METHODS

__all__ = [
    "Classification", "classify", "classify_log", "classify_cloud_log",
    "classify_windows", "classify_windows_sweep", "classify_point_windows", "classify_log_sweep",
    "classify_cloud_windows", "refine_cloud_poses", "cloud_map_pass", "classify_cloud_map_windows", "SweepClassification", "chunk_for", "grid_chunk_for", "window_bytes", "window_mesh",
    "WindowEvidence", "window_evidence", "classify_map_windows", "map_pass", "map_reach",
    "check_length", "check_log",
]


class Classification(NamedTuple):
    """What :func:`classify_log` returns: labels per beam and per-window solver figures."""

    labels: np.ndarray  # (n_scans, n_beams) int8: 0 static, 1 dynamic (moving within its window), -1 no return
    energy: np.ndarray  # (n_scans,) float32 energy reached in the scan's window
    iterations: np.ndarray  # (n_scans,) int32 solver iterations
    status: np.ndarray  # (n_scans,) int32 solver status (0 converged)
    n_players: np.ndarray  # (n_scans,) int32 players in the scan's window
    params: Params
    # (n_scans, n_beams) int8: 1 not a permanent part of the world (moving now, or where other times
    # of the log see free space), 0 permanent, -1 no return; None with map_labels off
    map_labels: np.ndarray | None = None
    # (n_scans, 3) float64 laser poses (x_m, y_m, theta_rad) of the frame the labels were found in:
    # the map poses (agreeing across revisits) with map labels, else the refined window poses
    poses: np.ndarray | None = None


_MAP = ("solver", "max_iter", "smooth_span", "search_beams")


@partial(jax.jit, static_argnames=_MAP)
def classify_map_windows(batch: MapBatch, angles, reach_m, num: NumericParams, keys, *, solver, max_iter,
                         smooth_span, search_beams):
    """Map labels of a batch of scans (:class:`~dynslam_jax.core.windows.MapBatch`), compiled
    once per shape. Returns labels (C, B) int8, energy (C,), iterations (C,), status (C,)."""
    def one(row, key):
        ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, present, motion, turn_ref, turn_nbr = row
        m = map_matches(ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel_pose, present, angles, reach_m, num,
                        turn_ref, turn_nbr, search_beams=search_beams)
        return label_map(m, valid_ref, motion, num, key, solver=solver, max_iter=max_iter, smooth_span=smooth_span)

    return jax.vmap(one)(tuple(batch), keys)


def map_reach(log: LaserLog, params: Params) -> float:
    """The farthest range a long-horizon companion judges an endpoint at: ``map_reach_m``, or
    less where the log's sensor reaches less (its longest valid range), so that a place beyond
    the sensor's range is never taken for free space."""
    longest = float(log.ranges_m[log.valid].max()) if log.valid.any() else 0.0
    return min(params.map_reach_m, 0.95 * longest)


class MapFrame(NamedTuple):
    """What the map pass compares a log's scans in (:func:`map_frame`): no numeric parameter
    changes it, so a sweep computes it once per log."""

    log: LaserLog  # the log on the map poses (laser poses that agree across revisits)
    companions: np.ndarray  # (n_scans, map_companions) int64 keyframe scans of each scan, -1 padding


def map_frame(log: LaserLog, params: Params) -> MapFrame:
    """The map poses and long-horizon companions of ``log`` (its poses the classifier's, e.g.
    ``prepare_log``'s; :mod:`dynslam_jax.horizon`)."""
    from .horizon import long_companions, map_poses, with_poses

    mlog = with_poses(log, map_poses(log, params).poses)
    return MapFrame(mlog, long_companions(mlog, mlog.laser_poses, params))


def map_pass(log: LaserLog, labels: np.ndarray, params: Params, *, mesh=None, chunk: int | None = None,
             seed: int = 0, progress: Callable[[int, int], None] | None = None, frame: MapFrame | None = None):
    """(n_scans, n_beams) int8 map labels of ``log`` (its poses the classifier's, e.g.
    ``prepare_log``'s) given its window ``labels``: in ``frame`` (default :func:`map_frame` of
    ``log``), :func:`classify_map_windows` in chunks."""
    mlog, comp = frame or map_frame(log, params)
    turn = turn_per_scan(log.laser_poses)
    ref = np.arange(log.n_scans)
    chunk = chunk or _chunk_size(len(ref), chunk_for(log.n_beams, params, devices=_mesh_size(mesh)), _mesh_size(mesh))
    angles = np.asarray(log.beam_angles_rad, np.float32)
    reach = np.float32(map_reach(log, params))
    num, opts = params.numeric(), map_options(params)

    def run(start, stop, keys):
        batch = gather_map_windows(mlog, ref[start:stop], comp[start:stop], labels, pad_to=chunk, turn=turn)
        return executables.call(classify_map_windows, _place(batch, mesh), angles, reach, num, _place(keys, mesh),
                                **opts)[:1]

    (out,) = _run_chunks(len(ref), chunk, seed + 1, run, progress)
    return out


def _classify_chunk(batch: WindowBatch, angles, num: NumericParams, keys, static: dict):
    """Traceable body of :func:`classify_windows`: features and labels of each window, vmapped."""
    static = dict(static)
    assoc = {k: static.pop(k) for k in ASSOC_OPTIONS}

    feats = jax.vmap(lambda row: window_features_for(row, angles, num, **assoc))(tuple(batch))
    # (Meant to keep the features a materialised input of the solver. XLA's CPU compiler now
    # drops the barrier before fusion, so it no longer does that -- see core/_materialise.py for
    # what does -- but the compiled program differs without it, so it stays: the labels are
    # those of this program.)
    feats = jax.lax.optimization_barrier(feats)
    return jax.vmap(lambda f, valid, key: label_window(f, valid, num, key, **static))(feats, batch[1], keys)


@partial(jax.jit, static_argnames=SOLVE_OPTIONS + ASSOC_OPTIONS)
def classify_windows(batch: WindowBatch, angles, num: NumericParams, keys, **static):
    """Labels of the reference beams of a batch of 2D windows (compiled once per shape).

    Args:
      batch: a :class:`WindowBatch` of C windows.
      angles: (B,) beam angles, radians.
      num: numeric parameters, float32 scalars (traced: changing them does not recompile).
      keys: (C, 2) PRNG keys, one per window.
      static: :func:`static_options`.

    Returns:
      labels (C, B) int8, energy (C,), iterations (C,), status (C,), n_players (C,).
    """
    return _classify_chunk(batch, angles, num, keys, static)


@partial(jax.jit, static_argnames=SOLVE_OPTIONS + ASSOC_OPTIONS)
def classify_windows_sweep(batch: WindowBatch, angles, num: NumericParams, keys, **static):
    """:func:`classify_windows` for G parameter sets at once: one compiled program, vmapped
    over the numeric parameters (each field of ``num`` a (G,) float32 array).

    Returns:
      labels (G, C, B) int8, energy (G, C), iterations (G, C), status (G, C), n_players (G, C).
    """
    return jax.vmap(lambda n: _classify_chunk(batch, angles, n, keys, static))(num)


@partial(jax.jit, static_argnames=SOLVE_OPTIONS + ASSOC_OPTIONS)
def classify_point_windows(batch: PointWindowBatch, num: NumericParams, keys, **static):
    """Labels of the reference players of a batch of 3D windows (:class:`PointWindowBatch`);
    the association options do not apply (nearest point).

    Returns labels (C, N) int8, energy (C,), iterations (C,), status (C,), n_players (C,).
    """
    for k in ASSOC_OPTIONS:
        static.pop(k)

    def one(row, key):
        q, q_valid, p, p_valid, travelled = row
        return label_window(point_features(q, q_valid, p, p_valid, travelled, num), q_valid, num, key,
                            ordered=False, **static)

    return jax.vmap(one)(tuple(batch), keys)


@partial(jax.jit, static_argnames=SOLVE_OPTIONS + ASSOC_OPTIONS + ("columns",))
def classify_cloud_windows(batch: CloudWindowBatch, slab, elevations, num: NumericParams, keys, *, columns: int,
                           **static):
    """Labels of the reference players of a batch of 3D windows with the projective association
    (:func:`~dynslam_jax.core.range_image.cloud_matches` against the companions' range images
    in ``slab`` (L * H * W, 8), ring ``elevations`` (H,), ``columns`` W), then the same
    features (:func:`~dynslam_jax.core.projective.match_features`), energy and solver as 2D.

    Returns labels (C, N) int8, energy (C,), iterations (C,), status (C,), n_players (C,).
    """
    search = static.pop("search_beams")
    for k in ASSOC_OPTIONS:
        static.pop(k, None)

    def one(row, key):
        q, q_valid, scans, rel, travelled = row
        m = cloud_matches(q, q_valid, slab, scans, rel, elevations, columns=columns, search_cols=search,
                          occlusion_margin_m=num.occlusion_margin_m)
        return label_window(match_features(m, q_valid, travelled, num), q_valid, num, key, ordered=False, **static)

    return jax.vmap(one)(tuple(batch), keys)


@partial(jax.jit, static_argnames=("columns", "search_cols", "iterations"))
def _align_pairs(q, q_valid, scans, T0, slab, elevations, kernel_m, gate_m, *, columns, search_cols, iterations):
    return jax.vmap(lambda a, b, c, d: align_to_image(a, b, slab, c, d, elevations, columns=columns,
                                                      search_cols=search_cols, iterations=iterations,
                                                      kernel_m=kernel_m, gate_m=gate_m))(q, q_valid, scans, T0)


def refine_cloud_poses(log: CloudLog, params: Params, *, chunk: int = 64) -> np.ndarray:
    """(n_scans, 4, 4) the log's poses with each increment between consecutive scans replaced
    by the one that lays scan k's players on scan k-1's planes (robust point-to-plane ICP
    against its range image, :func:`~dynslam_jax.core.range_image.align_to_image`, from the
    odometry's increment; ``pose_iterations`` steps, kernel ``pose_kernel_m``, matches within
    ``gate_radius_m``). The 3D counterpart of ``pose_refinement='scan_to_scan'``: odometry
    that drifts by a few percent moves far walls by more than the motion a window measures.
    The first pose stays; the increments are chained in float64."""
    if log.images is None or log.n_scans < 2:
        return log.poses
    cells = log.images.cells
    elev = np.asarray(log.images.elevations_rad, np.float32)
    players, valid = log.players()
    inc = np.linalg.inv(log.poses[:-1]) @ log.poses[1:]  # (S-1): frame k -> frame k-1
    out = np.empty_like(inc)
    for start in range(0, len(inc), chunk):
        stop = min(start + chunk, len(inc))
        n = stop - start
        k = np.arange(start, stop)
        pad = lambda a: np.concatenate([a, np.zeros((chunk - n,) + a.shape[1:], a.dtype)])  # noqa: E731
        slab = np.zeros((chunk,) + cells.shape[1:], np.float32)
        slab[:n] = cells[start:stop]  # image of scan k - 1 for pair k = start + 1 ...
        T = _align_pairs(pad(players[k + 1]), pad(valid[k + 1]), pad(np.arange(n, dtype=np.int32)),
                         pad(inc[start:stop].astype(np.float32)), slab.reshape(-1, cells.shape[-1]), elev,
                         np.float32(params.pose_kernel_m), np.float32(params.gate_radius_m), columns=cells.shape[2],
                         search_cols=params.search_beams, iterations=params.pose_iterations)
        out[start:stop] = np.asarray(T, np.float64)[:n]
    # re-orthonormalise the float32 rotations before chaining
    u, _, vt = np.linalg.svd(out[:, :3, :3])
    out[:, :3, :3] = u @ vt
    poses = np.empty_like(log.poses)
    poses[0] = log.poses[0]
    for i in range(len(out)):
        poses[i + 1] = poses[i] @ out[i]
    return poses


#: (n, n) float32 arrays alive at once per window (propensity, its accumulator, couplings and
#: their transpose, masks, the solver's copy), an upper bound read off the compiled programs.
_NN_ARRAYS_PER_WINDOW = 8


def window_bytes(n_players: int) -> int:
    """Bytes of the (n, n) arrays of one window evaluated for one parameter set."""
    return _NN_ARRAYS_PER_WINDOW * 4 * n_players * n_players


def chunk_for(n_players: int, params: Params, *, grid_points: int = 1, devices: int = 1) -> int:
    """Windows per compiled batch: ``chunk_windows``, fewer when the (n, n) arrays of one
    device's share of the batch, each window evaluated for ``grid_points`` parameter sets,
    would pass ``chunk_memory_mb``; a multiple of ``devices``, at least ``devices``."""
    fit = (params.chunk_memory_mb * 2**20) // (window_bytes(n_players) * grid_points)
    per_device = max(1, min(-(-params.chunk_windows // devices), fit))
    return int(per_device * devices)


def grid_chunk_for(n_players: int, n_grid: int, windows: int, params: Params, *, devices: int = 1) -> int:
    """Parameter sets per compiled sweep batch of ``windows`` windows (split over ``devices``):
    as many as keep one device's (grid points x windows) arrays within ``chunk_memory_mb``,
    at least one, spread evenly so that the last grid chunk is barely padded."""
    per_device = max(1, windows // devices)
    fit = max(1, (params.chunk_memory_mb * 2**20) // (window_bytes(n_players) * per_device))
    n_chunks = -(-n_grid // min(fit, n_grid))
    return -(-n_grid // n_chunks)


def _chunk_size(n_windows: int, chunk_windows: int, devices: int = 1) -> int:
    """Windows per compiled batch: the configured chunk, or the next power of two below it
    for short logs (a handful of shapes, never one per log length), rounded up to a multiple
    of ``devices`` so that every device gets the same share."""
    size = 1
    while size < min(n_windows, chunk_windows):
        size *= 2
    size = min(size, chunk_windows)
    return -(-size // devices) * devices


def window_mesh(devices: int = 0) -> Mesh | None:
    """A 1-D mesh named 'windows' over the first ``devices`` local JAX devices (0: all), or
    None for a single device (nothing to shard).

    Raises:
      ConfigError: if more devices are asked for than there are.
    """
    local = jax.local_devices()
    if devices > len(local):
        raise ConfigError(f"parameter devices={devices}: only {len(local)} local JAX device(s)")
    chosen = local[:devices] if devices else local
    return Mesh(np.array(chosen), ("windows",)) if len(chosen) > 1 else None


def _mesh_size(mesh: Mesh | None) -> int:
    return 1 if mesh is None else mesh.size


def _place(tree, mesh: Mesh | None):
    """Put arrays whose leading axis is the window axis on ``mesh``, split along it (each
    device classifies its share of the windows); unchanged without a mesh."""
    if mesh is None:
        return tree
    return jax.device_put(tree, NamedSharding(mesh, PartitionSpec("windows")))


def check_length(n_scans: int, window: int, source: str) -> None:
    """Raise :class:`InputError` naming ``source`` if a log of ``n_scans`` is too short for
    ``window``.

    A log shorter than the window is an error, not a silently shortened window: the labels
    would come from a different method than the parameters (and the output's ``params``)
    say. The message gives the largest window the log allows.
    """
    if n_scans >= window + 1:
        return
    if n_scans < 2:
        raise InputError(
            f"{source}: the log has {n_scans} scan(s); classifying needs at least 2 (each scan is "
            f"compared with others)"
        )
    raise InputError(
        f"{source}: the log has {n_scans} scans; a window of {window} scans needs at least {window + 1} scans "
        f"(use window {n_scans - 1} or less)"
    )


def _check_solver(params: Params, n_players: int) -> None:
    solver = METHODS[params.solver]
    if solver.max_n is not None and n_players > solver.max_n:
        raise ConfigError(f"solver {params.solver!r} takes at most {solver.max_n} players; the log has {n_players}")


def _plan(n_scans: int, n_players: int, params: Params, source: str):
    """Windows, device mesh and windows per chunk of a log: (ref, nbr, mesh, devices, chunk).

    Raises InputError naming ``source`` if the log is shorter than the window."""
    check_length(n_scans, params.window, source)
    ref, nbr = window_indices(n_scans, params.window, params.window_placement)
    mesh = window_mesh(params.devices)
    devices = _mesh_size(mesh)
    chunk = _chunk_size(len(ref), chunk_for(n_players, params, devices=devices), devices)
    return ref, nbr, mesh, devices, chunk


def _check_params(params: Params, n_players: int, *, sweep: bool = False) -> None:
    """The checks every classification path makes of its parameters (a sweep may cross grid
    points whose threshold no displacement reaches)."""
    _check_solver(params, n_players)
    if not sweep and (why := params.unreachable()):
        raise ConfigError(why)


def check_log(log: LaserLog, params: Params, *, sweep: bool = False) -> None:
    """Raise ConfigError where ``params`` cannot classify ``log``: the solver's bound on players, a
    projective association over beams that are not evenly spaced and ascending."""
    _check_params(params, log.n_beams, sweep=sweep)
    if params.association == "projective":
        steps = np.diff(log.beam_angles_rad)
        if len(steps) and (np.any(steps <= 0) or np.ptp(steps) > 1e-6):
            raise ConfigError(f"{log.source}: association 'projective' needs evenly spaced, ascending beam angles")


def _run_chunks(n: int, chunk: int, seed: int, run: Callable, progress) -> tuple[np.ndarray, ...]:
    """Run ``run(start, stop, keys)`` over windows in chunks of ``chunk`` (keys padded to the
    chunk) and concatenate the first ``stop - start`` rows of each output."""
    keys = executables.window_keys(seed, n)
    outs = []
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        k = keys[start:stop]
        if stop - start < chunk:
            k = np.concatenate([k, np.zeros((chunk - (stop - start),) + k.shape[1:], k.dtype)])
        res = run(start, stop, k)
        outs.append(tuple(np.asarray(a)[: stop - start] for a in res))
        if progress is not None:
            progress(stop, n)
    return tuple(np.concatenate(x) for x in zip(*outs))


def _prepare(log: LaserLog, params: Params):
    """What every 2D log path needs before its chunks: checks, windows, the log with its poses
    prepared (``prepare_log``), beam angles, numeric and static parameters."""
    check_log(log, params)
    ref, nbr, mesh, _, chunk = _plan(log.n_scans, log.n_beams, params, log.source)
    log = prepare_log(log, params)
    angles = np.asarray(log.beam_angles_rad, np.float32)
    return log, ref, nbr, mesh, chunk, angles, params.numeric(), static_options(params)


def classify_log(
    log: LaserLog,
    params: Params | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    seed: int = 0,
    phase: Callable[[str], None] | None = None,
) -> Classification:
    """Classify every beam of every scan of ``log``: its ``labels`` (moving within its window)
    and, with ``map_labels`` on, its ``map_labels`` (not a permanent part of the world:
    :func:`map_pass`, after the windows).

    Windows are processed in chunks of :func:`chunk_for` (``chunk_windows``, fewer if
    ``chunk_memory_mb`` asks; the last padded), so memory is bounded whatever the log's length
    and every chunk reuses one compiled program. With several local JAX devices (``devices``)
    each chunk is split across them along the window axis; the labels are the same.
    ``progress(done, total)`` is called after each chunk, with scans as the unit, for the windows
    and then again for the map labels, which ``phase('map labels')`` announces.

    Degenerate windows are defined, never NaN: a window with no players (nothing matched in
    every companion) labels its valid beams ``params.unmatched`` and the rest -1; a window
    whose players form one group (all static, all moving alike, zero spread, identical
    points, one player, a robot standing still) labels all of them static (0), because the
    one-group labelling has the least energy (0) and the only group is the static one;
    sizes are 1/max(sigma, sigma_min), finite when the spread is zero.

    Raises:
      InputError: the log has fewer than ``window + 1`` scans (the message names the log).
      ConfigError: the solver cannot take this many beams.
    """
    params = params or Params()
    log, ref, nbr, mesh, chunk, angles, num, static = _prepare(log, params)

    def run(start, stop, keys):
        batch = gather_windows(log, ref[start:stop], nbr[start:stop], pad_to=chunk)
        return executables.call(classify_windows, _place(batch, mesh), angles, num, _place(keys, mesh), **static)

    out = _run_chunks(len(ref), chunk, seed, run, progress)
    if not params.map_labels:
        return Classification(*out, params, None, np.asarray(log.laser_poses))
    if phase is not None:
        phase("map labels")
    frame = map_frame(log, params)
    maps = map_pass(log, out[0], params, mesh=mesh, chunk=chunk, seed=seed, progress=progress, frame=frame)
    return Classification(*out, params, maps, np.asarray(frame.log.laser_poses))


class WindowEvidence(NamedTuple):
    """What :func:`window_evidence` returns: each beam's own evidence in its window."""

    evidence: np.ndarray  # (n_scans, n_beams) float32 normalised displacement (Params.evidence), 0 for non-players
    player: np.ndarray  # (n_scans, n_beams) bool: the beam is a player of its window


@partial(jax.jit, static_argnames=("evidence",) + ASSOC_OPTIONS)
def _window_evidence(batch: WindowBatch, angles, num: NumericParams, *, evidence, **assoc):
    def one(row):
        feats = window_features_for(row, angles, num, **assoc)
        return player_evidence(feats, evidence), feats.player

    return jax.vmap(one)(tuple(batch))


def window_evidence(log: LaserLog, params: Params | None = None) -> WindowEvidence:
    """Each reference beam's own evidence of motion in its window, as :func:`classify_log` forms
    it (same windows, poses and association; 2D logs): what the start threshold
    (``init_threshold``) and the field of the energy read. A diagnostic: on a real log it tells
    whether a beam that other evidence calls dynamic moved *within* its window at all, which no
    window-based labelling can do without (``experiments/real_logs.py``)."""
    params = params or Params()
    log, ref, nbr, mesh, chunk, angles, num, static = _prepare(log, params)
    assoc = {k: static[k] for k in ASSOC_OPTIONS}

    def run(start, stop, keys):
        batch = gather_windows(log, ref[start:stop], nbr[start:stop], pad_to=chunk)
        return _window_evidence(_place(batch, mesh), angles, num, evidence=params.evidence, **assoc)

    ev, player = _run_chunks(len(ref), chunk, 0, run, None)  # ref is arange(n_scans): rows in scan order
    return WindowEvidence(np.where(player, ev, 0.0).astype(np.float32), player)


class SweepClassification(NamedTuple):
    """What :func:`classify_log_sweep` returns: :class:`Classification`'s arrays for each of G
    parameter sets (a leading grid axis)."""

    labels: np.ndarray  # (G, n_scans, n_beams) int8
    energy: np.ndarray  # (G, n_scans) float32
    iterations: np.ndarray  # (G, n_scans) int32
    status: np.ndarray  # (G, n_scans) int32
    n_players: np.ndarray  # (G, n_scans) int32
    num: NumericParams  # each field (G,) float32: the parameter sets, in order


def classify_log_sweep(
    log: LaserLog,
    params: Params,
    num: NumericParams,
    *,
    progress: Callable[[int, int], None] | None = None,
    seed: int = 0,
) -> SweepClassification:
    """Classify ``log`` once for each of G numeric parameter sets, in one compiled program.

    ``num`` holds (G,) arrays (e.g. from :func:`dynslam_jax.sweep.grid_numeric`); the static
    options come from ``params``. Grid point g gives what
    ``classify_log(log, params.replace(<num[g]>))`` gives: the same windows, keys and
    per-window functions, vmapped over the parameter sets, up to rounding (the batched
    program may sum in another order, which in a rare window leads a greedy solver to another
    local minimum). The batch is (grid points x windows): :func:`chunk_for` picks the windows,
    :func:`grid_chunk_for` how many parameter sets go with them within ``chunk_memory_mb``, and
    the windows of a batch are split across the local devices. The output holds G x n_scans x
    n_beams int8 labels.
    """
    check_log(log, params, sweep=True)
    fields = [np.atleast_1d(np.asarray(f, np.float32)) for f in num]
    n_grid = len(fields[0])
    if n_grid == 0 or any(f.shape != (n_grid,) for f in fields):
        raise ConfigError(f"numeric parameter sets: expected (G,) arrays of one length G >= 1, got shapes "
                          f"{[f.shape for f in fields]}")
    ref, nbr, mesh, devices, chunk = _plan(log.n_scans, log.n_beams, params, log.source)
    log = prepare_log(log, params)
    g = grid_chunk_for(log.n_beams, n_grid, chunk, params, devices=devices)
    n_pad = -(-n_grid // g) * g
    padded = [np.concatenate([f, np.repeat(f[-1:], n_pad - n_grid)]) for f in fields]
    grid_chunks = [NumericParams(*(f[s:s + g] for f in padded)) for s in range(0, n_pad, g)]
    angles = np.asarray(log.beam_angles_rad, np.float32)
    static = static_options(params)

    def run(start, stop, keys):
        batch = _place(gather_windows(log, ref[start:stop], nbr[start:stop], pad_to=chunk), mesh)
        keys = _place(keys, mesh)
        outs = [classify_windows_sweep(batch, angles, n, keys, **static) for n in grid_chunks]
        # (G, C, ...) -> (C, G, ...): _run_chunks concatenates windows along the first axis
        return tuple(np.swapaxes(np.concatenate([np.asarray(o[i]) for o in outs])[:n_grid], 0, 1)
                     for i in range(5))

    out = _run_chunks(len(ref), chunk, seed, run, progress)
    return SweepClassification(*(np.swapaxes(a, 0, 1) for a in out), NumericParams(*fields))


def classify(log: LaserLog, params: Params | None = None, **overrides) -> np.ndarray:
    """(n_scans, n_beams) int8 labels of ``log``: 0 static, 1 dynamic, -1 no return.

    ``overrides`` are parameter names of :class:`~dynslam_jax.Params` (e.g. ``window=10``).
    The window labels only: the map pass is skipped (``map_labels`` does not change them);
    :func:`classify_log` returns both.
    """
    params = (params or Params()).replace(**overrides)
    return classify_log(log, params.replace(map_labels=False)).labels


def classify_cloud_log(
    log: CloudLog,
    params: Params | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    seed: int = 0,
) -> Classification:
    """Classify the players of every scan of a 3D point-cloud log.

    The same features, energy and solvers as for 2D scans, on 3D points. With
    ``association='projective'`` (the default) and the log's range images, each player is
    looked up in its companions' images and measured point-to-plane, with visibility
    (:func:`classify_cloud_windows`), after the poses are refined scan to scan
    (:func:`refine_cloud_poses`, with ``pose_refinement='scan_to_scan'``); with 'nearest',
    each player is associated with the nearest of its companions' candidate points (the
    paper's). Windows go in batches of :func:`chunk_for` (bounded by ``chunk_memory_mb``).

    With ``map_labels`` on (``--map-labels``; off in :meth:`Params.clouds`) and the projective
    association, the map labels of the players too (:func:`cloud_map_pass`).

    Returns:
      :class:`Classification` with labels (n_scans, n_players) int8: 0 static, 1 dynamic,
      -1 padding (a cloud with fewer points than players), and map_labels (the same shape) or None.
    """
    params = params or Params()
    _check_params(params, log.n_players)
    ref, nbr, mesh, _, chunk = _plan(log.n_scans, log.n_players, params, log.source)
    num, static = params.numeric(), static_options(params)
    projective = params.association == "projective" and log.images is not None
    if projective and params.pose_refinement == "scan_to_scan":
        log = dataclasses.replace(log, poses=refine_cloud_poses(log, params))

    def run(start, stop, keys):
        if projective:
            cells = log.images.cells
            batch, slab = gather_cloud_windows(log.points_m, log.valid, log.poses, cells, log.n_players,
                                               ref[start:stop], nbr[start:stop], pad_to=chunk,
                                               slab_scans=min(chunk + params.window + 1, log.n_scans))
            elev = np.asarray(log.images.elevations_rad, np.float32)
            return classify_cloud_windows(_place(batch, mesh), slab, elev, num, _place(keys, mesh),
                                          columns=cells.shape[2], **static)
        batch = gather_point_windows(log.points_m, log.valid, log.poses, log.n_players, ref[start:stop],
                                     nbr[start:stop], pad_to=chunk)
        return classify_point_windows(_place(batch, mesh), num, _place(keys, mesh), **static)

    out = _run_chunks(len(ref), chunk, seed, run, progress)
    map_labels = None
    if params.map_labels and projective:
        map_labels = cloud_map_pass(log, out[0], params, seed=seed)
    return Classification(*out, params, map_labels=map_labels)

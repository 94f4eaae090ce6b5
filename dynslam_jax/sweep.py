"""Parameter sweeps: a grid of numeric parameter sets, classified in one compiled program.

A grid is given as ``NAME=LO:HI:N`` per parameter (N values evenly spaced from LO to HI; the
grid is their Cartesian product, the last name varying fastest). Only the numeric parameters
(:class:`~dynslam_jax.NumericParams`) can be swept: they travel as arrays, so the whole grid is
vmapped by :func:`~dynslam_jax.pipeline.classify_log_sweep` without recompiling.

Each grid point is summarised over all the logs together: the share of returns labelled
dynamic and the mean per-window energy; with true labels (the simulator's ``.truth.npz``)
also SA, DA, AA, precision and F1 (:func:`dynslam_jax.metrics.score`, beams of all logs pooled).
With map labels on, each grid point's map labels too (:func:`dynslam_jax.pipeline.map_pass` from
that point's labels and values, one pass per point in the log's one :func:`~dynslam_jax.pipeline.map_frame`:
the map energy's numbers are arguments of its compiled program too): the share of returns not permanent and, against the map truth, map_sa,
map_da, map_aa.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

import numpy as np

from .config import NUMERIC_UNITS, NumericParams, Params
from .errors import ConfigError, InputError
from .io.atomic import all_or_nothing, atomic_path
from .log import LaserLog
from .metrics import score

__all__ = ["Grid", "SweepResult", "parse_grid", "grid_numeric", "numeric_parameters", "sweep_logs", "write_sweep"]

class Grid(NamedTuple):
    """Axes of a parameter grid."""

    names: tuple[str, ...]  # numeric parameter names, one per axis
    axes: tuple[np.ndarray, ...]  # (N_k,) float64 values of each axis

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.axes)

    def points(self) -> np.ndarray:
        """(G, k) float64 grid points, row-major (the last axis varies fastest)."""
        return np.array(list(itertools.product(*self.axes)), np.float64).reshape(-1, len(self.names))


def numeric_parameters() -> list[tuple[str, float, str, str]]:
    """(name, default, unit, doc) of every numeric parameter, in :class:`NumericParams` order."""
    docs = {name: (default, doc) for name, default, _static, doc in Params.describe()}
    return [(n, docs[n][0], NUMERIC_UNITS[n], docs[n][1]) for n in NumericParams._fields]


def parse_grid(specs: Sequence[str], base: Params | None = None) -> Grid:
    """Parse ``NAME=LO:HI:N`` specifications into a :class:`Grid`.

    Every value is checked as a parameter of ``base`` (so a grid cannot reach an invalid
    value such as ``delta0_m=0``).

    Raises:
      ConfigError: a malformed specification, a name that is not a numeric parameter, a
        repeated name, N < 1, or an out-of-range value.
    """
    base = base or Params()
    if not specs:
        raise ConfigError("expected at least one --grid NAME=LO:HI:N")
    static = {name for name, _d, is_static, _doc in Params.describe() if is_static}
    names, axes = [], []
    for spec in specs:
        name, sep, rng = spec.partition("=")
        name = name.strip()
        parts = rng.split(":")
        if not sep or len(parts) != 3:
            raise ConfigError(f"--grid {spec!r}: expected NAME=LO:HI:N, e.g. delta0_m=0.02:0.2:8")
        if name not in NumericParams._fields:
            why = "is static (it changes the compiled program)" if name in static else "is not a parameter"
            raise ConfigError(f"--grid {spec!r}: {name!r} {why}; numeric parameters: {', '.join(NumericParams._fields)}")
        if name in names:
            raise ConfigError(f"--grid {spec!r}: {name} is given twice")
        inert = base.inert()
        if name in inert:
            raise ConfigError(f"--grid {spec!r}: {name} changes nothing in this configuration ({inert[name]}); "
                              f"dynslam params lists what acts")
        try:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise ConfigError(f"--grid {spec!r}: expected numbers LO:HI and an integer N") from None
        if n < 1 or not (math.isfinite(lo) and math.isfinite(hi)):
            raise ConfigError(f"--grid {spec!r}: expected finite LO, HI and N >= 1")
        values = np.linspace(lo, hi, n) if n > 1 else np.array([lo])
        for v in values:
            try:
                base.replace(**{name: float(v)})
            except ConfigError as err:
                raise ConfigError(f"--grid {spec!r}: {err}") from None
        names.append(name)
        axes.append(values)
    return Grid(tuple(names), tuple(axes))


def grid_numeric(params: Params, grid: Grid) -> NumericParams:
    """Numeric parameters of every grid point: each field a (G,) float32 array, the swept ones
    from the grid, the others ``params``' value."""
    pts = grid.points()
    base = params.numeric()
    return NumericParams(**{
        name: (pts[:, grid.names.index(name)] if name in grid.names else np.full(len(pts), value)).astype(np.float32)
        for name, value in zip(NumericParams._fields, base)
    })


class SweepResult(NamedTuple):
    grid: Grid
    rows: list[dict]  # one per grid point: the swept values, then the figures
    labelled: bool  # whether SA/DA/AA were computed
    logs: list[dict]  # per log: source, scans, whether labelled


def sweep_logs(
    logs: Sequence[LaserLog],
    truths: Sequence[np.ndarray | None],
    params: Params,
    grid: Grid,
    *,
    progress: Callable[[int, int], None] | None = None,
    map_truths: Sequence[np.ndarray | None] | None = None,
) -> SweepResult:
    """Classify every log at every grid point and summarise each grid point over all logs.

    ``truths[i]`` is the (n_scans, n_beams) true labels of ``logs[i]`` or None, ``map_truths[i]``
    its map truth or None. Scores are computed only if every log has them.
    """
    from .pipeline import classify_log_sweep, map_frame, map_pass
    from .poses import prepare_log

    if len(truths) != len(logs):
        raise ConfigError(f"{len(truths)} truth arrays for {len(logs)} logs")
    labelled = all(t is not None for t in truths)
    map_truths = list(map_truths) if map_truths is not None else [None] * len(logs)
    map_labelled = params.map_labels and all(t is not None for t in map_truths)
    for log, truth, mt in zip(logs, truths, map_truths):
        for t in (truth, mt):
            if t is not None and t.shape != log.ranges_m.shape:
                raise InputError(f"{log.source}: the truth has shape {t.shape}, the log {log.ranges_m.shape}")
    num = grid_numeric(params, grid)
    n_grid = len(num[0])
    dyn = np.zeros(n_grid, np.int64)
    returns = np.zeros(n_grid, np.int64)
    energy_sum = np.zeros(n_grid, np.float64)
    n_windows = 0
    pred: list[list[np.ndarray]] = [[] for _ in range(n_grid)]
    map_pred: list[list[np.ndarray]] = [[] for _ in range(n_grid)]
    transient = np.zeros(n_grid, np.int64)
    pts = grid.points()
    total = sum(log.n_scans for log in logs) * (1 + n_grid * params.map_labels)
    done = 0
    for log, truth in zip(logs, truths):
        def report(k, n, _base=done):
            if progress is not None:
                progress(_base + k, total)

        res = classify_log_sweep(log, params, num, progress=report)
        done += log.n_scans
        dyn += (res.labels == 1).sum(axis=(1, 2))
        returns += (res.labels >= 0).sum(axis=(1, 2))
        energy_sum += res.energy.astype(np.float64).sum(axis=1)
        n_windows += log.n_scans
        if labelled:
            for g in range(n_grid):
                pred[g].append(res.labels[g].ravel())
        if params.map_labels:
            prepared = prepare_log(log, params)
            frame = map_frame(prepared, params)  # the same for every grid point (no numeric parameter in it)
            for g in range(n_grid):
                point = params.replace(**{name: float(pts[g, k]) for k, name in enumerate(grid.names)})
                maps = map_pass(prepared, res.labels[g], point, progress=report, frame=frame)
                done += log.n_scans
                transient[g] += int((maps == 1).sum())
                if map_labelled:
                    map_pred[g].append(maps.ravel())
    if labelled:
        truth_all = np.concatenate([t.ravel() for t in truths])
    if map_labelled:
        map_truth_all = np.concatenate([t.ravel() for t in map_truths])
    rows = []
    for g in range(n_grid):
        row = {name: float(pts[g, k]) for k, name in enumerate(grid.names)}
        row["dynamic_share"] = float(dyn[g] / returns[g]) if returns[g] else math.nan
        row["mean_energy"] = float(energy_sum[g] / n_windows)
        if labelled:
            s = score(truth_all, np.concatenate(pred[g]))
            row.update(sa=s.sa, da=s.da, aa=s.aa, precision=s.precision, f1=s.f1)
        if params.map_labels:
            row["transient_share"] = float(transient[g] / returns[g]) if returns[g] else math.nan
        if map_labelled:
            s = score(map_truth_all, np.concatenate(map_pred[g]))
            row.update(map_sa=s.sa, map_da=s.da, map_aa=s.aa)
        rows.append(row)
    info = [{"source": log.source, "scans": log.n_scans, "labelled": t is not None} for log, t in zip(logs, truths)]
    return SweepResult(grid, rows, labelled, info)


def _none_for_nan(v):
    return None if isinstance(v, float) and math.isnan(v) else v


def write_sweep(result: SweepResult, path: str | Path, params: Params) -> list[Path]:
    """Write the CSV ``path`` (one row per grid point), a JSON beside it (``.json``: the grid,
    the base parameters, the logs and the rows) and, for a 2-D grid, a heatmap ``.png`` of AA
    (labelled) or the dynamic share. The files appear together or not at all. Returns the paths."""
    path = Path(path)
    with all_or_nothing():  # the CSV, JSON and picture appear together or not at all
        return _write_sweep_files(result, path, params)


def _write_sweep_files(result: SweepResult, path: Path, params: Params) -> list[Path]:
    fields = list(result.rows[0])
    with atomic_path(path, suffix=".csv") as tmp:
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=fields, lineterminator="\n")  # not the csv module's CRLF
            w.writeheader()
            for row in result.rows:
                w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else f"{v:.6g}") for k, v in row.items()})
    written = [path]
    js = path.with_suffix(".json")
    doc = {
        "grid": {name: axis.tolist() for name, axis in zip(result.grid.names, result.grid.axes)},
        "labelled": result.labelled,
        "logs": result.logs,
        "params": params.to_dict(),
        "rows": [{k: _none_for_nan(v) for k, v in row.items()} for row in result.rows],
    }
    with atomic_path(js, suffix=".json") as tmp:
        tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    written.append(js)
    if len(result.grid.names) == 2:
        written.append(_heatmap(result, path.with_suffix(".png")))
    return written


def cell_decimals(z: np.ndarray, *, most: int = 6) -> int:
    """Decimals that tell the cells of a heatmap apart: one more than the decimal place of the
    first significant digit of the finite values' span (0.9903 .. 0.9931, span 0.0028 -> 4),
    at least 2, at most ``most``."""
    finite = z[np.isfinite(z)]
    span = float(finite.max() - finite.min()) if finite.size else 0.0
    if span <= 0:
        return 2
    return int(min(most, max(2, math.ceil(-math.log10(span)) + 1)))


def _heatmap(result: SweepResult, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = "aa" if result.labelled else "dynamic_share"
    (ny, nx), (yname, xname) = result.grid.shape, result.grid.names
    z = np.array([row[key] for row in result.rows], np.float64).reshape(ny, nx)
    ys, xs = result.grid.axes
    fig, ax = plt.subplots(figsize=(1.2 + 0.7 * max(nx, 4), 1.0 + 0.55 * max(ny, 4)))
    im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(nx), [f"{v:.3g}" for v in xs], rotation=45)
    ax.set_yticks(range(ny), [f"{v:.3g}" for v in ys])
    ax.set_xlabel(f"{xname} ({NUMERIC_UNITS[xname]})")
    ax.set_ylabel(f"{yname} ({NUMERIC_UNITS[yname]})")
    if nx * ny <= 100:
        decimals = cell_decimals(z)
        for i in range(ny):
            for j in range(nx):
                if np.isfinite(z[i, j]):
                    ax.text(j, i, f"{z[i, j]:.{decimals}f}", ha="center", va="center", color="w", fontsize=7)
    fig.colorbar(im, ax=ax, label="AA" if key == "aa" else "share of returns dynamic")
    ax.set_title(f"{'AA = sqrt(SA * DA)' if key == 'aa' else 'dynamic share'} per grid point")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path

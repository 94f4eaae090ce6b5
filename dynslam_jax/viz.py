"""Pictures of labelled scans (matplotlib, headless).

:func:`plot_labels` sizes the picture by the ground it shows: at least :data:`PX_PER_M` pixels
per metre (a 0.5 m person spans 20 px on a 40 m map), more for a small zoomed stretch (``scans``),
at most :data:`MAX_PX` pixels a side; the legend sits above the axes, never over the data.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from .errors import InputError
from .io.atomic import atomic_path
from .log import LaserLog

__all__ = ["plot_labels", "draw_labels", "classes", "label_figure", "sized_axes", "legend_above", "parse_scans", "dot_px",
           "extent", "scale_bar", "scale_bar_m", "PX_PER_M", "MAX_PX", "CROP_SHARE"]

#: one colour scheme for every picture (``--plot``, ``show``, ``demo``, ``map``'s map_labels.png)
STATIC_COLOUR, DYNAMIC_COLOUR, TRANSIENT_COLOUR, PATH_COLOUR = "0.55", "#d62728", "#ff7f0e", "b"
PX_PER_M = 40.0  # pixels per metre at least (unless MAX_PX caps it)
MIN_PX = 1200  # a zoomed picture is scaled up to this many pixels on its longer side
MAX_PX = 6000  # longest side of one panel, pixels
DPI = 100
_MARGIN_PX = dict(left=70, right=20, bottom=55, top=100)  # ticks and labels; the title and legend


def parse_scans(text: str, n_scans: int) -> slice:
    """``'A:B'`` (Python slice bounds; either may be empty, negatives count from the end) as a
    slice of a log of ``n_scans``; an InputError unless it selects at least one scan."""
    a, sep, b = text.partition(":")
    try:
        start = int(a) if a.strip() else None
        stop = int(b) if b.strip() else None
    except ValueError:
        start = stop = None
        sep = ""
    sel = slice(start, stop)
    if not sep or len(range(n_scans)[sel]) == 0:
        raise InputError(f"--scans {text!r}: expected A:B selecting at least one of the log's {n_scans} scans "
                         f"(0 <= A < B <= {n_scans}, e.g. 100:160)")
    lo, hi, _ = sel.indices(n_scans)
    return slice(lo, hi)


def dot_px(px_per_m: float | None) -> float:
    """Diameter in pixels of a static endpoint's dot at a scale of ``px_per_m`` (3 cm, 1.6-6 px;
    dynamic ones are drawn 2.2 times as wide)."""
    return 1.6 if px_per_m is None else float(np.clip(0.03 * px_per_m, 1.6, 6.0))


def points_px(diameter_px: float) -> float:
    """matplotlib scatter size (points squared) of a dot ``diameter_px`` pixels wide."""
    return (diameter_px * 72.0 / DPI) ** 2


def classes(labels: np.ndarray, map_labels: np.ndarray | None = None) -> np.ndarray:
    """The class drawn for each beam: 0 static (permanent, where there are map labels), 1
    dynamic (moving within its window), 2 transient (not moving, but not a permanent part of the
    world: map label 1), -1 no return."""
    lab = np.asarray(labels)
    if map_labels is None:
        return lab
    return np.where((lab == 0) & (np.asarray(map_labels) == 1), 2, lab).astype(np.int8)


def draw_labels(ax, log: LaserLog, labels: np.ndarray, *, scans: slice | None = None, title: str = "",
                legend: bool = True, px_per_m: float | None = None, map_labels: np.ndarray | None = None
                ) -> dict[int, int]:
    """Draw the beam endpoints of ``scans`` on matplotlib axes ``ax`` in the odometry frame:
    static grey (permanent, with ``map_labels``), dynamic red, transient orange (map label 1 and
    not moving: where other times of the log see free space; drawn over the static ones, larger),
    and the laser path. ``px_per_m``: the scale the axes will have, to size the dots (None: small
    fixed dots). With ``legend``, the legend goes above the axes, outside the data. Returns
    {class: points drawn} (:func:`classes`)."""
    scans = scans or slice(None)
    pts = log.endpoints_world()[scans]
    lab = classes(labels, map_labels)[scans]
    static_px = dot_px(px_per_m)
    drawn = {}
    names = {0: "permanent" if map_labels is not None else "static", 1: "dynamic", 2: "transient"}
    kinds = [(0, STATIC_COLOUR, static_px)] + ([(2, TRANSIENT_COLOUR, 2.2 * static_px)] if map_labels is not None else [])
    for value, colour, diameter in kinds + [(1, DYNAMIC_COLOUR, 2.2 * static_px)]:
        sel = lab == value
        drawn[value] = int(sel.sum())
        ax.scatter(pts[sel][:, 0], pts[sel][:, 1], s=points_px(diameter), c=colour, linewidths=0,
                   label=f"{names[value]} ({sel.sum()})", zorder=2 + (value > 0) + (value == 1))
    ax.plot(log.laser_poses[scans, 0], log.laser_poses[scans, 1], "-", c=PATH_COLOUR, lw=1, label="laser path", zorder=4)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    if legend:
        ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.01), ncol=3, fontsize=8, markerscale=2,
                  frameon=False, borderaxespad=0.0)
    return drawn


#: the share of the endpoints left outside the picture on each side of each axis: a few sparse
#: returns far away do not set the bounds (robust bounds, :func:`extent`)
CROP_SHARE = 0.02


def extent(log: LaserLog, scans: slice, *, crop: float = CROP_SHARE) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) metres around what ``scans`` see: the endpoints between the ``crop`` and
    1 - ``crop`` quantiles on each axis (all of them when there are fewer than 100) and the whole
    laser path, 0.5 m margin."""
    pts = log.endpoints_world()[scans].reshape(-1, 2)
    pts = pts[np.isfinite(pts[:, 0])]
    path = log.laser_poses[scans, :2]
    if len(pts) >= 100 and crop > 0:
        lo, hi = np.quantile(pts, crop, axis=0), np.quantile(pts, 1.0 - crop, axis=0)
    elif len(pts):
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    else:
        lo, hi = path.min(axis=0), path.max(axis=0)
    lo, hi = np.minimum(lo, path.min(axis=0)) - 0.5, np.maximum(hi, path.max(axis=0)) + 0.5
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def scale_bar_m(width_m: float) -> float:
    """A round length (1, 2 or 5 times a power of ten metres) near a fifth of ``width_m``."""
    target = max(width_m / 5.0, 1e-3)
    power = 10.0 ** math.floor(math.log10(target))
    return max((m * power for m in (1.0, 2.0, 5.0) if m * power <= target), default=power)


def scale_bar(ax, width_m: float) -> None:
    """A scale bar of :func:`scale_bar_m` metres in the axes' lower right corner."""
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    length = scale_bar_m(width_m)
    label = f"{length:g} m" if length >= 1 else f"{length * 100:g} cm"
    ax.add_artist(AnchoredSizeBar(ax.transData, length, label, "lower right", pad=0.4, borderpad=0.5,
                                  sep=3, frameon=False, size_vertical=0, color="k", fontproperties={"size": 8}))


def sized_axes(width_m: float, height_m: float, *, panels: int = 1, px_per_m: float = PX_PER_M,
               max_px: int = MAX_PX, legend_rows: int = 1):
    """A figure of ``panels`` axes side by side, each showing ``width_m`` x ``height_m`` metres at
    a scale of at least ``px_per_m`` (and enough for :data:`MIN_PX` on the longer side), at most
    ``max_px`` pixels a side, with margins for the ticks and, above each, a legend of
    ``legend_rows`` rows. Returns (fig, axes, scale in pixels per metre)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    longest = max(width_m, height_m, 1e-3)
    scale = min(max(px_per_m, MIN_PX / longest), max_px / longest)
    panel_w, panel_h = math.ceil(width_m * scale), math.ceil(height_m * scale)
    m = dict(_MARGIN_PX, top=_MARGIN_PX["top"] + 20 * (legend_rows - 1))
    width = panels * (m["left"] + panel_w + m["right"])
    height = m["bottom"] + panel_h + m["top"]
    fig = plt.figure(figsize=(width / DPI, height / DPI), dpi=DPI)
    axes = []
    for k in range(panels):
        left = k * (m["left"] + panel_w + m["right"]) + m["left"]
        axes.append(fig.add_axes((left / width, m["bottom"] / height, panel_w / width, panel_h / height)))
    return fig, axes, scale


def legend_above(ax, *, title: str = "", ncol: int = 3) -> None:
    """The axes' legend above them, outside the data."""
    ax.legend(title=title or None, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=ncol, fontsize=8,
              title_fontsize=9, markerscale=2, frameon=False, borderaxespad=0.2, alignment="left")


def label_figure(
    log: LaserLog,
    labels: np.ndarray,
    *,
    truth: np.ndarray | None = None,
    title: str = "",
    scans: slice | None = None,
    px_per_m: float = PX_PER_M,
    max_px: int = MAX_PX,
    map_labels: np.ndarray | None = None,
    map_truth: np.ndarray | None = None,
    poses: np.ndarray | None = None,
    bounds: tuple[float, float, float, float] | None = None,
):
    """The figure :func:`plot_labels` saves: returns (fig, axes, scale in pixels per metre).
    ``poses`` (n_scans, 3): the laser poses to draw in (the classifier's, e.g.
    ``Classification.poses``); None: the log's own. ``bounds`` (x0, x1, y0, y1) metres: the
    ground shown (None: :func:`extent` of the scans)."""
    scans = scans or slice(None)
    if poses is not None:
        log = dataclasses.replace(log, laser_poses=np.asarray(poses, np.float64))
    x0, x1, y0, y1 = extent(log, scans) if bounds is None else bounds
    panels = [("classified", labels, map_labels)] + (
        [("truth", truth, map_truth if map_labels is not None else None)] if truth is not None else [])
    longest = max(x1 - x0, y1 - y0)
    narrow = (x1 - x0) * min(max(px_per_m, MIN_PX / longest), max_px / longest) < 420
    ncol = 1 if narrow else 3  # a narrow panel stacks its legend's entries
    fig, axes, scale = sized_axes(x1 - x0, y1 - y0, panels=len(panels), px_per_m=px_per_m, max_px=max_px,
                                  legend_rows=3 if narrow else 1)
    for ax, (name, lab, maps) in zip(axes, panels):
        draw_labels(ax, log, lab, scans=scans, legend=False, px_per_m=scale, map_labels=maps)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        legend_above(ax, title=name, ncol=ncol)
        scale_bar(ax, x1 - x0)
    picked = range(log.n_scans)[scans]
    what = f"scans {picked.start}-{picked.stop - 1} of {log.n_scans}"
    height = fig.get_figheight() * DPI
    fig.suptitle(f"{title + ': ' if title else ''}{what}, {scale:.0f} px/m", y=1 - 8 / height, va="top", fontsize=10)
    return fig, axes, scale


def plot_labels(log: LaserLog, labels: np.ndarray, path: str | Path, **figure) -> Path:
    """Draw the beam endpoints of ``scans`` in the frame of ``poses`` (the classifier's laser
    poses, e.g. ``Classification.poses``; None: the log's odometry): static grey, dynamic red,
    the laser path blue; with ``map_labels``, the static beams that are not a permanent part of
    the world orange (transient); with ``truth`` (and ``map_truth``), a second panel shows the
    true labels. Cropped to what the scans see (:func:`extent`) and sized by it (see the module
    doc). Written atomically as PNG. ``figure``: the keyword arguments of :func:`label_figure`
    (truth, title, scans, px_per_m, max_px, map_labels, map_truth, poses, bounds)."""
    import matplotlib.pyplot as plt

    fig, _, _ = label_figure(log, labels, **figure)
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    plt.close(fig)
    return path

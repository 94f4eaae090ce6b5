"""Pictures of labelled scans (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .io.atomic import atomic_path
from .log import LaserLog

__all__ = ["plot_labels", "draw_labels"]

STATIC_COLOUR, DYNAMIC_COLOUR = "0.55", "#d62728"


def draw_labels(ax, log: LaserLog, labels: np.ndarray, *, scans: slice | None = None, title: str = "",
                legend: bool = True) -> dict[int, int]:
    """Draw the beam endpoints of ``scans`` on matplotlib axes ``ax`` in the odometry frame:
    static grey, dynamic red, and the laser path. Returns {label: points drawn} for 0 and 1."""
    scans = scans or slice(None)
    pts = log.endpoints_world()[scans]
    lab = np.asarray(labels)[scans]
    drawn = {}
    for value, colour, size in ((0, STATIC_COLOUR, 0.6), (1, DYNAMIC_COLOUR, 2.5)):
        sel = lab == value
        drawn[value] = int(sel.sum())
        ax.scatter(pts[sel][:, 0], pts[sel][:, 1], s=size, c=colour, linewidths=0,
                   label=f"{'static' if value == 0 else 'dynamic'} ({sel.sum()})")
    ax.plot(log.laser_poses[scans, 0], log.laser_poses[scans, 1], "b-", lw=1, label="laser path")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    if legend:
        ax.legend(loc="upper right", fontsize=8, markerscale=4)
    return drawn


def plot_labels(
    log: LaserLog,
    labels: np.ndarray,
    path: str | Path,
    *,
    truth: np.ndarray | None = None,
    title: str = "",
    scans: slice | None = None,
) -> Path:
    """Draw the beam endpoints of ``scans`` in the odometry frame: static grey, dynamic red.

    With ``truth``, a second panel shows the true labels. Written atomically as PNG.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("classified", labels)] + ([("truth", truth)] if truth is not None else [])
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 5.5), squeeze=False)
    for ax, (name, lab) in zip(axes[0], panels):
        draw_labels(ax, log, lab, scans=scans, title=f"{title} {name}".strip())
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path

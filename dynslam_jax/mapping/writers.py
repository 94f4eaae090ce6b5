"""The mapping outputs: ROS map_server ``map.pgm`` + ``map.yaml``, pictures, the trajectory.

The only module of :mod:`dynslam_jax.mapping` that writes files; each file is written
atomically (whole or not at all).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import Sequence

import numpy as np

from ..io.atomic import all_or_nothing, atomic_path
from ..io.tum import write_tum
from ..log import LaserLog
from .grid import FREE_THRESH, OCCUPIED_THRESH, OccupancyGrid, cell_states
from .mapper import MapResult

__all__ = ["map_image", "write_pgm", "write_png_gray", "write_map_yaml", "write_labels_png",
           "write_comparison_png", "write_map_outputs", "OUTPUT_FILES"]

#: Pixel values of map_saver's trinary images: occupied, free, unknown.
OCCUPIED_PIXEL, FREE_PIXEL, UNKNOWN_PIXEL = 0, 254, 205
OUTPUT_FILES = ("trajectory.tum", "map.pgm", "map.yaml", "map.png", "map_labels.png")


def map_image(grid: OccupancyGrid) -> np.ndarray:
    """(H, W) uint8 trinary image as map_saver writes it: occupied 0, free 254, unknown 205;
    row 0 is the top of the map (the highest y)."""
    states = cell_states(grid)
    img = np.full(states.shape, UNKNOWN_PIXEL, np.uint8)
    img[states == 1] = OCCUPIED_PIXEL
    img[states == 0] = FREE_PIXEL
    return img[::-1].copy()


def write_pgm(path: str | Path, image: np.ndarray) -> None:
    """Binary PGM (P5, maxval 255) of an (H, W) uint8 image."""
    h, w = image.shape
    with atomic_path(path, suffix=".pgm") as tmp:
        tmp.write_bytes(f"P5\n# dynslam map\n{w} {h}\n255\n".encode("ascii") + np.ascontiguousarray(image, np.uint8).tobytes())


def write_png_gray(path: str | Path, image: np.ndarray) -> None:
    """8-bit greyscale PNG of an (H, W) uint8 image (exact pixel values)."""
    h, w = image.shape
    raw = b"".join(b"\x00" + row.tobytes() for row in np.ascontiguousarray(image, np.uint8))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    with atomic_path(path, suffix=".png") as tmp:
        tmp.write_bytes(png)


def write_map_yaml(path: str | Path, grid: OccupancyGrid, image_name: str = "map.pgm") -> None:
    """map_server's YAML: the image, resolution (m/cell), origin (x, y, yaw of the lower-left
    pixel), negate 0 and the thresholds the image was made with."""
    x, y = grid.origin_xy_m
    text = (
        f"image: {image_name}\n"
        f"mode: trinary\n"
        f"resolution: {grid.resolution_m:.6f}\n"
        f"origin: [{x:.6f}, {y:.6f}, 0.000000]\n"
        f"negate: 0\n"
        f"occupied_thresh: {OCCUPIED_THRESH}\n"
        f"free_thresh: {FREE_THRESH}\n"
    )
    with atomic_path(path, suffix=".yaml") as tmp:
        tmp.write_text(text)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_grid(ax, grid: OccupancyGrid) -> None:
    h, w = grid.log_odds.shape
    x0, y0 = grid.origin_xy_m
    r = grid.resolution_m
    ax.imshow(map_image(grid), cmap="gray", vmin=0, vmax=255, interpolation="nearest",
              extent=(x0, x0 + w * r, y0, y0 + h * r))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _save(fig, path: str | Path, dpi: int) -> None:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    _plt().close(fig)


def write_labels_png(path: str | Path, log: LaserLog, result: MapResult, *, title: str = "") -> None:
    """The grid with every beam endpoint drawn at the estimated poses in the colours of
    :mod:`dynslam_jax.viz`: the beams mapped (label 0) grey, the ones left out (label 1) red, every
    return darker grey when the log was mapped without labels, and the laser path blue. Sized by
    the grid's extent like :func:`dynslam_jax.viz.plot_labels` (>= 40 px per metre, <= 6000 px
    a side), the legend above the map."""
    from ..viz import DPI, DYNAMIC_COLOUR, PATH_COLOUR, STATIC_COLOUR, dot_px, legend_above, points_px, sized_axes

    poses = result.odometry.poses
    ang = poses[:, 2:3] + log.beam_angles_rad[None, :]
    r = np.where(log.valid, log.ranges_m.astype(np.float64), np.nan)
    ends = np.stack([poses[:, :1] + r * np.cos(ang), poses[:, 1:2] + r * np.sin(ang)], axis=-1)
    h, w = result.grid.log_odds.shape
    x0, y0 = result.grid.origin_xy_m
    res = result.grid.resolution_m
    fig, (ax,), scale = sized_axes(w * res, h * res)
    _draw_grid(ax, result.grid)
    small = points_px(dot_px(scale))
    if result.labels is None:
        sel = log.valid
        ax.scatter(ends[sel][:, 0], ends[sel][:, 1], s=small, c="0.4", linewidths=0, label=f"return, not labelled ({sel.sum()})")
    else:
        for value, colour, name, size in ((0, STATIC_COLOUR, "mapped", small), (1, DYNAMIC_COLOUR, "left out", 2.2**2 * small)):
            sel = (result.labels == value) & log.valid
            ax.scatter(ends[sel][:, 0], ends[sel][:, 1], s=size, c=colour, linewidths=0, label=f"{name} ({sel.sum()})",
                       zorder=2 + value)
    ax.plot(poses[:, 0], poses[:, 1], "-", c=PATH_COLOUR, lw=1, label="laser path", zorder=4)
    ax.set_xlim(x0, x0 + w * res)
    ax.set_ylim(y0, y0 + h * res)
    legend_above(ax, title=title or f"{result.backend}, {'static beams' if result.filtered else 'every beam'}")
    _save(fig, path, DPI)


def write_comparison_png(path: str | Path, grids: Sequence[OccupancyGrid], titles: Sequence[str], *, dpi: int = 110) -> None:
    """Grids side by side (e.g. a log mapped with every beam and with static beams only)."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(grids), figsize=(6.5 * len(grids), 6), squeeze=False)
    for ax, grid, title in zip(axes[0], grids, titles):
        _draw_grid(ax, grid)
        ax.set_title(title)
    fig.tight_layout()
    _save(fig, path, dpi)


def write_map_outputs(directory: str | Path, log: LaserLog, result: MapResult) -> list[Path]:
    """Write :data:`OUTPUT_FILES` into ``directory`` (created if missing), all of them or none;
    returns their paths."""
    d = Path(directory)
    paths = [d / name for name in OUTPUT_FILES]
    image = map_image(result.grid)
    with all_or_nothing(d):
        write_tum(paths[0], log.stamps, result.odometry.poses)
        write_pgm(paths[1], image)
        write_map_yaml(paths[2], result.grid, image_name=paths[1].name)
        write_png_gray(paths[3], image)
        write_labels_png(paths[4], log, result)
    return paths

"""Writing a simulated scene: the text log, the true labels and the true laser poses."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..io.atomic import all_or_nothing, atomic_path
from ..io.labels import write_labels
from ..io.text import write_text_log
from .demo import Scene

__all__ = ["write_scene", "write_tum", "scene_paths"]


def scene_paths(directory: str | Path, stem: str) -> dict[str, Path]:
    """Where :func:`write_scene` puts the log, the truth labels and the TUM poses."""
    d = Path(directory)
    return {"log": d / f"{stem}.log", "truth": d / f"{stem}.truth.npz", "poses": d / f"{stem}.tum"}


def write_tum(path: str | Path, stamps: np.ndarray, poses: np.ndarray) -> None:
    """Write planar poses (N, 3) x_m y_m theta_rad as TUM lines ``t x y z qx qy qz qw``."""
    half = 0.5 * poses[:, 2]
    with atomic_path(path, suffix=".tum") as tmp:
        with open(tmp, "w") as fh:
            fh.write("# timestamp x y z qx qy qz qw (true laser poses, metres)\n")
            for t, (x, y, _), qz, qw in zip(stamps, poses, np.sin(half), np.cos(half)):
                fh.write(f"{t:.6f} {x:.6f} {y:.6f} 0.000000 0.000000 0.000000 {qz:.9f} {qw:.9f}\n")


def write_scene(scene: Scene, directory: str | Path, stem: str, description: dict) -> dict[str, Path]:
    """Write ``scene`` under ``directory`` as ``stem.log`` (CARMEN text, odometry poses),
    ``stem.truth.npz`` (labels contract; ``params`` holds ``description``) and ``stem.tum``,
    all three or none (``directory`` is created if missing).

    Returns the paths by kind ('log', 'truth', 'poses').
    """
    paths = scene_paths(directory, stem)
    with all_or_nothing(directory):  # the three files appear together or not at all
        write_text_log(scene.log, paths["log"])
        write_labels(paths["truth"], scene.truth, scene.log.stamps, json.dumps(description, sort_keys=True))
        write_tum(paths["poses"], scene.log.stamps, scene.true_poses)
    return paths

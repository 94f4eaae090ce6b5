"""Writing a simulated scene: the log, the true labels and the true laser poses.

The log is the CARMEN text log when the sensor is the text format's (beam i at
``-pi/2 + i pi/n``, :func:`dynslam_jax.io.text.beam_angles`), else a ROS 2 MCAP (LaserScan
keeps angle_min and angle_increment), which every command reads too.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..io.atomic import all_or_nothing
from ..io.labels import write_labels
from ..io.text import beam_angles, write_text_log
from ..io.tum import write_tum
from ..log import LaserLog
from .demo import Scene

__all__ = ["write_scene", "write_ring_scene", "scene_paths", "log_suffix"]


def log_suffix(log: LaserLog) -> str:
    """'.log' if the text format holds the log's beam angles exactly, else '.mcap'."""
    return ".log" if np.array_equal(log.beam_angles_rad, beam_angles(log.n_beams)) else ".mcap"


def scene_paths(directory: str | Path, stem: str, log_ext: str = ".log") -> dict[str, Path]:
    """Where :func:`write_scene` puts the log, the truth labels and the TUM poses."""
    d = Path(directory)
    return {"log": d / f"{stem}{log_ext}", "truth": d / f"{stem}.truth.npz", "poses": d / f"{stem}.tum"}


def write_scene(scene: Scene, directory: str | Path, stem: str, description: dict) -> dict[str, Path]:
    """Write ``scene`` under ``directory`` as ``stem.log`` (CARMEN text, odometry poses; or
    ``stem.mcap`` for a sensor the text log cannot express, see :func:`log_suffix`),
    ``stem.truth.npz`` (labels contract: ``labels`` the instantaneous truth, ``map_labels`` the map
    truth; ``params`` holds ``description``) and ``stem.tum``
    (the true pose of each scan, at the log's stamps), all three or none (``directory`` is
    created if missing).

    Returns the paths by kind ('log', 'truth', 'poses').
    """
    ext = log_suffix(scene.log)
    paths = scene_paths(directory, stem, ext)
    with all_or_nothing(directory):  # the three files appear together or not at all
        if ext == ".log":
            write_text_log(scene.log, paths["log"])
        else:
            from ..io.mcap import write_mcap_log

            write_mcap_log(scene.log, paths["log"], params_json=json.dumps(description, sort_keys=True))
        write_labels(paths["truth"], scene.truth, scene.log.stamps, json.dumps(description, sort_keys=True),
                     map_labels=scene.map_truth)
        write_tum(paths["poses"], scene.log.stamps, scene.true_poses)
    return paths


def write_ring_scene(scene, directory: str | Path, stem: str, description: dict) -> dict[str, Path]:
    """Write a ring-lidar scene (:class:`~dynslam_jax.sim.lidar3d.RingScene`) under
    ``directory`` as ``stem.mcap`` (PointCloud2 on /points, the drifting odometry on /odom) and
    ``stem.truth.npz`` (labels contract: ``point_labels`` the per-point motion truth, each
    cloud's points in order, and ``point_map_labels`` the transient truth, 1 on every object that
    is not a permanent part of the world; ``labels`` and ``map_labels`` the same, one row per
    cloud padded with -1), both or neither. Returns the paths by kind ('log', 'truth')."""
    from .lidar3d import write_ring_scene_mcap

    paths = {k: v for k, v in scene_paths(directory, stem, ".mcap").items() if k != "poses"}
    width = max(len(c) for c in scene.clouds)

    def padded(rows):
        out = np.full((len(scene.clouds), width), -1, np.int8)
        for k, t in enumerate(rows):
            out[k, :len(t)] = t
        return out

    with all_or_nothing(directory):
        write_ring_scene_mcap(scene, paths["log"], poses="odom")
        write_labels(paths["truth"], padded(scene.truth), scene.stamps, json.dumps(description, sort_keys=True),
                     map_labels=padded(scene.transient), point_labels=scene.truth,
                     point_map_labels=scene.transient)
    return paths

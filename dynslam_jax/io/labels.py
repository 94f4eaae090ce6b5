"""The labels file: the contract other tools read.

``.npz`` with ``labels`` int8 (n_scans, n_beams): 0 static, 1 dynamic (moving within its window),
-1 no return; ``map_labels`` int8 (n_scans, n_beams), where the run made them: 0 permanent, 1 not a
permanent part of the world, -1 no return; ``stamps`` float64 (n_scans,); ``params`` a JSON string
of the parameters used; ``poses`` float64 (n_scans, 3), where the run wrote them: the laser poses
(x m, y m, theta rad) of the frame the labels were found in (pictures and maps line up in it).
For a point-cloud log, ``labels`` (and ``map_labels``) are the players' (n_scans, n_players), and
every input point has a label too, ragged: ``point_labels`` int8 (total points,), the points of
each input cloud in their order (-1: a point that was not read -- NaN, or outside the range
limits), and ``point_offsets`` int64 (n_scans + 1,), scan k's points being
``point_labels[point_offsets[k]:point_offsets[k + 1]]``; with map labels, ``point_map_labels`` int8
(total points,) with the same offsets.
A file without ``map_labels``, ``poses`` or point labels (map labels off, 2D, an older version)
reads with None.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from .atomic import atomic_path

__all__ = ["LabelsFile", "write_labels", "read_labels", "STATIC", "DYNAMIC", "NO_RETURN"]

STATIC, DYNAMIC, NO_RETURN = 0, 1, -1


class LabelsFile(NamedTuple):
    labels: np.ndarray  # (n_scans, n_beams) int8
    stamps: np.ndarray  # (n_scans,) float64
    params: dict  # the parameters used
    map_labels: np.ndarray | None = None  # (n_scans, n_beams) int8, or None where the file has none
    poses: np.ndarray | None = None  # (n_scans, 3) float64 laser poses of the labels' frame, or None
    point_labels: list | None = None  # clouds: per scan (m_k,) int8 labels of every input point, or None
    point_map_labels: list | None = None  # clouds: per scan (m_k,) int8 map labels of every input point, or None


def _check_labels(labels: np.ndarray, name: str) -> None:
    if labels.dtype != np.int8 or labels.ndim != 2:
        raise InputError(f"{name} must be int8 (n_scans, n_beams), got {labels.dtype} {labels.shape}")
    if not np.isin(labels, (STATIC, DYNAMIC, NO_RETURN)).all():
        raise InputError(f"{name} must be 0, 1 or -1")


def _flat_labels(rows: list, name: str) -> np.ndarray:
    """Per-scan int8 label arrays as one (total,) array, each value 0, 1 or -1."""
    values = np.concatenate([np.asarray(r, np.int8).ravel() for r in rows]) if rows else np.zeros(0, np.int8)
    if not np.isin(values, (STATIC, DYNAMIC, NO_RETURN)).all():
        raise InputError(f"{name} must be 0, 1 or -1")
    return values


def write_labels(path: str | Path, labels: np.ndarray, stamps: np.ndarray, params_json: str,
                 map_labels: np.ndarray | None = None, poses: np.ndarray | None = None,
                 point_labels: list | None = None, point_map_labels: list | None = None) -> None:
    """Write the labels file atomically (with ``map_labels``, ``poses``, ``point_labels`` and
    ``point_map_labels``, per scan (m_k,) int8 each, where given)."""
    labels = np.asarray(labels)
    _check_labels(labels, "labels")
    extra = {}
    if map_labels is not None:
        map_labels = np.asarray(map_labels)
        _check_labels(map_labels, "map_labels")
        if map_labels.shape != labels.shape:
            raise InputError(f"map_labels {map_labels.shape} and labels {labels.shape} must have one shape")
        extra["map_labels"] = map_labels
    if poses is not None:
        poses = np.asarray(poses, np.float64)
        if poses.shape != (labels.shape[0], 3) or not np.isfinite(poses).all():
            raise InputError(f"poses must be finite (n_scans, 3) = ({labels.shape[0]}, 3), got {poses.shape}")
        extra["poses"] = poses
    if point_labels is not None:
        if len(point_labels) != labels.shape[0]:
            raise InputError(f"point_labels has {len(point_labels)} scans, labels {labels.shape[0]}")
        extra["point_labels"] = _flat_labels(point_labels, "point_labels")
        extra["point_offsets"] = np.concatenate([[0], np.cumsum([np.size(p) for p in point_labels])]).astype(np.int64)
    if point_map_labels is not None:
        if point_labels is None or [np.size(p) for p in point_map_labels] != [np.size(p) for p in point_labels]:
            raise InputError("point_map_labels must have point_labels' sizes, scan by scan")
        extra["point_map_labels"] = _flat_labels(point_map_labels, "point_map_labels")
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(
            tmp,
            labels=labels,
            stamps=np.asarray(stamps, dtype=np.float64),
            params=np.array(params_json),
            **extra,
        )


def _check_values(path: Path, labels: np.ndarray, what: str, expected: str) -> None:
    bad = labels[~np.isin(labels, (STATIC, DYNAMIC, NO_RETURN))]
    if bad.size:
        raise InputError(f"{path}: {what} is {int(bad[0])}; expected {expected}")


def read_labels(path: str | Path) -> LabelsFile:
    """Read a labels file, checking the contract.

    Raises:
      InputError: one line naming the file, if it is missing, not an .npz (empty, truncated,
        garbage), lacks a key, has labels that are not int8 (n_scans, n_beams) in {-1, 0, 1},
        stamps that are not (n_scans,) finite numbers, or params that are not a JSON object.
    """
    path = Path(path)
    expected = "expected an .npz with labels, stamps and params (the labels contract)"
    if not path.exists():
        raise InputError(f"{path}: no such labels file")
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):  # a bare .npy array
                raise InputError(f"{path}: not a labels file; {expected}")
            missing = [k for k in ("labels", "stamps", "params") if k not in data.files]
            if missing:
                raise InputError(f"{path}: not a labels file (no {', '.join(missing)}); {expected}")
            labels, stamps, params = data["labels"], data["stamps"], data["params"]
            map_labels = data["map_labels"] if "map_labels" in data.files else None
            poses = data["poses"] if "poses" in data.files else None
            has = ("point_labels" in data.files, "point_offsets" in data.files)
            if has[0] != has[1]:
                raise InputError(f"{path}: {'point_labels' if has[0] else 'point_offsets'} without "
                                 f"{'point_offsets' if has[0] else 'point_labels'}; {expected}")
            ragged = (data["point_labels"], data["point_offsets"]) if has[0] else None
            point_map = data["point_map_labels"] if "point_map_labels" in data.files else None
    except InputError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, KeyError,
            NotImplementedError, RuntimeError) as err:
        # NotImplementedError: zipfile on a damaged version field; RuntimeError: on a flag bit
        # that says the member is encrypted
        # np.load takes anything that is not a zip or .npy for a pickle and refuses it
        if path.is_dir():
            brief = "a directory"
        elif path.stat().st_size == 0:
            brief = "empty file"
        elif isinstance(err, (ValueError, zipfile.BadZipFile)):
            brief = "not an .npz archive"
        else:
            brief = f"truncated or corrupt: {type(err).__name__}"
        raise InputError(f"{path}: not a labels file ({brief}); {expected}") from None
    if labels.dtype != np.int8 or labels.ndim != 2 or stamps.shape != labels.shape[:1]:
        raise InputError(
            f"{path}: labels must be int8 (n_scans, n_beams) with stamps (n_scans,); found labels "
            f"{labels.dtype} {labels.shape}, stamps {stamps.shape}"
        )
    _check_values(path, labels, "a label", "0 static, 1 dynamic or -1 no return")
    if map_labels is not None:
        if map_labels.dtype != np.int8 or map_labels.shape != labels.shape:
            raise InputError(f"{path}: map_labels must be int8 of the labels' shape {labels.shape}; found "
                             f"{map_labels.dtype} {map_labels.shape}")
        _check_values(path, map_labels, "a map label", "0 permanent, 1 not permanent or -1 no return")
    if poses is not None and (poses.shape != (labels.shape[0], 3) or poses.dtype.kind != "f"
                              or not np.isfinite(poses).all()):
        raise InputError(f"{path}: poses must be finite floats ({labels.shape[0]}, 3); found {poses.dtype} {poses.shape}")
    points = None
    if ragged is not None:
        values, offsets = ragged
        n = labels.shape[0]
        if (values.dtype != np.int8 or values.ndim != 1 or offsets.shape != (n + 1,) or offsets.dtype.kind not in "iu"
                or offsets[0] != 0 or offsets[-1] != len(values) or np.any(np.diff(offsets) < 0)):
            raise InputError(f"{path}: point_labels must be int8 (total,) with point_offsets ({n + 1},) rising from 0 "
                             f"to the total; found {values.dtype} {values.shape} and {offsets.dtype} {offsets.shape}")
        _check_values(path, values, "a point label", "0 static, 1 dynamic or -1 not read")
        points = np.split(values, offsets[1:-1])
    point_maps = None
    if point_map is not None:
        if ragged is None or point_map.dtype != np.int8 or point_map.shape != ragged[0].shape:
            raise InputError(f"{path}: point_map_labels must be int8 of point_labels' shape; found {point_map.dtype} "
                             f"{point_map.shape}")
        _check_values(path, point_map, "a point map label", "0 permanent, 1 not permanent or -1 not read")
        point_maps = np.split(point_map, ragged[1][1:-1])
    if stamps.dtype.kind not in "fiu" or not np.all(np.isfinite(stamps)):
        raise InputError(f"{path}: stamps must be finite numbers")
    try:
        meta = json.loads(str(params))
    except ValueError:
        raise InputError(f"{path}: params is not valid JSON; {expected}") from None
    if not isinstance(meta, dict):
        raise InputError(f"{path}: params must be a JSON object of parameter names and values")
    return LabelsFile(labels, stamps.astype(np.float64), meta, map_labels,
                      None if poses is None else poses.astype(np.float64), points, point_maps)

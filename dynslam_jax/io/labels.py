"""The labels file: the contract other tools read.

``.npz`` with ``labels`` int8 (n_scans, n_beams): 0 static, 1 dynamic, -1 no return;
``stamps`` float64 (n_scans,); ``params`` a JSON string of the parameters used.
"""

from __future__ import annotations

import json
import zipfile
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


def write_labels(path: str | Path, labels: np.ndarray, stamps: np.ndarray, params_json: str) -> None:
    """Write the labels file atomically."""
    labels = np.asarray(labels)
    if labels.dtype != np.int8 or labels.ndim != 2:
        raise ValueError(f"labels must be int8 (n_scans, n_beams), got {labels.dtype} {labels.shape}")
    if not np.isin(labels, (STATIC, DYNAMIC, NO_RETURN)).all():
        raise ValueError("labels must be 0, 1 or -1")
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(
            tmp,
            labels=labels,
            stamps=np.asarray(stamps, dtype=np.float64),
            params=np.array(params_json),
        )


def read_labels(path: str | Path) -> LabelsFile:
    """Read a labels file, checking the contract."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            labels, stamps, params = data["labels"], data["stamps"], str(data["params"])
    except FileNotFoundError:
        raise InputError(f"{path}: no such labels file") from None
    except (KeyError, ValueError, OSError, zipfile.BadZipFile) as err:
        raise InputError(f"{path}: not a labels file (expected .npz with labels, stamps, params): {err}") from None
    if labels.dtype != np.int8 or labels.ndim != 2 or stamps.shape != labels.shape[:1]:
        raise InputError(f"{path}: labels must be int8 (n_scans, n_beams) with stamps (n_scans,)")
    return LabelsFile(labels, stamps, json.loads(params))

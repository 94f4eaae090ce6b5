"""Readers (one per format, chosen by file extension) and writers.

Text logs (``.log``, ``.txt``, ``.clf``) are the CMU robotdata dialect (:mod:`.text`) or CARMEN
(:mod:`.carmen`), told apart by their records; ROS recordings are MCAP (:mod:`.mcap_read`) and
ROS 1/2 bags (:mod:`.rosbag`), read alike by :mod:`.ros_read`.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any, Callable

from ..errors import ConfigError, LogFormatError
from ..log import LaserLog
from .carmen import read_carmen_log, write_carmen_log
from .labels import LabelsFile, read_labels, write_labels
from .mcap_read import open_mcap, read_mcap_log
from .mcap_write import write_mcap_log
from .rosbag import is_bag_directory, open_bag, read_bag_log
from .text import read_text_log, write_text_log

__all__ = [
    "READERS",
    "is_bag_directory",
    "log_suffix",
    "WRITERS",
    "read_log",
    "write_log",
    "read_text_log",
    "write_text_log",
    "read_carmen_log",
    "write_carmen_log",
    "read_mcap_log",
    "write_mcap_log",
    "read_bag_log",
    "RECORDINGS",
    "open_recording",
    "read_labels",
    "write_labels",
    "LabelsFile",
]

#: File extension -> reader. Each reader takes the path and keyword options
#: ``max_range_m`` and ``min_range_m`` (and format-specific ones, e.g. ``scan_topic`` for
#: MCAP) and returns a :class:`LaserLog`.
READERS: dict[str, Callable[..., LaserLog]] = {
    ".log": read_text_log,
    ".txt": read_text_log,
    ".clf": read_text_log,
    ".mcap": read_mcap_log,
    ".bag": read_bag_log,
    ".db3": read_bag_log,
}

#: Extension -> opener of a ROS recording as a :class:`~.ros_read.Source` (a context manager).
RECORDINGS: dict[str, Callable[..., Any]] = {".mcap": open_mcap, ".bag": open_bag, ".db3": open_bag}

#: File extension -> writer ``fn(log, path)`` of a :class:`LaserLog` (``.log``, ``.txt``: the CMU
#: dialect, centimetres; ``.clf``: CARMEN, metres; ``.mcap``: ROS 2).
WRITERS: dict[str, Callable[..., None]] = {
    ".log": write_text_log,
    ".txt": write_text_log,
    ".clf": write_carmen_log,
    ".mcap": write_mcap_log,
}


def log_suffix(path: str | Path) -> str:
    """The format key of ``path`` in :data:`READERS` / :data:`RECORDINGS`: its extension, lower
    case; ``.db3`` (a ROS bag, whichever its storage) for a ROS 2 bag directory."""
    path = Path(path)
    return ".db3" if is_bag_directory(path) else path.suffix.lower()


def _format(path: Path, table: dict) -> Callable:
    fn = table.get(log_suffix(path))
    if fn is None:
        if path.is_dir():
            raise LogFormatError(path, "a directory that is not a ROS 2 bag (no metadata.yaml); expected a log "
                                       f"file ({', '.join(table)}) or a ROS 2 bag directory")
        raise LogFormatError(
            path, f"unknown log format {path.suffix or '(no extension)'!r}; expected one of {', '.join(table)}"
        )
    return fn


def read_log(path: str | Path, *, max_range_m: float = 80.0, min_range_m: float = 0.0, **options: Any) -> LaserLog:
    """Read a log of any supported format, picked by its extension.

    ``options`` are format-specific (ROS recordings -- MCAP, bags: ``scan_topic``,
    ``odom_topic``, ``odom_frame``; text logs: ``scan_topic``, a CARMEN laser record type);
    ones that are None or '' mean "not given" and are dropped, so callers may pass every
    option whatever the format. A given option the format does not take is a ConfigError.
    """
    path = Path(path)
    reader = _format(path, READERS)
    if not path.exists():
        raise LogFormatError(path, "no such file")
    given = {k: v for k, v in options.items() if v not in (None, "")}
    accepted = inspect.signature(reader).parameters
    unknown = sorted(set(given) - set(accepted))
    if unknown:
        raise ConfigError(f"{path}: option {unknown[0]} does not apply to {path.suffix} logs")
    return reader(path, max_range_m=max_range_m, min_range_m=min_range_m, **given)


def open_recording(path: str | Path):
    """A ROS recording (``.mcap``, ``.bag``, ``.db3``) open as a :class:`~.ros_read.Source`,
    for :func:`~.ros_read.read_scans` and :func:`~.ros_read.read_clouds` (a context manager)."""
    path = Path(path)
    opener = _format(path, RECORDINGS)
    if not path.exists():
        raise LogFormatError(path, "no such file")
    return opener(path)


def write_log(log: LaserLog, path: str | Path, **options: Any) -> None:
    """Write ``log`` in the format its extension names (see :data:`WRITERS`)."""
    path = Path(path)
    _format(path, WRITERS)(log, path, **options)

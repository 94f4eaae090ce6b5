"""Readers (one per format, chosen by file extension) and writers."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..errors import LogFormatError
from ..log import LaserLog
from .labels import LabelsFile, read_labels, write_labels
from .text import read_text_log, write_text_log

__all__ = ["READERS", "read_log", "read_text_log", "write_text_log", "read_labels", "write_labels", "LabelsFile"]

#: File extension -> reader. Each reader takes the path and keyword options
#: ``max_range_m`` and ``min_range_m`` and returns a :class:`LaserLog`.
READERS: dict[str, Callable[..., LaserLog]] = {
    ".log": read_text_log,
    ".txt": read_text_log,
    ".clf": read_text_log,
}


def read_log(path: str | Path, *, max_range_m: float = 80.0, min_range_m: float = 0.0) -> LaserLog:
    """Read a log of any supported format, picked by its extension."""
    path = Path(path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise LogFormatError(
            path, f"unknown log format {path.suffix or '(no extension)'!r}; expected one of {', '.join(READERS)}"
        )
    if not path.exists():
        raise LogFormatError(path, "no such file")
    return reader(path, max_range_m=max_range_m, min_range_m=min_range_m)

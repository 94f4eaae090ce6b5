"""Reading text logs, whatever their dialect: the file's text, its first record, numbers of a
record (used by the CMU reader, :mod:`.text`, and the CARMEN reader, :mod:`.carmen`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import LogFormatError

__all__ = ["read_text", "first_record", "parse_floats"]


def parse_floats(path: Path, lineno: int, tokens: list[str], what: str) -> np.ndarray:
    """The tokens of one record as float64; a token that is not a number is a LogFormatError
    naming the file, the line and ``what`` was being read."""
    try:
        return np.array(tokens, dtype=np.float64)
    except ValueError:
        for tok in tokens:
            try:
                float(tok)
            except ValueError:
                raise LogFormatError(
                    path, f"expected numbers in {what}, found {tok[:20]!r}", lineno
                ) from None
        raise  # pragma: no cover - np.array failed for a reason float() accepts


def read_text(path: Path) -> str:
    """The text of a log file; unreadable, non-ASCII or NUL bytes are a LogFormatError."""
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise LogFormatError(path, f"cannot read ({err.strerror or err})") from None
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError as err:
        line = raw.count(b"\n", 0, err.start) + 1
        raise LogFormatError(path, "not a text log (non-ASCII bytes)", line) from None
    if "\x00" in text:
        raise LogFormatError(path, "not a text log (NUL bytes)", text[: text.index("\x00")].count("\n") + 1)
    return text


def first_record(text: str) -> str:
    """The type (first token) of the first record of a text log, '' if it has none."""
    for line in text.splitlines():
        tokens = line.split(None, 1)
        if tokens and not tokens[0].startswith("#"):
            return tokens[0]
    return ""

"""The project's error types.

Every failure a user can cause (a bad file, a bad parameter, a log too short for the
requested window) raises a subclass of :class:`DynslamError`. Its message is one line that
names the file (and line, where there is one) and says what was expected; the CLI prints it
as it is and exits non-zero. Anything else escaping the library is a bug.

The hierarchy::

    DynslamError
      LogFormatError   a log, trajectory or other input file cannot be read (file, line, problem)
      ConfigError      a parameter or configuration file is not acceptable
      InputError       inputs that are well-formed but cannot be processed (a log shorter than
                       the window, labels of the wrong shape, a map that would be too large)
        OutputError    an output cannot be written there (missing or unwritable directory)
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["DynslamError", "LogFormatError", "ConfigError", "InputError", "OutputError", "DynslamWarning"]


class DynslamError(Exception):
    """Base class of every error the library raises on purpose."""


class LogFormatError(DynslamError):
    """A log file could not be read: it names the file, the line (1-based) and the problem."""

    def __init__(self, path: str | Path, message: str, line: int | None = None):
        self.path = str(path)
        self.line = line
        self.problem = message
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class ConfigError(DynslamError, ValueError):
    """A parameter value, an option or a configuration file is not acceptable (also a ValueError)."""


class InputError(DynslamError, ValueError):
    """Inputs that cannot be processed: arrays of the wrong shape or values, a log too short
    (also a ValueError, which such misuse raised before)."""


class OutputError(InputError):
    """An output cannot be written where it was asked for (the directory is missing, is a file,
    or is not writable). Raised before any work is done where the caller checks first."""


class DynslamWarning(UserWarning):
    """Something a user should know that does not stop the work (e.g. records of a log that
    were skipped). One line naming the file; the CLI prints it as ``warning: ...``."""

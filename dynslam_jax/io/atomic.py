"""Outputs appear whole or not at all.

* :func:`atomic_path` -- one file: written under a temporary name beside it, renamed onto it
  when the writer succeeded; after an error or Ctrl-C the temporary is removed and the old
  file (if any) is untouched.
* :func:`all_or_nothing` -- several files (a map's grid, picture and trajectory; a scene's log,
  truth and poses): the renames of every :func:`atomic_path` inside the block wait for its end,
  so either all of them appear or none does.
* :func:`check_writable` -- before a long run, fail at once (:class:`OutputError`) if the
  output could not be written there, rather than after the work is done.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import tempfile
from pathlib import Path
from typing import Iterator

from ..errors import OutputError

__all__ = ["atomic_path", "all_or_nothing", "check_writable"]

# (temporary, final) renames waiting for the end of the innermost all_or_nothing block.
_STAGED: contextvars.ContextVar[list[tuple[Path, Path]] | None] = contextvars.ContextVar("_STAGED", default=None)


def _parent(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _probe_directory(directory: Path, target: Path) -> None:
    """Raise OutputError unless a file can be created in ``directory`` (tried, then removed:
    permission bits say nothing for root or a read-only file system)."""
    if not directory.exists():
        ancestor = directory.parent
        while not ancestor.exists() and ancestor != ancestor.parent:
            ancestor = ancestor.parent
        if ancestor.exists() and not ancestor.is_dir():
            raise OutputError(f"{target}: the output directory cannot exist ({ancestor} is not a directory)")
        raise OutputError(f"{target}: the output directory {directory} does not exist")
    if not directory.is_dir():
        raise OutputError(f"{target}: {directory} is not a directory")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".dynslam-probe.", dir=directory)
    except OSError as err:
        raise OutputError(f"{target}: cannot write in {directory} ({err.strerror or err})") from None
    os.close(fd)
    os.unlink(tmp)


def check_writable(path: str | Path, *, directory: bool = False) -> None:
    """Raise :class:`OutputError` now if ``path`` could not be written later.

    ``directory=False``: ``path`` is a file; its directory must exist and take new files, and
    ``path`` itself must not be a directory. ``directory=True``: ``path`` is an output directory
    that is created if missing; it must be a directory if it exists, else its nearest existing
    ancestor must take new entries. Nothing is left behind.
    """
    path = Path(path)
    if directory:
        if path.exists():
            if not path.is_dir():
                raise OutputError(f"{path}: exists and is not a directory; expected an output directory")
            _probe_directory(path, path)
            return
        ancestor = path.parent
        while not ancestor.exists() and ancestor != ancestor.parent:
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise OutputError(f"{path}: cannot create the output directory ({ancestor} is not a directory)")
        _probe_directory(ancestor, path)
        return
    if path.is_dir():
        raise OutputError(f"{path}: is a directory; expected an output file")
    _probe_directory(_parent(path), path)


@contextlib.contextmanager
def atomic_path(path: str | Path, *, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    If the body raises (an error, Ctrl-C), the temporary file is removed and ``path`` is left
    as it was. ``suffix`` is kept on the temporary name for writers that insist on one (numpy
    appends ``.npz`` otherwise). Inside :func:`all_or_nothing` the rename waits for the end of
    that block.

    Raises:
      OutputError: the directory of ``path`` is missing, not a directory, or not writable.
    """
    path = Path(path)
    parent = _parent(path)
    if not parent.is_dir():
        what = "does not exist" if not parent.exists() else "is not a directory"
        raise OutputError(f"{path}: the output directory {parent} {what}")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}", dir=parent)
    except OSError as err:
        raise OutputError(f"{path}: cannot write there ({err.strerror or err})") from None
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; outputs get the usual mode
    staged = _STAGED.get()
    try:
        yield tmp_path
        if staged is None:
            os.replace(tmp_path, path)
        else:
            staged.append((tmp_path, path))
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def all_or_nothing(directory: str | Path | None = None) -> Iterator[None]:
    """Make the files written with :func:`atomic_path` in the block appear together, at its end.

    If the block raises (an error, Ctrl-C), every temporary is removed and no output appears.
    ``directory``: created (with its parents) on entry if missing, and removed again on
    failure if this call created it and it is still empty. A block nested in another joins
    the outer one.
    """
    if _STAGED.get() is not None:  # nested: the outer block commits
        if directory is not None:
            Path(directory).mkdir(parents=True, exist_ok=True)
        yield
        return
    created: list[Path] = []
    if directory is not None:
        d = Path(directory)
        missing = []
        while not d.exists() and d != d.parent:
            missing.append(d)
            d = d.parent
        try:
            Path(directory).mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise OutputError(f"{directory}: cannot create the output directory ({err.strerror or err})") from None
        created = missing  # deepest first
    staged: list[tuple[Path, Path]] = []
    token = _STAGED.set(staged)
    try:
        try:
            yield
        finally:
            _STAGED.reset(token)
        while staged:
            tmp, path = staged[0]
            os.replace(tmp, path)
            staged.pop(0)
    except BaseException:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        for d in created:
            with contextlib.suppress(OSError):
                d.rmdir()  # only if still empty
        raise

"""CMU/CARMEN "robotdata" text logs (the format of ``../shared/data/``).

One record per line, whitespace separated, centimetres and radians:

* ``O x y theta ts`` -- robot odometry pose (validated, not otherwise used: every ``L`` line
  carries the poses it needs).
* ``L x y theta xl yl thetal r1 ... rN ts`` -- robot pose, laser pose, N ranges, time.

Beam ``i`` (0-based) points at ``thetal - pi/2 + i * pi / N`` (right to left; one degree apart
for N = 180). Blank lines and lines starting with ``#`` are skipped. Centimetres become metres
here, once; nothing downstream sees centimetres.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import LogFormatError
from ..log import LaserLog

__all__ = ["read_text_log", "write_text_log", "beam_angles"]

CM = 0.01  # metres per centimetre
#: Largest accepted magnitude of a range or a pose coordinate (centimetres: 10,000 km) or angle
#: (radians). Larger values are corrupt data; past float32's range they would become
#: infinities downstream.
MAX_ABS_CM = 1e9


def beam_angles(n_beams: int) -> np.ndarray:
    """(n_beams,) beam directions in the laser frame: a half circle, right to left, radians."""
    return -math.pi / 2 + np.arange(n_beams, dtype=np.float64) * (math.pi / n_beams)


def _floats(path: Path, lineno: int, tokens: list[str], what: str) -> np.ndarray:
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


def read_text_log(
    path: str | Path, *, max_range_m: float = 80.0, min_range_m: float = 0.0
) -> LaserLog:
    """Read a CARMEN text log.

    Args:
      path: the file.
      max_range_m: ranges at or above this are no return (the sensors report 80.00-81.91 m).
      min_range_m: ranges at or below this are no return.

    Returns:
      The :class:`~dynslam_jax.LaserLog` of its ``L`` records.

    Raises:
      LogFormatError: naming the file, the line and what was expected, for an unreadable or
        non-text file, an unknown record, a wrong field count, a non-number, a NaN/inf value,
        a negative range, a range, pose coordinate or angle beyond ``MAX_ABS_CM`` (corrupt), a beam
        count that changes, a time that does not increase (duplicate or decreasing stamps),
        or no ``L`` record at all. A last line cut inside its final time stamp still reads as
        a valid (shorter) number and cannot be told apart; every other cut loses fields and
        is reported.
    """
    path = Path(path)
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

    n_beams: int | None = None
    scans: list[np.ndarray] = []
    last_stamp = -math.inf
    last_line = 0
    for lineno, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        kind = tokens[0]
        if kind == "O":
            if len(tokens) != 5:
                raise LogFormatError(
                    path, f"an O record has 5 fields (O x y theta ts), found {len(tokens)}", lineno
                )
            values = _floats(path, lineno, tokens[1:], "the O record")
            if not np.all(np.isfinite(values)):
                raise LogFormatError(path, "the O record has a NaN or infinite value", lineno)
            continue
        if kind != "L":
            raise LogFormatError(
                path, f"expected a record starting with L or O, found {kind[:20]!r}", lineno
            )
        if n_beams is None:
            n_beams = len(tokens) - 8
            if n_beams < 1:
                raise LogFormatError(
                    path,
                    f"an L record has 8 + n_beams fields (L x y theta xl yl thetal r1..rN ts), "
                    f"found {len(tokens)}",
                    lineno,
                )
        elif len(tokens) != n_beams + 8:
            raise LogFormatError(
                path,
                f"an L record has {n_beams + 8} fields here ({n_beams} beams, as on the first "
                f"L record), found {len(tokens)}",
                lineno,
            )
        values = _floats(path, lineno, tokens[1:], "the L record")
        if not np.all(np.isfinite(values)):
            col = int(np.argmin(np.isfinite(values))) + 2
            raise LogFormatError(
                path, f"field {col} of the L record is NaN or infinite; expected a finite number", lineno
            )
        big = np.abs(values[:-1]) > MAX_ABS_CM
        if np.any(big):
            k = int(np.argmax(big))
            what = f"range {k - 5}" if k >= 6 else f"pose field {k + 2}"
            unit = "rad" if k in (2, 5) else "cm"
            raise LogFormatError(
                path, f"{what} is {values[k]:g} {unit}; expected a magnitude below {MAX_ABS_CM:g} (corrupt value)", lineno
            )
        ranges = values[6:-1]
        if np.any(ranges < 0):
            beam = int(np.argmax(ranges < 0)) + 1
            raise LogFormatError(
                path, f"range {beam} is negative ({ranges[beam - 1]:g} cm); expected >= 0", lineno
            )
        stamp = values[-1]
        if stamp <= last_stamp:
            raise LogFormatError(
                path,
                f"time {stamp:g} does not increase (previous L record, line {last_line}, "
                f"has {last_stamp:g})",
                lineno,
            )
        last_stamp, last_line = stamp, lineno
        scans.append(values)

    if not scans:
        raise LogFormatError(path, "no laser scans (no L records)")
    table = np.stack(scans)
    ranges_m = (table[:, 6:-1] * CM).astype(np.float32)
    valid = (ranges_m > min_range_m) & (ranges_m < max_range_m)
    poses = table[:, 3:6].copy()
    poses[:, :2] *= CM
    return LaserLog(
        ranges_m=ranges_m,
        valid=valid,
        beam_angles_rad=beam_angles(ranges_m.shape[1]),
        laser_poses=poses,
        stamps=table[:, -1].copy(),
        source=str(path),
    )


def write_text_log(log: LaserLog, path: str | Path, *, no_return_cm: float = 8183.0) -> None:
    """Write ``log`` as a CARMEN text log (centimetres); the robot pose is the laser pose.

    Beams that are not valid are written as ``no_return_cm``. The file is written whole or not
    at all.
    """
    from .atomic import atomic_path

    poses = log.laser_poses.copy()
    poses[:, :2] /= CM
    ranges_cm = np.where(log.valid, log.ranges_m.astype(np.float64) / CM, no_return_cm)
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            for k in range(log.n_scans):
                pose = " ".join(f"{v:.9f}" for v in poses[k])
                rng = " ".join(f"{v:.4f}" for v in ranges_cm[k])
                fh.write(f"L {pose} {pose} {rng} {log.stamps[k]:.6f}\n")

"""Text laser logs: the CMU "robotdata" dialect here, CARMEN logs in :mod:`.carmen`.

:func:`read_text_log` reads either, told apart by the first record: ``L`` or ``O`` is the CMU
dialect (the format of the real logs in the data directory), anything else a CARMEN log
(``PARAM``, ``ODOM``, ``FLASER``, ``ROBOTLASER1``, ...; metres).

The CMU dialect: one record per line, whitespace separated, centimetres and radians:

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
from .carmen import read_carmen_log
from .textfile import first_record, parse_floats, read_text

__all__ = ["read_text_log", "read_cmu_log", "write_text_log", "beam_angles", "CMU_RECORDS"]

#: The record types of the CMU dialect.
CMU_RECORDS = ("L", "O")

CM = 0.01  # metres per centimetre
#: Largest accepted magnitude of a range or a pose coordinate (centimetres: 10,000 km) or angle
#: (radians). Larger values are corrupt data; past float32's range they would become
#: infinities downstream.
MAX_ABS_CM = 1e9


def beam_angles(n_beams: int) -> np.ndarray:
    """(n_beams,) beam directions in the laser frame: a half circle, right to left, radians."""
    return -math.pi / 2 + np.arange(n_beams, dtype=np.float64) * (math.pi / n_beams)


def read_text_log(
    path: str | Path, *, max_range_m: float = 80.0, min_range_m: float = 0.0, scan_topic: str = ""
) -> LaserLog:
    """Read a text laser log: the CMU dialect (:func:`read_cmu_log`) if its first record is
    ``L`` or ``O``, else a CARMEN log (:func:`~.carmen.read_carmen_log`).

    Args:
      path: the file.
      max_range_m: ranges at or above this are no return (the sensors report 80.00-81.91 m).
      min_range_m: ranges at or below this are no return.
      scan_topic: the laser's record type ('' : the only one; CARMEN logs may hold several:
        FLASER, RLASER, RAWLASER1..4, ROBOTLASER1..2; a CMU log has only L).
    """
    path = Path(path)
    text = read_text(path)
    if first_record(text) in ("",) + CMU_RECORDS:
        if scan_topic not in ("", "L"):
            raise LogFormatError(path, f"no laser record type {scan_topic!r}; this CMU robotdata log has L records")
        return read_cmu_log(path, max_range_m=max_range_m, min_range_m=min_range_m, text=text)
    return read_carmen_log(path, max_range_m=max_range_m, min_range_m=min_range_m, scan_topic=scan_topic, text=text)


def read_cmu_log(
    path: str | Path, *, max_range_m: float = 80.0, min_range_m: float = 0.0, text: str | None = None
) -> LaserLog:
    """Read a CMU robotdata text log (``L`` and ``O`` records, centimetres).

    Args:
      path: the file.
      max_range_m: ranges at or above this are no return (the sensors report 80.00-81.91 m).
      min_range_m: ranges at or below this are no return.
      text: the file's text, if already read.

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
    text = read_text(path) if text is None else text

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
            values = parse_floats(path, lineno, tokens[1:], "the O record")
            if not np.all(np.isfinite(values)):
                raise LogFormatError(path, "the O record has a NaN or infinite value", lineno)
            continue
        if kind != "L":
            raise LogFormatError(
                path, f"expected a record starting with L or O (a CMU robotdata log), found {kind[:20]!r}", lineno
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
        values = parse_floats(path, lineno, tokens[1:], "the L record")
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


#: Beam angles may differ from the CMU geometry by this much (rad) and still be written as it
#: (a LaserScan holds its angles as float32).
GEOMETRY_TOL = 1e-6


def write_text_log(log: LaserLog, path: str | Path, *, no_return_cm: float = 8183.0) -> None:
    """Write ``log`` as a CMU robotdata text log (centimetres); the robot pose is the laser pose.

    Beams that are not valid are written as ``no_return_cm``. The file is written whole or not
    at all.

    Raises:
      InputError: the log's beams are not the dialect's half circle (N beams from -pi/2 by
        pi/N), which its records cannot describe; a ``.clf`` (CARMEN) keeps any geometry.
    """
    from ..errors import InputError
    from .atomic import atomic_path

    expected = beam_angles(log.n_beams)
    if np.max(np.abs(log.beam_angles_rad - expected)) > GEOMETRY_TOL:
        a = log.beam_angles_rad
        raise InputError(
            f"{path}: the CMU robotdata format holds {log.n_beams} beams from -90 deg by {180 / log.n_beams:.4g} deg only; "
            f"{log.source} has {log.n_beams} from {math.degrees(a[0]):.4g} deg by "
            f"{math.degrees(a[1] - a[0]) if log.n_beams > 1 else 0:.4g} deg; write a .clf (CARMEN) log instead"
        )

    poses = log.laser_poses.copy()
    poses[:, :2] /= CM
    ranges_cm = np.where(log.valid, log.ranges_m.astype(np.float64) / CM, no_return_cm)
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            for k in range(log.n_scans):
                pose = " ".join(f"{v:.9f}" for v in poses[k])
                rng = " ".join(f"{v:.4f}" for v in ranges_cm[k])
                fh.write(f"L {pose} {pose} {rng} {log.stamps[k]:.6f}\n")

"""CARMEN logs (``.clf``, ``.log``): the format of the public 2D laser datasets (Intel Research
Lab, FR079, MIT CSAIL, ACES, ...). Metres and radians; one message per line, each ending in
``ipc_timestamp ipc_hostname logger_timestamp``:

* ``PARAM name value`` -- parameters; ``robot_frontlaser_offset``, ``_side_offset`` and
  ``_angular_offset`` (and ``rearlaser``) place a RAWLASER on the robot.
* ``ODOM x y theta tv rv accel`` -- the robot's odometry pose.
* ``FLASER`` / ``RLASER`` ``num_readings r1..rn x y theta odom_x odom_y odom_theta`` -- the
  front / rear laser: ``x y theta`` is the laser's pose, ``odom_*`` the robot's. No geometry is
  recorded: the beams span 180 degrees from -90 degrees, every pi/(n - 1) for an odd n (181,
  361: both ends included) and every pi/n for an even n (180, 360), as GMapping reads them.
* ``RAWLASER1..4 laser_type start_angle field_of_view angular_resolution maximum_range accuracy
  remission_mode num_readings r1..rn num_remissions rem1..remm`` -- a laser without a pose: its
  poses are the ODOM poses interpolated at its time stamps (constant twist), composed with the
  laser's PARAM offsets (RAWLASER1 the front laser, RAWLASER2 the rear one; none: on the
  robot's origin). Scans outside the ODOM records' time span are left out.
* ``ROBOTLASER1..2 laser_type start_angle field_of_view angular_resolution maximum_range
  accuracy remission_mode num_readings r1..rn num_remissions rem1..remm laser_x laser_y
  laser_theta robot_x robot_y robot_theta laser_tv laser_rv forward_safety_dist
  side_safety_dist turn_axis`` -- a laser with its pose.

Beam ``i`` of a RAWLASER/ROBOTLASER points at ``start_angle + i * angular_resolution``; a range
at or above its ``maximum_range`` is no return. The laser is chosen by its record type
(``scan_topic``; '' : the only one present). Other record types (SYNC, TRUEPOS, NMEA, ...) are
skipped with one warning that counts them. Time stamps are the ``ipc_timestamp``s, or the
``logger_timestamp``s where only those increase.

:func:`write_carmen_log` writes ODOM and FLASER records (ROBOTLASER1 for a geometry FLASER
cannot hold), which this reader reads back to the same log.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

from .. import se2
from ..errors import DynslamWarning, InputError, LogFormatError
from ..log import LaserLog
from .textfile import parse_floats, read_text

__all__ = ["read_carmen_log", "write_carmen_log", "flaser_angles", "LASER_RECORDS", "CARMEN_RECORDS"]

_OLD = ("FLASER", "RLASER")
_RAW = tuple(f"RAWLASER{i}" for i in range(1, 5))
_ROBOT = ("ROBOTLASER1", "ROBOTLASER2")
#: The laser record types read.
LASER_RECORDS = _OLD + _RAW + _ROBOT
#: Every record type read (others are skipped with a warning).
CARMEN_RECORDS = ("PARAM", "ODOM") + LASER_RECORDS
#: The PARAM prefix of the laser a RAWLASER record comes from (its mount on the robot).
_MOUNT = {"RAWLASER1": "robot_frontlaser", "RAWLASER2": "robot_rearlaser"}
_TAIL = "ipc_timestamp ipc_hostname logger_timestamp"
_LAYOUT = {
    "ODOM": f"ODOM x y theta tv rv accel {_TAIL}",
    "FLASER": f"FLASER num_readings r1..rn x y theta odom_x odom_y odom_theta {_TAIL}",
    "RAWLASER": "RAWLASERn laser_type start_angle field_of_view angular_resolution maximum_range accuracy "
                f"remission_mode num_readings r1..rn num_remissions rem1..remm {_TAIL}",
    "ROBOTLASER": "ROBOTLASERn laser_type start_angle field_of_view angular_resolution maximum_range accuracy "
                  "remission_mode num_readings r1..rn num_remissions rem1..remm laser_x laser_y laser_theta "
                  f"robot_x robot_y robot_theta laser_tv laser_rv forward_safety_dist side_safety_dist turn_axis {_TAIL}",
}
MAX_ABS = 1e7  # metres or radians: larger values are corrupt data


def flaser_angles(n: int) -> np.ndarray:
    """(n,) beam directions of a FLASER/RLASER record of n readings, radians: 180 degrees from
    -90 degrees, both ends included for an odd n (pi/(n - 1) apart), the last end left out for
    an even n (pi/n apart: the CMU dialect's geometry)."""
    step = math.pi / (n - 1) if n % 2 == 1 and n > 1 else math.pi / n
    return -math.pi / 2 + np.arange(n, dtype=np.float64) * step


def _layout(kind: str) -> str:
    """The field layout of a record type, for messages."""
    for family, key, name in ((_OLD, "FLASER", "FLASER"), (_RAW, "RAWLASER", "RAWLASERn"), (_ROBOT, "ROBOTLASER", "ROBOTLASERn")):
        if kind in family:
            return _LAYOUT[key].replace(name, kind, 1)
    return _LAYOUT[kind]


class _Scans:
    """The records of the chosen laser, as parsed."""

    def __init__(self):
        self.lines: list[int] = []
        self.ranges: list[np.ndarray] = []
        self.max_range: list[float] = []
        self.poses: list[np.ndarray | None] = []
        self.stamps: list[tuple[float, float]] = []  # (ipc, logger)
        self.geometry: tuple[int, float, float] | None = None  # (n, start, resolution)


def _count(path: Path, lineno: int, token: str, what: str) -> int:
    try:
        value = float(token)
    except ValueError:
        raise LogFormatError(path, f"expected the number of {what}, found {token[:20]!r}", lineno) from None
    if not value.is_integer() or not 0 <= value <= 100_000:
        raise LogFormatError(path, f"the number of {what} is {token[:20]}; expected a whole number from 0 to 100000", lineno)
    return int(value)


def _check_fields(path: Path, lineno: int, kind: str, tokens: list[str], expected: int) -> None:
    if len(tokens) != expected:
        raise LogFormatError(
            path, f"{kind} records have {expected} fields here ({_layout(kind)}), found {len(tokens)}", lineno
        )


def _numbers(path: Path, lineno: int, kind: str, tokens: list[str]) -> np.ndarray:
    values = parse_floats(path, lineno, tokens, f"the {kind} record")
    bad = ~np.isfinite(values) | (np.abs(values) > MAX_ABS)
    if bad.any():
        raise LogFormatError(
            path, f"the {kind} record has a NaN, infinite or out-of-range value ({tokens[int(np.argmax(bad))][:20]}); "
            "expected finite numbers", lineno
        )
    return values


def _stamps(path: Path, lineno: int, kind: str, tokens: list[str]) -> tuple[float, float]:
    """(ipc, logger) time stamps of a record's last three fields (the hostname between)."""
    ipc, logger = _numbers(path, lineno, kind, [tokens[-3], tokens[-1]])
    return float(ipc), float(logger)


def _parse_laser(path: Path, lineno: int, kind: str, tokens: list[str], scans: _Scans) -> None:
    if kind in _OLD:
        if len(tokens) < 2:
            _check_fields(path, lineno, kind, tokens, 11)
        n = _count(path, lineno, tokens[1], "readings")
        _check_fields(path, lineno, kind, tokens, n + 11)
        values = _numbers(path, lineno, kind, tokens[2 : n + 8])
        ranges, pose = values[:n], values[n : n + 3]
        geometry, max_range = (n, -math.pi / 2, math.nan), math.inf
    else:
        if len(tokens) < 10:
            _check_fields(path, lineno, kind, tokens, 13 if kind in _RAW else 24)
        n = _count(path, lineno, tokens[8], "readings")
        m = _count(path, lineno, tokens[9 + n], "remissions") if len(tokens) > 9 + n else 0
        expected = (13 if kind in _RAW else 24) + n + m
        _check_fields(path, lineno, kind, tokens, expected)
        head = _numbers(path, lineno, kind, tokens[2:6])  # start, fov, resolution, max range
        ranges = _numbers(path, lineno, kind, tokens[9 : 9 + n])
        if kind in _ROBOT:
            pose = _numbers(path, lineno, kind, tokens[10 + n + m : 13 + n + m])
        else:
            pose = None
        if not head[2] > 0 and n > 1:
            raise LogFormatError(path, f"angular_resolution is {tokens[4]}; expected a positive angle (radians)", lineno)
        geometry, max_range = (n, float(head[0]), float(head[2])), float(head[3])
    if n == 0:
        raise LogFormatError(path, f"this {kind} record has no readings; expected at least one", lineno)
    if np.any(ranges < 0):
        beam = int(np.argmax(ranges < 0)) + 1
        raise LogFormatError(path, f"range {beam} is negative ({ranges[beam - 1]:g} m); expected >= 0", lineno)
    if scans.geometry is None:
        scans.geometry = geometry
    elif geometry[0] != scans.geometry[0] or (kind not in _OLD and (
            abs(geometry[1] - scans.geometry[1]) > 1e-9 or abs(geometry[2] - scans.geometry[2]) > 1e-12)):
        g0 = scans.geometry
        raise LogFormatError(
            path, f"this {kind} record has {geometry[0]} readings from {geometry[1]:g} rad by {geometry[2]:g} rad, "
            f"the first (line {scans.lines[0]}) {g0[0]} from {g0[1]:g} by {g0[2]:g}; expected every scan alike", lineno
        )
    scans.lines.append(lineno)
    scans.ranges.append(ranges)
    scans.max_range.append(max_range)
    scans.poses.append(pose)
    scans.stamps.append(_stamps(path, lineno, kind, tokens))


def _clock(path: Path, stamps: np.ndarray, lines: list[int], kind: str) -> int:
    """Which column of the (n, 2) (ipc, logger) stamps to use: ipc where it strictly increases,
    else logger where that does; else an error at the first record whose ipc stamp does not."""
    for col in (0, 1):
        if np.all(np.diff(stamps[:, col]) > 0):
            return col
    k = int(np.argmax(np.diff(stamps[:, 0]) <= 0)) + 1
    raise LogFormatError(
        path, f"time {stamps[k, 0]:.6f} of this {kind} record does not increase (line {lines[k - 1]} has "
        f"{stamps[k - 1, 0]:.6f}; the logger stamps do not increase either)", lines[k]
    )


def read_carmen_log(
    path: str | Path,
    *,
    max_range_m: float = 80.0,
    min_range_m: float = 0.0,
    scan_topic: str = "",
    text: str | None = None,
) -> LaserLog:
    """Read a CARMEN log (see the module doc).

    Args:
      path: the file.
      max_range_m, min_range_m: ranges at or beyond these are no return (besides a RAWLASER's
        or ROBOTLASER's own maximum_range).
      scan_topic: the laser's record type (FLASER, RLASER, RAWLASER1..4, ROBOTLASER1..2; '' :
        the only one in the log).
      text: the file's text, if already read.

    Raises:
      LogFormatError: naming the file and line: a laser record of the wrong field count (the
        message gives the layout), a non-number, NaN or infinite value, a negative range, a
        beam count or geometry that changes, time stamps that do not increase; no laser
        record, several laser types and none chosen, or a RAWLASER without ODOM records
        around its stamps.
    """
    path = Path(path)
    text = read_text(path) if text is None else text
    if scan_topic and scan_topic not in LASER_RECORDS:
        raise LogFormatError(path, f"no laser record type {scan_topic!r}; expected one of {', '.join(LASER_RECORDS)}")
    counts: Counter[str] = Counter()
    lines = text.splitlines()
    for line in lines:
        tokens = line.split(None, 1)
        if tokens and not tokens[0].startswith("#"):
            counts[tokens[0]] += 1
    lasers = {k: counts[k] for k in LASER_RECORDS if counts[k]}
    present = ", ".join(f"{k} ({v})" for k, v in lasers.items()) or "none"
    if scan_topic:
        if scan_topic not in lasers:
            raise LogFormatError(path, f"no {scan_topic} records; the log's laser records: {present}")
        kind = scan_topic
    elif len(lasers) > 1:
        raise LogFormatError(path, f"several laser record types ({present}); choose one with --laser (or --scan-topic)")
    elif not lasers:
        found = ", ".join(f"{k} ({v})" for k, v in counts.most_common(5)) or "no records"
        raise LogFormatError(path, f"no laser scans (no {', '.join(LASER_RECORDS)} records); the log has {found}")
    else:
        kind = next(iter(lasers))

    params: dict[str, tuple[str, int]] = {}  # name -> (value, line)
    odom: list[np.ndarray] = []
    odom_stamps: list[tuple[float, float]] = []
    scans = _Scans()
    for lineno, line in enumerate(lines, start=1):
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        rec = tokens[0]
        if rec == kind:
            _parse_laser(path, lineno, kind, tokens, scans)
        elif rec == "ODOM":
            _check_fields(path, lineno, "ODOM", tokens, 10)
            odom.append(_numbers(path, lineno, "ODOM", tokens[1:4]))
            odom_stamps.append(_stamps(path, lineno, "ODOM", tokens))
        elif rec == "PARAM" and len(tokens) >= 3:
            params[tokens[1]] = (tokens[2], lineno)
    unknown = {k: v for k, v in counts.items() if k not in CARMEN_RECORDS}
    if unknown:
        what = ", ".join(f"{k} ({v})" for k, v in sorted(unknown.items(), key=lambda kv: -kv[1]))
        warnings.warn(DynslamWarning(
            f"{path}: skipped {sum(unknown.values())} records of types this reader does not use: {what}"), stacklevel=2)

    n, start, res = scans.geometry
    angles = flaser_angles(n) if kind in _OLD else start + np.arange(n, dtype=np.float64) * res
    stamps_2 = np.asarray(scans.stamps)
    table = np.stack(scans.ranges)
    max_ranges = np.asarray(scans.max_range)[:, None]
    if kind in _RAW:
        stamps, poses, keep = _interpolated_poses(path, kind, stamps_2, scans.lines, odom, odom_stamps, params)
        table = table[keep]
        max_ranges = max_ranges[keep]
    else:
        stamps = stamps_2[:, _clock(path, stamps_2, scans.lines, kind)].copy()
        poses = np.stack(scans.poses)
    ranges_m = table.astype(np.float32)
    valid = (table > min_range_m) & (table < max_range_m) & (table < max_ranges)
    return LaserLog(ranges_m=ranges_m, valid=valid, beam_angles_rad=angles, laser_poses=poses,
                    stamps=stamps, source=str(path))


def _mount(path: Path, params: dict[str, tuple[str, int]], kind: str) -> np.ndarray:
    """(3,) laser pose on the robot (x forward, y left, theta) from the PARAM offsets."""
    prefix = _MOUNT.get(kind)
    out = np.zeros(3)
    for k, suffix in enumerate(("_offset", "_side_offset", "_angular_offset")):
        if prefix is None or prefix + suffix not in params:
            continue
        text, lineno = params[prefix + suffix]
        try:
            out[k] = float(text)
        except ValueError:
            out[k] = math.nan
        if not (math.isfinite(out[k]) and abs(out[k]) <= MAX_ABS):
            raise LogFormatError(path, f"PARAM {prefix + suffix} is {text[:20]!r}; expected a finite number "
                                 "(metres or radians)", lineno)
    return out


def _interpolated_poses(path, kind, stamps_2, lines, odom, odom_stamps, params):
    """(stamps, laser poses, kept scans) of RAWLASER scans: ODOM interpolated at their stamps."""
    if not odom:
        raise LogFormatError(path, f"{kind} records carry no pose and the log has no ODOM records to interpolate")
    col = _clock(path, stamps_2, lines, kind)  # the ODOM records' stamps on the same clock
    stamps = stamps_2[:, col].copy()
    ot = np.asarray(odom_stamps)[:, col]
    order = np.argsort(ot, kind="stable")
    ot, op = ot[order], np.stack(odom)[order]
    last = np.append(ot[1:] > ot[:-1], True)  # repeated stamps: the last record wins
    ot, op = ot[last], op[last]
    keep = (stamps >= ot[0]) & (stamps <= ot[-1])
    if not keep.any():
        raise LogFormatError(
            path, f"no {kind} scan lies within the ODOM records' time span [{ot[0]:.3f}, {ot[-1]:.3f}] s "
            f"(scans from {stamps.min():.3f} to {stamps.max():.3f} s)"
        )
    robot = se2.interpolate(ot, op, stamps[keep]) if len(ot) > 1 else np.repeat(op, keep.sum(), axis=0)
    poses = se2.compose(robot, np.broadcast_to(_mount(path, params, kind), robot.shape))
    return stamps[keep], poses, keep


def _fmt(values, spec: str) -> str:
    return " ".join(format(float(v), spec) for v in values)


def write_carmen_log(log: LaserLog, path: str | Path, *, no_return_m: float = 81.83) -> None:
    """Write ``log`` as a CARMEN log: for each scan an ODOM record and a FLASER record (the
    laser pose as the robot's pose), or a ROBOTLASER1 record when the beams are not the
    FLASER geometry (:func:`flaser_angles`). Beams that are not valid are written as
    ``no_return_m`` (or above the largest valid range; a ROBOTLASER1's maximum_range).
    Numbers are written so that :func:`read_carmen_log` reads back the same log. Written
    whole or not at all.

    Raises:
      InputError: the beam angles are not evenly spaced and ascending (no CARMEN record holds
        them).
    """
    from .atomic import atomic_path

    angles = np.asarray(log.beam_angles_rad, np.float64)
    n = log.n_beams
    flaser = np.max(np.abs(angles - flaser_angles(n))) <= 1e-6
    res = float((angles[-1] - angles[0]) / (n - 1)) if n > 1 else 0.0
    if not flaser and n > 1 and (res <= 0 or np.max(np.abs(angles - (angles[0] + np.arange(n) * res))) > 1e-6):
        raise InputError(f"{path}: the beam angles of {log.source} are not evenly spaced and ascending; "
                         "a CARMEN record cannot hold them")
    valid_max = float(log.ranges_m[log.valid].max()) if log.valid.any() else 0.0
    sentinel = max(no_return_m, math.floor(valid_max) + 1.0)
    ranges = np.where(log.valid, log.ranges_m, np.float32(sentinel))
    kind = "FLASER" if flaser else "ROBOTLASER1"
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        fh.write("# CARMEN log written by dynslam-jax: metres, radians\n")
        fh.write(f"# {_LAYOUT['ODOM']}\n# {_layout(kind)}\n")
        fh.write("PARAM robot_frontlaser_offset 0.0 nohost 0\n")
        for k in range(log.n_scans):
            pose = _fmt(log.laser_poses[k], ".17g")
            stamp = format(float(log.stamps[k]), ".17g")
            tail = f"{stamp} nohost {stamp}"
            fh.write(f"ODOM {pose} 0 0 0 {tail}\n")
            rng = _fmt(ranges[k], ".9g")  # 9 digits: float32 exactly
            if flaser:
                fh.write(f"FLASER {n} {rng} {pose} {pose} {tail}\n")
            else:
                head = _fmt([angles[0], res * (n - 1), res, sentinel], ".17g")
                fh.write(f"ROBOTLASER1 0 {head} 0 0 {n} {rng} 0 {pose} {pose} 0 0 0 0 0 {tail}\n")

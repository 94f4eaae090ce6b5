"""Reading ROS recordings, whatever the container: topic selection, odometry, scans and clouds.

The MCAP reader (:mod:`.mcap_read`) and the rosbag reader (:mod:`.rosbag`) each open their
container as a :class:`Source` -- what topics it holds and its decoded messages in log-time
order -- and everything else is here, once, so both read the same way and fail with the same
messages:

* ``sensor_msgs/msg/LaserScan`` scans become a :class:`~dynslam_jax.LaserLog`; a range that is
  NaN, infinite or outside the scan's ``[range_min, range_max]`` (or the caller's
  ``(min_range_m, max_range_m)``) is no return. Beam ``i`` points at
  ``angle_min + i * angle_increment`` (the source may know these angles more exactly than the
  message's float32 fields, see :meth:`Source.exact_geometry`).
* ``sensor_msgs/msg/PointCloud2`` clouds (x, y, z fields) become :class:`CloudMessages`: the
  finite points of each cloud and, where the recording has odometry, the sensor poses. Poses
  for clouds without odometry (KISS-ICP) and the downsampling to players are not reading: see
  :func:`dynslam_jax.clouds.cloud_log`.
* Odometry comes from a ``nav_msgs/msg/Odometry`` topic (the pose of its child frame, plus the
  static child -> sensor transform from ``/tf_static``) or from ``/tf`` (the chain of
  transforms from the sensor frame up to the odometry frame). It is interpolated at each scan's
  header stamp: constant-twist SE(2) interpolation for laser scans, linear + slerp for clouds.
  Scans outside the odometry's time span are left out.
* Topics are given by name or guessed when the file has exactly one candidate; otherwise the
  error lists the candidates.

Every problem (a missing topic, a message type that is not supported, no scans) is a
:class:`~dynslam_jax.LogFormatError` with a one-line message.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..errors import LogFormatError
from ..log import CloudLog, LaserLog
from .ros2_msgs import POINTFIELD_DTYPES
from .ros_odometry import check_finite_poses, in_span, load_odometry, sorted_unique
from .ros_source import (LASER_SCAN, NS, ODOMETRY, POINT_CLOUD2, TF_MESSAGE, TF_TYPES, Catalog, Source, brief, frame_name,
                         header_stamp, message_fields, pick_topic, recording_kind)

__all__ = [
    "Catalog",
    "Source",
    "ScanRead",
    "CloudRead",
    "CloudMessages",
    "pick_topic",
    "recording_kind",
    "read_scans",
    "read_clouds",
    "cloud_xyz",
    "brief",
    "LASER_SCAN",
    "ODOMETRY",
    "TF_MESSAGE",
    "TF_TYPES",
    "POINT_CLOUD2",
    "NS",
]


# ------------------------------------------------------------------------------ laser scans


@dataclasses.dataclass(frozen=True)
class ScanRead:
    """A laser log read from a recording, with what a labelled copy needs."""

    log: LaserLog
    topic: str
    ordinals: np.ndarray  # (n_scans,) index of each scan among the topic's messages (log-time order)


#: The exact angles a file records must agree with its messages' float32 geometry this well (rad).
EXACT_ANGLE_TOL = 1e-5


def _beam_angles(src: Source, topic: str, n: int, a0: float, da: float) -> np.ndarray:
    """(n,) float64 beam angles: the source's exact angles where it has ones that agree with
    the message's float32 start and increment, else those fields themselves."""
    angles = np.float64(a0) + np.arange(n) * np.float64(da)
    exact = src.exact_geometry(topic)
    if exact is not None and exact.shape == (n,) and np.all(np.abs(exact - angles) <= EXACT_ANGLE_TOL):
        return exact
    return angles


def read_scans(
    src: Source,
    *,
    max_range_m: float = 80.0,
    min_range_m: float = 0.0,
    scan_topic: str = "",
    odom_topic: str = "",
    odom_frame: str = "",
) -> ScanRead:
    """The LaserScan scans of an open recording with their odometry (see the module doc).

    Args:
      src: the open recording.
      max_range_m, min_range_m: ranges at or beyond these are no return, on top of each scan's
        own ``[range_min, range_max]``.
      scan_topic: the LaserScan topic ('' : the only one).
      odom_topic: an Odometry topic or a tf topic such as '/tf' ('' : the only Odometry
        topic, else '/tf').
      odom_frame: the tf frame the poses are expressed in ('' : 'odom' if the chain passes it,
        else the root of the sensor's tf tree).
    """
    path = src.path
    topic = pick_topic(src, scan_topic, (LASER_SCAN,), "scan-topic")
    if topic is None:
        raise LogFormatError(path, f"no {LASER_SCAN} topic; the file has: {src.catalog.listing()}")
    stamps, frames, ranges, rmin, rmax, geometry = [], [], [], [], [], None
    for k, (_, log_time, msg) in enumerate(src.decoded([topic])):
        with message_fields(path, topic, log_time):
            r = np.asarray(msg.ranges, np.float32)
            geo = (len(r), float(msg.angle_min), float(msg.angle_increment))
            stamp, frame = header_stamp(msg.header, log_time), frame_name(msg.header.frame_id)
            lo, hi = float(msg.range_min), float(msg.range_max)
        if not (math.isfinite(geo[1]) and math.isfinite(geo[2])):
            raise LogFormatError(
                path, f"{topic} message {k + 1}: angle_min {geo[1]:g}, angle_increment {geo[2]:g}; expected finite angles"
            )
        if geometry is None:
            geometry = geo
        elif geo[0] != geometry[0] or abs(geo[1] - geometry[1]) > 1e-6 or abs(geo[2] - geometry[2]) > 1e-9:
            raise LogFormatError(
                path, f"{topic} message {k + 1}: {geo[0]} beams from {geo[1]:.6f} rad by {geo[2]:.6g} rad, "
                f"the first scan has {geometry[0]} from {geometry[1]:.6f} by {geometry[2]:.6g}; "
                "expected every scan alike"
            )
        stamps.append(stamp)
        frames.append(frame)
        ranges.append(r)
        rmin.append(lo)
        rmax.append(hi)
    if not ranges:
        raise LogFormatError(path, f"topic {topic} has no messages (no scans)")
    if geometry[0] == 0:
        raise LogFormatError(path, f"{topic}: scans have no beams")
    odo = load_odometry(src, odom_topic, required=True)

    stamps_a = np.asarray(stamps)
    order = sorted_unique(path, stamps_a, topic)
    edges = odo.edges_for(frames[0], frame_name(odom_frame))
    keep = in_span(path, stamps_a[order], odo.span(edges), "scan")
    order = order[keep]
    stamps_a = stamps_a[order]
    table = np.stack([ranges[i] for i in order])
    lo = np.asarray(rmin)[order][:, None]
    hi = np.asarray(rmax)[order][:, None]
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(table) & (table >= lo) & (table <= hi) & (table > min_range_m) & (table < max_range_m)
    n, a0, da = geometry
    poses = odo.poses_se2(edges, stamps_a)
    check_finite_poses(path, poses)
    log = LaserLog(
        ranges_m=table,
        valid=valid,
        beam_angles_rad=_beam_angles(src, topic, n, a0, da),
        laser_poses=poses,
        stamps=stamps_a,
        source=str(path),
    )
    return ScanRead(log=log, topic=topic, ordinals=order)


# ------------------------------------------------------------------------------ point clouds


@dataclasses.dataclass(frozen=True)
class CloudMessages:
    """The point clouds of a recording as read, before downsampling.

    Attributes:
      clouds: each cloud's (m_k, 3) float64 finite points in the sensor frame with range in
        (min_range_m, max_range_m), in stamp order.
      stamps: (n,) float64 header stamps, seconds, strictly increasing.
      poses: (n, 4, 4) sensor poses in the odometry frame, or None where the recording has no
        odometry (see :func:`dynslam_jax.clouds.cloud_log`).
      pose_source: 'odometry' or 'tf' ('' without poses).
      topic: the PointCloud2 topic.
      ordinals: (n,) index of each cloud among the topic's messages (log-time order).
      frame_id: the clouds' frame.
      source: the file, for messages.
      kept: each cloud's (m_all,) bool mask over the message's points, in their order: which
        of them are in ``clouds`` (finite, within the range limits).
    """

    clouds: list[np.ndarray]
    stamps: np.ndarray
    poses: np.ndarray | None
    pose_source: str
    topic: str
    ordinals: np.ndarray
    frame_id: str
    source: str
    kept: list[np.ndarray] | None = None
    rings: list[np.ndarray] | None = None  # each cloud's (m_k,) ring index, where every message has a ring field


@dataclasses.dataclass(frozen=True)
class CloudRead:
    """A cloud log read from a recording, with what a labelled copy needs."""

    log: CloudLog
    topic: str
    ordinals: np.ndarray  # (n_scans,) index of each cloud among the topic's messages
    frame_id: str
    clouds: list | None = None  # per scan (m_k, 3) float64 the points read (CloudMessages.clouds)
    kept: list | None = None  # per scan (m_all,) bool: which of the message's points were read


def _cloud_fields(msg, path: Path | str, where: str, *, ring: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """Every point of a decoded PointCloud2 message, in order, read in one pass: (m, 3) float64
    x, y, z (NaN and infinite ones too) and, with ``ring`` and an integer ``ring`` field, its
    (m,) int64 values (else None)."""
    fields = {f.name: f for f in msg.fields}
    missing = [n for n in "xyz" if n not in fields]
    if missing:
        raise LogFormatError(path, f"{where}PointCloud2 has no {', '.join(missing)} field; expected x, y, z")
    end = ">" if msg.is_bigendian else "<"
    names, formats = [], []
    for n in "xyz":
        dt = POINTFIELD_DTYPES.get(int(fields[n].datatype))
        if dt is None:
            raise LogFormatError(path, f"{where}PointCloud2 field {n} has unknown datatype {fields[n].datatype}")
        names.append(n)
        formats.append(end + dt)
    ring_dt = POINTFIELD_DTYPES.get(int(fields["ring"].datatype)) if ring and "ring" in fields else None
    if ring_dt is not None and ring_dt[0] in "iu":
        names.append("ring")
        formats.append(end + ring_dt)
    step, width, height = int(msg.point_step), int(msg.width), int(msg.height)
    if width * height == 0:
        return np.zeros((0, 3)), (np.zeros(0, np.int64) if "ring" in names else None)
    data = bytes(msg.data)
    row = int(msg.row_step) or step * width
    if step <= 0 or len(data) < row * (height - 1) + step * width:
        raise LogFormatError(
            path, f"{where}PointCloud2 data has {len(data)} bytes, expected {height} rows of {row} bytes"
        )
    dtype = np.dtype({"names": names, "formats": formats, "offsets": [int(fields[n].offset) for n in names],
                      "itemsize": step})
    pts = np.concatenate([np.frombuffer(data, dtype, count=width, offset=r * row) for r in range(height)])
    xyz = np.stack([pts["x"], pts["y"], pts["z"]], axis=1).astype(np.float64)
    return xyz, (pts["ring"].astype(np.int64) if "ring" in names else None)


def cloud_xyz(msg, path: Path | str = "<message>", where: str = "", *, every: bool = False) -> np.ndarray:
    """(m, 3) float64 finite x, y, z points of a decoded PointCloud2 message (``every``: all
    of its points in their order, NaN and infinite ones too)."""
    xyz, _ = _cloud_fields(msg, path, where, ring=False)
    return xyz if every else xyz[np.all(np.isfinite(xyz), axis=1)]


def read_clouds(
    src: Source,
    *,
    max_range_m: float = 80.0,
    min_range_m: float = 0.0,
    cloud_topic: str = "",
    odom_topic: str = "",
    odom_frame: str = "",
) -> CloudMessages:
    """The PointCloud2 clouds of an open recording and, where it has odometry, their poses."""
    path = src.path
    topic = pick_topic(src, cloud_topic, (POINT_CLOUD2,), "cloud-topic")
    if topic is None:
        raise LogFormatError(path, f"no {POINT_CLOUD2} topic; the file has: {src.catalog.listing()}")
    stamps, clouds, kept, rings, frame = [], [], [], [], None
    for k, (_, log_time, msg) in enumerate(src.decoded([topic])):
        with message_fields(path, topic, log_time):
            xyz, ring = _cloud_fields(msg, path, f"{topic} message {k + 1}: ", ring=True)
            with np.errstate(invalid="ignore"):
                rng = np.linalg.norm(xyz, axis=1)
                keep = np.all(np.isfinite(xyz), axis=1) & (rng > min_range_m) & (rng < max_range_m)
            clouds.append(xyz[keep])
            kept.append(keep)
            rings.append(None if ring is None else ring[keep])
            stamps.append(header_stamp(msg.header, log_time))
            frame = frame if frame is not None else frame_name(msg.header.frame_id)
    if not clouds:
        raise LogFormatError(path, f"topic {topic} has no messages (no clouds)")
    odo = load_odometry(src, odom_topic, required=False)

    stamps_a = np.asarray(stamps)
    order = sorted_unique(path, stamps_a, topic)
    poses, pose_source = None, ""
    if odo is not None:
        edges = odo.edges_for(frame, frame_name(odom_frame))
        order = order[in_span(path, stamps_a[order], odo.span(edges), "cloud")]
        poses = odo.poses_se3(edges, stamps_a[order])
        check_finite_poses(path, poses)
        pose_source = odo.kind
    return CloudMessages(
        clouds=[clouds[i] for i in order], stamps=stamps_a[order], poses=poses, pose_source=pose_source,
        topic=topic, ordinals=order, frame_id=frame or "", source=str(path), kept=[kept[i] for i in order],
        rings=None if any(r is None for r in rings) else [rings[i] for i in order],
    )

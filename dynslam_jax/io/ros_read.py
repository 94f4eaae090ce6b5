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

import contextlib
import dataclasses
import math
from pathlib import Path
from typing import Any, Iterator, Protocol

import numpy as np

from .. import se2
from .. import transforms as tf
from ..errors import LogFormatError
from ..log import CloudLog, LaserLog
from .ros2_msgs import POINTFIELD_DTYPES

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

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
#: Message types read as tf (ROS 1 has published tf2_msgs/TFMessage on /tf since Hydro too).
TF_TYPES = (TF_MESSAGE,)
POINT_CLOUD2 = "sensor_msgs/msg/PointCloud2"
NS = 1_000_000_000


def brief(err: BaseException) -> str:
    """An exception as a short single line, for messages."""
    text = " ".join(str(err).split()) or type(err).__name__
    return text[:120]


# ------------------------------------------------------------------------------ the container


@dataclasses.dataclass(frozen=True)
class Catalog:
    """What the file holds: topic -> message type ('' if unknown) and message encoding."""

    types: dict[str, str]
    encodings: dict[str, str]

    def listing(self, wanted: tuple[str, ...] | None = None) -> str:
        items = [f"{t} ({ty or 'no schema'})" for t, ty in sorted(self.types.items()) if wanted is None or ty in wanted]
        return ", ".join(items) if items else "none"


class Source(Protocol):
    """An open recording.

    Attributes:
      path: the file, for messages.
      catalog: its topics.
      encodings: the message encodings this source decodes (e.g. ('cdr',)).
      encoding_name: how to name them in an error ("ROS 2 'cdr'").
    """

    path: Path
    catalog: Catalog
    encodings: tuple[str, ...]
    encoding_name: str

    def decoded(self, topics: list[str]) -> Iterator[tuple[str, int, Any]]:
        """(topic, log time in ns, decoded message) of ``topics`` in log-time order; damage and
        undecodable messages are LogFormatErrors."""
        ...

    def exact_geometry(self, topic: str) -> np.ndarray | None:
        """The (n,) float64 beam angles of ``topic`` where the file records them more exactly
        than a LaserScan's float32 start and increment (a log written by dynslam), else None."""
        ...


@contextlib.contextmanager
def message_fields(path: Path, topic: str, log_time: int) -> Iterator[None]:
    """Reading a decoded message's fields: a message whose schema lacks the fields of its type
    (a damaged or foreign definition) becomes a LogFormatError, not an AttributeError."""
    try:
        yield
    except (AttributeError, TypeError) as err:
        raise LogFormatError(
            path, f"topic {topic}: message at log time {log_time} ns does not have the fields "
            f"of its type ({brief(err)})"
        ) from None


def pick_topic(src: Source, given: str, wanted: tuple[str, ...], flag: str) -> str | None:
    """The topic to read: ``given`` (checked) or the only topic of a wanted type (None: none)."""
    cat, path = src.catalog, src.path
    names = " or ".join(wanted)
    if given:
        if given not in cat.types:
            raise LogFormatError(path, f"no topic {given!r}; {names} topics: {cat.listing(wanted)}")
        if cat.types[given] not in wanted:
            raise LogFormatError(
                path, f"topic {given} carries {cat.types[given] or 'no schema'}, expected {names} (unsupported type)"
            )
        found = given
    else:
        cands = sorted(t for t, ty in cat.types.items() if ty in wanted)
        if len(cands) > 1:
            raise LogFormatError(path, f"several {names} topics ({', '.join(cands)}); choose one with --{flag}")
        if not cands:
            return None
        found = cands[0]
    if cat.encodings[found] not in src.encodings:
        raise LogFormatError(
            path, f"topic {found} is encoded as {cat.encodings[found]!r}; only {src.encoding_name} messages are supported"
        )
    return found


def recording_kind(src: Source, *, scan_topic: str = "", cloud_topic: str = "") -> str:
    """'scan' if the recording is read as laser scans, 'cloud' as point clouds.

    A given topic decides; otherwise LaserScan topics win over PointCloud2 ones.
    """
    if scan_topic:
        return "scan"
    if cloud_topic:
        return "cloud"
    types = src.catalog.types.values()
    if any(t == LASER_SCAN for t in types):
        return "scan"
    if any(t == POINT_CLOUD2 for t in types):
        return "cloud"
    raise LogFormatError(src.path, f"no {LASER_SCAN} or {POINT_CLOUD2} topic; the file has: {src.catalog.listing()}")


def _stamp(header, log_time_ns: int) -> float:
    """Header stamp in seconds; the log time where the stamp is unset (zero)."""
    sec, nsec = int(header.stamp.sec), int(header.stamp.nanosec)
    if sec == 0 and nsec == 0:
        return log_time_ns / NS
    return sec + nsec / NS


def _frame(name: str) -> str:
    return name.lstrip("/")  # ROS 1 style '/odom' names the same frame as 'odom'


# ------------------------------------------------------------------------------ odometry


@dataclasses.dataclass(eq=False)
class _Edge:
    """One tf edge child -> parent: T_parent_child samples (one sample for a static edge)."""

    parent: str
    times: list[float]
    trans: list[np.ndarray]
    quats: list[np.ndarray]

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(self.times)
        order = np.argsort(t, kind="stable")
        t = t[order]
        keep = np.append(t[1:] > t[:-1], True)  # repeated stamps: the last sample wins
        return t[keep], np.asarray(self.trans)[order][keep], np.asarray(self.quats)[order][keep]


class _Odometry:
    """Sensor poses in the odometry frame at given times, from Odometry messages or tf."""

    def __init__(self, path: Path):
        self.path = path
        self.static: dict[str, _Edge] = {}
        self.dynamic: dict[str, _Edge] = {}
        self.odom: _Edge | None = None  # pose of odom_child in the odometry topic's frame
        self.odom_child = ""
        self.kind = ""

    def add_tf(self, msg, *, static: bool) -> None:
        table = self.static if static else self.dynamic
        for tr in msg.transforms:
            child = _frame(tr.child_frame_id)
            edge = table.get(child)
            if edge is None:
                edge = table[child] = _Edge(_frame(tr.header.frame_id), [], [], [])
            t, q = tr.transform.translation, tr.transform.rotation
            edge.times.append(_stamp(tr.header, 0))
            edge.trans.append(np.array([t.x, t.y, t.z]))
            edge.quats.append(np.array([q.x, q.y, q.z, q.w]))

    def add_odometry(self, msg, log_time: int) -> None:
        if self.odom is None:
            self.odom = _Edge(_frame(msg.header.frame_id), [], [], [])
            self.odom_child = _frame(msg.child_frame_id)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.odom.times.append(_stamp(msg.header, log_time))
        self.odom.trans.append(np.array([p.x, p.y, p.z]))
        self.odom.quats.append(np.array([q.x, q.y, q.z, q.w]))

    def _chain(self, start: str, stop: str, *, dynamic_ok: bool) -> list[_Edge]:
        """Edges from ``start`` up to ``stop`` ('' : 'odom' if on the way, else the root)."""
        edges, frame, seen = [], start, {start}
        while frame != stop:
            if stop == "" and frame == "odom":
                break
            edge = self.static.get(frame) or (self.dynamic.get(frame) if dynamic_ok else None)
            if edge is None:
                if stop:
                    where = "/tf_static" if not dynamic_ok else "/tf or /tf_static"
                    raise LogFormatError(self.path, f"no transform from frame {stop!r} to {start!r} in {where}")
                break
            edges.append(edge)
            frame = edge.parent
            if frame in seen:
                raise LogFormatError(self.path, f"the tf frames form a loop at {frame!r}")
            seen.add(frame)
        return edges

    def edges_for(self, sensor_frame: str, odom_frame: str) -> list[_Edge]:
        """The edges whose product is the sensor pose, sensor end first."""
        if self.kind == "odometry":
            mount = [] if not sensor_frame or sensor_frame == self.odom_child else self._chain(
                sensor_frame, self.odom_child, dynamic_ok=False
            )
            return mount + [self.odom]
        edges = self._chain(sensor_frame, odom_frame, dynamic_ok=True)
        if not any(self._moving(e) for e in edges):
            raise LogFormatError(
                self.path, f"no moving transform (odometry) above frame {sensor_frame!r} in /tf"
            )
        return edges

    def _moving(self, edge: _Edge) -> bool:
        return edge is self.odom or any(edge is e for e in self.dynamic.values())

    def span(self, edges: list[_Edge]) -> tuple[float, float]:
        """The time span in which every moving edge of ``edges`` has samples."""
        lo, hi = -math.inf, math.inf
        for e in edges:
            if self._moving(e):
                t = np.asarray(e.times)
                lo, hi = max(lo, t.min()), min(hi, t.max())
        return lo, hi

    def poses_se2(self, edges: list[_Edge], times: np.ndarray) -> np.ndarray:
        """(Q, 3) planar sensor poses at ``times``; each edge interpolated in SE(2)."""
        pose = np.zeros((len(times), 3))
        for e in reversed(edges):  # from the odometry frame down to the sensor
            t, tr, q = e.arrays()
            samples = tf.se3_to_se2(tf.se3_from(tr, q))
            pose = se2.compose(pose, se2.interpolate(t, samples, times))
        return pose

    def poses_se3(self, edges: list[_Edge], times: np.ndarray) -> np.ndarray:
        """(Q, 4, 4) sensor poses at ``times``; each edge by linear + slerp interpolation."""
        pose = np.broadcast_to(np.eye(4), (len(times), 4, 4)).copy()
        for e in reversed(edges):
            t, tr, q = e.arrays()
            pose = pose @ tf.se3_interpolate(t, tr, q, times)
        return pose


def _tf_topic(cat: Catalog, name: str) -> bool:
    return cat.types.get(name) in TF_TYPES


def _load_odometry(src: Source, odom_topic: str, *, required: bool) -> _Odometry | None:
    """Read the odometry source: an Odometry topic, or /tf (a given tf topic), + /tf_static."""
    cat, path = src.catalog, src.path
    odo = _Odometry(path)
    topic = pick_topic(src, odom_topic, (ODOMETRY, *TF_TYPES), "odom-topic") if odom_topic else None
    if topic is None:
        topic = pick_topic(src, "", (ODOMETRY,), "odom-topic")
    if topic is None and _tf_topic(cat, "/tf"):
        topic = "/tf"
    if topic is None:
        if required:
            raise LogFormatError(
                path, f"no odometry: no {ODOMETRY} topic and no /tf; the file has: {cat.listing()}"
            )
        return None
    odo.kind = "odometry" if cat.types[topic] == ODOMETRY else "tf"
    topics = [topic]
    if _tf_topic(cat, "/tf_static") and topic != "/tf_static":
        topics.append("/tf_static")
    if odo.kind == "odometry" and _tf_topic(cat, "/tf"):
        topics.append("/tf")  # the sensor mount may be published on /tf too
    for name, log_time, msg in src.decoded(topics):
        with message_fields(path, name, log_time):
            if name == topic and odo.kind == "odometry":
                odo.add_odometry(msg, log_time)
            else:
                odo.add_tf(msg, static=name == "/tf_static")
    if odo.kind == "odometry" and odo.odom is None:
        raise LogFormatError(path, f"topic {topic} has no messages")
    return odo


def _in_span(path: Path, stamps: np.ndarray, span: tuple[float, float], what: str) -> np.ndarray:
    keep = (stamps >= span[0]) & (stamps <= span[1])
    if not keep.any():
        raise LogFormatError(
            path, f"no {what} lies within the odometry's time span [{span[0]:.3f}, {span[1]:.3f}] s "
            f"(scans from {stamps.min():.3f} to {stamps.max():.3f} s)"
        )
    return keep


def _sorted_unique(path: Path, stamps: np.ndarray, what: str) -> np.ndarray:
    order = np.argsort(stamps, kind="stable")
    s = stamps[order]
    if np.any(s[1:] <= s[:-1]):
        k = int(np.argmax(s[1:] <= s[:-1]))
        raise LogFormatError(path, f"two {what} messages have the same header stamp {s[k]:.9f} s")
    return order


def _check_finite_poses(path: Path, poses: np.ndarray) -> None:
    if not np.all(np.isfinite(poses)):
        k = int(np.argmax(~np.all(np.isfinite(poses.reshape(len(poses), -1)), axis=1)))
        raise LogFormatError(path, f"the odometry gives a NaN or infinite pose for scan {k + 1}; expected finite poses")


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
            stamp, frame = _stamp(msg.header, log_time), _frame(msg.header.frame_id)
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
    odo = _load_odometry(src, odom_topic, required=True)

    stamps_a = np.asarray(stamps)
    order = _sorted_unique(path, stamps_a, topic)
    edges = odo.edges_for(frames[0], _frame(odom_frame))
    keep = _in_span(path, stamps_a[order], odo.span(edges), "scan")
    order = order[keep]
    stamps_a = stamps_a[order]
    table = np.stack([ranges[i] for i in order])
    lo = np.asarray(rmin)[order][:, None]
    hi = np.asarray(rmax)[order][:, None]
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(table) & (table >= lo) & (table <= hi) & (table > min_range_m) & (table < max_range_m)
    n, a0, da = geometry
    poses = odo.poses_se2(edges, stamps_a)
    _check_finite_poses(path, poses)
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
            stamps.append(_stamp(msg.header, log_time))
            frame = frame if frame is not None else _frame(msg.header.frame_id)
    if not clouds:
        raise LogFormatError(path, f"topic {topic} has no messages (no clouds)")
    odo = _load_odometry(src, odom_topic, required=False)

    stamps_a = np.asarray(stamps)
    order = _sorted_unique(path, stamps_a, topic)
    poses, pose_source = None, ""
    if odo is not None:
        edges = odo.edges_for(frame, _frame(odom_frame))
        order = order[_in_span(path, stamps_a[order], odo.span(edges), "cloud")]
        poses = odo.poses_se3(edges, stamps_a[order])
        _check_finite_poses(path, poses)
        pose_source = odo.kind
    return CloudMessages(
        clouds=[clouds[i] for i in order], stamps=stamps_a[order], poses=poses, pose_source=pose_source,
        topic=topic, ordinals=order, frame_id=frame or "", source=str(path), kept=[kept[i] for i in order],
        rings=None if any(r is None for r in rings) else [rings[i] for i in order],
    )

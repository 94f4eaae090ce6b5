"""ROS 2 MCAP logs: LaserScan and PointCloud2 in, labelled copies and converted logs out.

Reading (``mcap`` + ``mcap-ros2-support``, no ROS installation):

* ``sensor_msgs/msg/LaserScan`` scans become a :class:`~dynslam_jax.LaserLog`; a range that is
  NaN, infinite or outside the scan's ``[range_min, range_max]`` (or the caller's
  ``(min_range_m, max_range_m)``) is no return. Beam ``i`` points at
  ``angle_min + i * angle_increment``.
* ``sensor_msgs/msg/PointCloud2`` clouds (x, y, z fields) become a
  :class:`~dynslam_jax.CloudLog`, voxel-downsampled to a fixed number of players per scan.
* Odometry comes from a ``nav_msgs/msg/Odometry`` topic (the pose of its child frame, plus the
  static child -> sensor transform from ``/tf_static``) or from ``/tf`` (the chain of
  transforms from the sensor frame up to the odometry frame). It is interpolated at each scan's
  header stamp: constant-twist SE(2) interpolation for laser scans, linear + slerp for clouds.
  Scans outside the odometry's time span are left out. Clouds with no odometry at all get
  poses from KISS-ICP.
* Topics are given by name or guessed when the file has exactly one candidate; otherwise the
  error lists the candidates.

Every problem (a truncated or corrupt file, a missing topic, a message type that is not
supported, no scans) is a :class:`~dynslam_jax.LogFormatError` with a one-line message.

Writing: :func:`write_mcap_log` (a LaserLog as a ROS 2 MCAP: LaserScan, Odometry, tf) and
:func:`write_labelled_copy` (a copy of an input MCAP with the labels added as new topics), both
in log-time order, with full message definitions, finished with a summary and index, and
atomic.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import struct
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory

from .. import transforms as tf
from ..errors import InputError, LogFormatError
from ..log import CloudLog, LaserLog
from .atomic import atomic_path
from .ros2_msgs import MSGDEFS, POINTFIELD_DTYPES

__all__ = [
    "read_mcap_log",
    "read_mcap_clouds",
    "mcap_kind",
    "mcap_topics",
    "write_mcap_log",
    "write_labelled_copy",
    "write_mcap_clouds",
    "read_mcap_scans",
    "cloud_xyz",
    "ScanRead",
    "CloudRead",
    "LASER_SCAN",
    "ODOMETRY",
    "TF_MESSAGE",
    "POINT_CLOUD2",
    "STATIC_TOPIC",
    "DYNAMIC_TOPIC",
]

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
POINT_CLOUD2 = "sensor_msgs/msg/PointCloud2"
STATIC_TOPIC = "/scan/static"
DYNAMIC_TOPIC = "/scan/dynamic"
LABELLED_SUFFIX = "/labelled"  # a cloud topic's labelled copy: <topic>/labelled
_NS = 1_000_000_000

# Errors the mcap and zstandard/lz4 libraries raise on a damaged file (lz4 raises RuntimeError).
try:
    from zstandard import ZstdError as _ZstdError
except ImportError:  # pragma: no cover - zstandard comes with mcap's zstd support
    class _ZstdError(Exception):
        pass
_DAMAGE = (
    McapError, struct.error, EOFError, ValueError, KeyError, IndexError, UnicodeDecodeError, RuntimeError,
    _ZstdError, OverflowError, MemoryError, OSError,  # OSError: a seek past the end of a tiny file
)


# ------------------------------------------------------------------------------ file access


@contextlib.contextmanager
def _open_reader(path: Path):
    try:
        fh = open(path, "rb")
    except OSError as err:
        raise LogFormatError(path, f"cannot read ({err.strerror or err})") from None
    with fh:
        try:
            reader = make_reader(fh)
            summary = reader.get_summary()
        except _DAMAGE as err:
            raise LogFormatError(path, f"not a complete MCAP file (truncated or corrupt: {_brief(err)})") from None
        yield reader, summary


def _brief(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return text[:120]


def _iter_raw(path: Path, reader, topics: list[str] | None) -> Iterator[tuple[Any, Any, Any]]:
    """(schema, channel, message) in log-time order; damage becomes a LogFormatError."""
    it = reader.iter_messages(topics=topics, log_time_order=True)
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except _DAMAGE as err:
            raise LogFormatError(path, f"truncated or corrupt MCAP data ({_brief(err)})") from None
        yield item


@dataclasses.dataclass(frozen=True)
class _Catalog:
    """What the file holds: topic -> schema name ('' if none) and message encoding."""

    types: dict[str, str]
    encodings: dict[str, str]

    def listing(self, wanted: tuple[str, ...] | None = None) -> str:
        items = [f"{t} ({ty or 'no schema'})" for t, ty in sorted(self.types.items()) if wanted is None or ty in wanted]
        return ", ".join(items) if items else "none"


def _catalog(path: Path, reader, summary) -> _Catalog:
    if summary is not None:
        chans = summary.channels.values()
        schemas = summary.schemas
        types = {c.topic: (schemas[c.schema_id].name if c.schema_id in schemas else "") for c in chans}
        return _Catalog(types, {c.topic: c.message_encoding for c in chans})
    types, encodings = {}, {}
    for schema, channel, _ in _iter_raw(path, reader, None):  # an unindexed file: one pass
        types[channel.topic] = schema.name if schema is not None else ""
        encodings[channel.topic] = channel.message_encoding
    return _Catalog(types, encodings)


def mcap_topics(path: str | Path) -> dict[str, str]:
    """Topic -> message type of an MCAP file."""
    path = Path(path)
    with _open_reader(path) as (reader, summary):
        return dict(_catalog(path, reader, summary).types)


def mcap_kind(path: str | Path, *, scan_topic: str = "", cloud_topic: str = "") -> str:
    """'scan' if the file is read as laser scans, 'cloud' as point clouds.

    A given topic decides; otherwise LaserScan topics win over PointCloud2 ones.
    """
    if scan_topic:
        return "scan"
    if cloud_topic:
        return "cloud"
    path = Path(path)
    with _open_reader(path) as (reader, summary):
        cat = _catalog(path, reader, summary)
    if any(t == LASER_SCAN for t in cat.types.values()):
        return "scan"
    if any(t == POINT_CLOUD2 for t in cat.types.values()):
        return "cloud"
    raise LogFormatError(
        path, f"no {LASER_SCAN} or {POINT_CLOUD2} topic; the file has: {cat.listing()}"
    )


def _pick(path: Path, cat: _Catalog, given: str, wanted: tuple[str, ...], flag: str) -> str | None:
    """The topic to read: ``given`` (checked) or the only topic of a wanted type (None: none)."""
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
    if cat.encodings[found] != "cdr":
        raise LogFormatError(
            path, f"topic {found} is encoded as {cat.encodings[found]!r}; only ROS 2 'cdr' messages are supported"
        )
    return found


@contextlib.contextmanager
def _message_fields(path: Path, channel, message) -> Iterator[None]:
    """Reading a decoded message's fields: a message whose schema lacks the fields of its type
    (a damaged or foreign definition) becomes a LogFormatError, not an AttributeError."""
    try:
        yield
    except (AttributeError, TypeError) as err:
        raise LogFormatError(
            path, f"topic {channel.topic}: message at log time {message.log_time} ns does not have the fields "
            f"of its type ({_brief(err)})"
        ) from None


class _Decoder:
    def __init__(self, path: Path):
        self.path = path
        self.factory = DecoderFactory()

    def __call__(self, schema, channel, message):
        try:
            # the vendored ROS message parser prints to stderr before it raises on a bad schema
            with contextlib.redirect_stderr(io.StringIO()):
                fn = self.factory.decoder_for(channel.message_encoding, schema)
            if fn is None:
                raise LogFormatError(
                    self.path, f"topic {channel.topic}: cannot decode {channel.message_encoding!r} messages without a ros2msg schema"
                )
            return fn(message.data)
        except LogFormatError:
            raise
        except Exception as err:  # the generated CDR decoders raise anything on bad bytes
            raise LogFormatError(
                self.path, f"topic {channel.topic}: message at log time {message.log_time} ns cannot be decoded ({_brief(err)})"
            ) from None


def _stamp(header, log_time_ns: int) -> float:
    """Header stamp in seconds; the log time where the stamp is unset (zero)."""
    sec, nsec = int(header.stamp.sec), int(header.stamp.nanosec)
    if sec == 0 and nsec == 0:
        return log_time_ns / _NS
    return sec + nsec / _NS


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
            pose = tf.se2_compose(pose, tf.se2_interpolate(t, samples, times))
        return pose

    def poses_se3(self, edges: list[_Edge], times: np.ndarray) -> np.ndarray:
        """(Q, 4, 4) sensor poses at ``times``; each edge by linear + slerp interpolation."""
        pose = np.broadcast_to(np.eye(4), (len(times), 4, 4)).copy()
        for e in reversed(edges):
            t, tr, q = e.arrays()
            pose = pose @ tf.se3_interpolate(t, tr, q, times)
        return pose


def _load_odometry(path: Path, reader, cat: _Catalog, odom_topic: str, decode: _Decoder, *, required: bool) -> _Odometry | None:
    """Read the odometry source: an Odometry topic, or /tf (a given TFMessage topic), + /tf_static."""
    odo = _Odometry(path)
    topic = _pick(path, cat, odom_topic, (ODOMETRY, TF_MESSAGE), "odom-topic") if odom_topic else None
    if topic is None:
        topic = _pick(path, cat, "", (ODOMETRY,), "odom-topic")
    if topic is None and cat.types.get("/tf") == TF_MESSAGE:
        topic = "/tf"
    if topic is None:
        if required:
            raise LogFormatError(
                path, f"no odometry: no {ODOMETRY} topic and no /tf; the file has: {cat.listing()}"
            )
        return None
    odo.kind = "odometry" if cat.types[topic] == ODOMETRY else "tf"
    topics = [topic]
    if cat.types.get("/tf_static") == TF_MESSAGE and topic != "/tf_static":
        topics.append("/tf_static")
    if odo.kind == "odometry" and cat.types.get("/tf") == TF_MESSAGE:
        topics.append("/tf")  # the sensor mount may be published on /tf too
    for schema, channel, message in _iter_raw(path, reader, topics):
        msg = decode(schema, channel, message)
        with _message_fields(path, channel, message):
            if channel.topic == topic and odo.kind == "odometry":
                odo.add_odometry(msg, message.log_time)
            else:
                odo.add_tf(msg, static=channel.topic == "/tf_static")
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
    """A laser log read from an MCAP file, with what a labelled copy needs."""

    log: LaserLog
    topic: str
    ordinals: np.ndarray  # (n_scans,) index of each scan among the topic's messages (log-time order)


def read_mcap_log(
    path: str | Path,
    *,
    max_range_m: float = 80.0,
    min_range_m: float = 0.0,
    scan_topic: str = "",
    odom_topic: str = "",
    odom_frame: str = "",
) -> LaserLog:
    """Read the LaserScan scans of a ROS 2 MCAP file with their odometry (see the module doc).

    Args:
      path: the file.
      max_range_m, min_range_m: ranges at or beyond these are no return, on top of each scan's
        own ``[range_min, range_max]``.
      scan_topic: the LaserScan topic ('' : the only one).
      odom_topic: an Odometry topic or a TFMessage topic such as '/tf' ('' : the only Odometry
        topic, else '/tf').
      odom_frame: the tf frame the poses are expressed in ('' : 'odom' if the chain passes it,
        else the root of the sensor's tf tree).

    Returns:
      The :class:`LaserLog` (laser poses in the odometry frame, stamps in seconds).
    """
    return read_mcap_scans(
        path, max_range_m=max_range_m, min_range_m=min_range_m, scan_topic=scan_topic,
        odom_topic=odom_topic, odom_frame=odom_frame,
    ).log


def read_mcap_scans(
    path: str | Path,
    *,
    max_range_m: float = 80.0,
    min_range_m: float = 0.0,
    scan_topic: str = "",
    odom_topic: str = "",
    odom_frame: str = "",
) -> ScanRead:
    """:func:`read_mcap_log`, also returning which scan messages the log holds."""
    path = Path(path)
    decode = _Decoder(path)
    with _open_reader(path) as (reader, summary):
        cat = _catalog(path, reader, summary)
        topic = _pick(path, cat, scan_topic, (LASER_SCAN,), "scan-topic")
        if topic is None:
            raise LogFormatError(path, f"no {LASER_SCAN} topic; the file has: {cat.listing()}")
        stamps, frames, ranges, rmin, rmax, geometry = [], [], [], [], [], None
        for k, (schema, channel, message) in enumerate(_iter_raw(path, reader, [topic])):
            msg = decode(schema, channel, message)
            with _message_fields(path, channel, message):
                r = np.asarray(msg.ranges, np.float32)
                geo = (len(r), float(msg.angle_min), float(msg.angle_increment))
                stamp, frame = _stamp(msg.header, message.log_time), _frame(msg.header.frame_id)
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
        odo = _load_odometry(path, reader, cat, odom_topic, decode, required=True)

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
        beam_angles_rad=np.float64(a0) + np.arange(n) * np.float64(da),
        laser_poses=poses,
        stamps=stamps_a,
        source=str(path),
    )
    return ScanRead(log=log, topic=topic, ordinals=order)


# ------------------------------------------------------------------------------ point clouds


@dataclasses.dataclass(frozen=True)
class CloudRead:
    """A cloud log read from an MCAP file, with what a labelled copy needs."""

    log: CloudLog
    topic: str
    ordinals: np.ndarray  # (n_scans,) index of each cloud among the topic's messages
    frame_id: str


def cloud_xyz(msg, path: Path | str = "<message>", where: str = "") -> np.ndarray:
    """(m, 3) float64 finite x, y, z points of a decoded PointCloud2 message."""
    fields = {f.name: f for f in msg.fields}
    missing = [n for n in "xyz" if n not in fields]
    if missing:
        raise LogFormatError(path, f"{where}PointCloud2 has no {', '.join(missing)} field; expected x, y, z")
    end = ">" if msg.is_bigendian else "<"
    formats = []
    for n in "xyz":
        dt = POINTFIELD_DTYPES.get(int(fields[n].datatype))
        if dt is None:
            raise LogFormatError(path, f"{where}PointCloud2 field {n} has unknown datatype {fields[n].datatype}")
        formats.append(end + dt)
    step, width, height = int(msg.point_step), int(msg.width), int(msg.height)
    data = bytes(msg.data)
    if width * height == 0:
        return np.zeros((0, 3))
    row = int(msg.row_step) or step * width
    if step <= 0 or len(data) < row * (height - 1) + step * width:
        raise LogFormatError(
            path, f"{where}PointCloud2 data has {len(data)} bytes, expected {height} rows of {row} bytes"
        )
    dtype = np.dtype({"names": list("xyz"), "formats": formats, "offsets": [int(fields[n].offset) for n in "xyz"], "itemsize": step})
    rows = [np.frombuffer(data, dtype, count=width, offset=r * row) for r in range(height)]
    pts = np.concatenate(rows)
    xyz = np.stack([pts["x"], pts["y"], pts["z"]], axis=1).astype(np.float64)
    return xyz[np.all(np.isfinite(xyz), axis=1)]


def read_mcap_clouds(
    path: str | Path,
    *,
    n_players: int = 1024,
    match_factor: int = 4,
    max_range_m: float = 80.0,
    min_range_m: float = 0.0,
    cloud_topic: str = "",
    odom_topic: str = "",
    odom_frame: str = "",
    icp_voxel_m: float = 0.0,
) -> CloudRead:
    """Read the PointCloud2 clouds of a ROS 2 MCAP file as a :class:`CloudLog`.

    Each cloud keeps its finite points with range in (min_range_m, max_range_m), voxel-
    downsampled to ``n_players`` players and ``match_factor * n_players`` association
    candidates (:func:`dynslam_jax.clouds.scan_points`). Poses come from the odometry as for
    laser scans; with no Odometry topic and no /tf, from KISS-ICP on the full clouds
    (``icp_voxel_m`` its voxel size, 0 for its default).
    """
    from ..clouds import kiss_icp_poses, scan_points

    path = Path(path)
    decode = _Decoder(path)
    with _open_reader(path) as (reader, summary):
        cat = _catalog(path, reader, summary)
        topic = _pick(path, cat, cloud_topic, (POINT_CLOUD2,), "cloud-topic")
        if topic is None:
            raise LogFormatError(path, f"no {POINT_CLOUD2} topic; the file has: {cat.listing()}")
        stamps, clouds, frame = [], [], None
        for k, (schema, channel, message) in enumerate(_iter_raw(path, reader, [topic])):
            msg = decode(schema, channel, message)
            with _message_fields(path, channel, message):
                xyz = cloud_xyz(msg, path, f"{topic} message {k + 1}: ")
                rng = np.linalg.norm(xyz, axis=1)
                clouds.append(xyz[(rng > min_range_m) & (rng < max_range_m)])
                stamps.append(_stamp(msg.header, message.log_time))
                frame = frame if frame is not None else _frame(msg.header.frame_id)
        if not clouds:
            raise LogFormatError(path, f"topic {topic} has no messages (no clouds)")
        odo = _load_odometry(path, reader, cat, odom_topic, decode, required=False)

    stamps_a = np.asarray(stamps)
    order = _sorted_unique(path, stamps_a, topic)
    if odo is not None:
        edges = odo.edges_for(frame, _frame(odom_frame))
        order = order[_in_span(path, stamps_a[order], odo.span(edges), "cloud")]
        poses = odo.poses_se3(edges, stamps_a[order])
        _check_finite_poses(path, poses)
        pose_source = odo.kind
    else:
        poses = kiss_icp_poses([clouds[i] for i in order], max_range_m=max_range_m, min_range_m=min_range_m, voxel_m=icp_voxel_m)
        pose_source = "kiss-icp"
    pts, valid = zip(*(scan_points(clouds[i], n_players, match_factor, seed=int(i)) for i in order))
    log = CloudLog(
        points_m=np.stack(pts), valid=np.stack(valid), poses=poses, stamps=stamps_a[order],
        n_players=n_players, pose_source=pose_source, source=str(path),
    )
    return CloudRead(log=log, topic=topic, ordinals=order, frame_id=frame or "")


# ------------------------------------------------------------------------------ writing


def _time(stamp_s: float) -> dict:
    ns = int(round(stamp_s * _NS))
    return {"sec": ns // _NS, "nanosec": ns % _NS}


def _stamps_ns(stamps: np.ndarray, what: str) -> np.ndarray:
    ns = np.round(np.asarray(stamps, np.float64) * _NS).astype(np.int64)
    if ns.size and ns.min() < 0:
        raise InputError(f"{what}: time stamps must not be negative for MCAP (first {stamps[0]:g} s)")
    return ns


def _scan_msg(header: dict, angles: np.ndarray, ranges: np.ndarray, range_min: float, range_max: float) -> dict:
    n = len(angles)
    inc = float((angles[-1] - angles[0]) / (n - 1)) if n > 1 else 0.0
    return {
        "header": header,
        "angle_min": float(angles[0]),
        "angle_max": float(angles[-1]),
        "angle_increment": inc,
        "time_increment": 0.0,
        "scan_time": 0.0,
        "range_min": float(range_min),
        "range_max": float(range_max),
        "ranges": np.asarray(ranges, np.float32).tolist(),
        "intensities": [],
    }


def _split_ranges(ranges: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ranges of the static and of the dynamic beams; the other beams +inf (REP 117: no return)."""
    r = np.asarray(ranges, np.float32)
    inf = np.float32(np.inf)
    return np.where(labels == 0, r, inf), np.where(labels == 1, r, inf)


def write_mcap_log(
    log: LaserLog,
    path: str | Path,
    *,
    labels: np.ndarray | None = None,
    range_min_m: float = 0.0,
    range_max_m: float = 80.0,
    params_json: str | None = None,
    odom_frame: str = "odom",
    base_frame: str = "base_link",
    laser_frame: str = "laser",
) -> None:
    """Write ``log`` as a ROS 2 MCAP: /scan (LaserScan), /odom (Odometry), /tf, /tf_static.

    The laser pose is written as the base pose (the text logs carry laser poses), with an
    identity base -> laser transform on /tf_static. Beams that are not valid are +inf. With
    ``labels`` (n_scans, n_beams) int8, /scan/static and /scan/dynamic are added. Beam angles
    must be evenly spaced (LaserScan stores a start and an increment).
    """
    from mcap_ros2.writer import Writer as Ros2Writer

    angles = np.asarray(log.beam_angles_rad, np.float64)
    if len(angles) > 1 and not np.allclose(np.diff(angles), (angles[-1] - angles[0]) / (len(angles) - 1), atol=1e-7):
        raise InputError(f"{log.source}: beam angles are not evenly spaced; a LaserScan cannot hold them")
    if labels is not None and labels.shape != log.ranges_m.shape:
        raise ValueError(f"labels have shape {labels.shape}, the log {log.ranges_m.shape}")
    ns = _stamps_ns(log.stamps, log.source)
    ranges = np.where(log.valid, log.ranges_m, np.float32(np.inf)).astype(np.float32)
    quats = tf.yaw_to_quat(log.laser_poses[:, 2])
    zeros36 = [0.0] * 36
    with atomic_path(path, suffix=".mcap") as tmp, open(tmp, "wb") as fh:
        w = Ros2Writer(fh)
        schemas = {name: w.register_msgdef(name, text) for name, text in MSGDEFS.items() if name != POINT_CLOUD2}
        if params_json is not None:
            w.add_metadata("dynslam", {"params": params_json})
        static_tf = {"transforms": [{
            "header": {"stamp": _time(log.stamps[0]), "frame_id": base_frame},
            "child_frame_id": laser_frame,
            "transform": {"translation": {"x": 0.0, "y": 0.0, "z": 0.0}, "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        }]}
        w.write_message("/tf_static", schemas[TF_MESSAGE], static_tf, log_time=int(ns[0]))
        for k in range(log.n_scans):
            t = int(ns[k])
            stamp = {"sec": t // _NS, "nanosec": t % _NS}
            x, y = float(log.laser_poses[k, 0]), float(log.laser_poses[k, 1])
            q = {"x": 0.0, "y": 0.0, "z": float(quats[k, 2]), "w": float(quats[k, 3])}
            odom = {
                "header": {"stamp": stamp, "frame_id": odom_frame},
                "child_frame_id": base_frame,
                "pose": {"pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": q}, "covariance": zeros36},
                "twist": {"twist": {"linear": {"x": 0.0, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}, "covariance": zeros36},
            }
            w.write_message("/odom", schemas[ODOMETRY], odom, log_time=t)
            tfm = {"transforms": [{
                "header": {"stamp": stamp, "frame_id": odom_frame},
                "child_frame_id": base_frame,
                "transform": {"translation": {"x": x, "y": y, "z": 0.0}, "rotation": q},
            }]}
            w.write_message("/tf", schemas[TF_MESSAGE], tfm, log_time=t)
            header = {"stamp": stamp, "frame_id": laser_frame}
            w.write_message("/scan", schemas[LASER_SCAN], _scan_msg(header, angles, ranges[k], range_min_m, range_max_m), log_time=t)
            if labels is not None:
                st, dy = _split_ranges(ranges[k], labels[k])
                w.write_message(STATIC_TOPIC, schemas[LASER_SCAN], _scan_msg(header, angles, st, range_min_m, range_max_m), log_time=t)
                w.write_message(DYNAMIC_TOPIC, schemas[LASER_SCAN], _scan_msg(header, angles, dy, range_min_m, range_max_m), log_time=t)
        w.finish()


def _as_dict(obj) -> Any:
    """A decoded ROS 2 message as plain dicts/lists, for re-encoding."""
    if hasattr(obj, "__slots__"):
        return {name: _as_dict(getattr(obj, name)) for name in obj.__slots__}
    if isinstance(obj, list):
        return [_as_dict(v) for v in obj]
    return obj


def _labelled_scans(msg, labels_row: np.ndarray) -> tuple[dict, dict]:
    base = _as_dict(msg)
    st, dy = _split_ranges(np.asarray(msg.ranges, np.float32), labels_row)
    return {**base, "ranges": st.tolist()}, {**base, "ranges": dy.tolist()}


def _labelled_cloud(msg, points: np.ndarray, labels: np.ndarray) -> dict:
    """A PointCloud2 of ``points`` (n, 3) float32 with an int8 ``label`` field (16-byte points)."""
    rec = np.zeros(len(points), np.dtype({"names": ["x", "y", "z", "label"], "formats": ["<f4", "<f4", "<f4", "i1"], "offsets": [0, 4, 8, 12], "itemsize": 16}))
    rec["x"], rec["y"], rec["z"], rec["label"] = points[:, 0], points[:, 1], points[:, 2], labels
    fields = [{"name": n, "offset": o, "datatype": 7, "count": 1} for n, o in (("x", 0), ("y", 4), ("z", 8))]
    fields.append({"name": "label", "offset": 12, "datatype": 1, "count": 1})
    return {
        "header": _as_dict(msg.header), "height": 1, "width": len(points), "fields": fields,
        "is_bigendian": False, "point_step": 16, "row_step": 16 * len(points),
        "data": rec.tobytes(), "is_dense": True,
    }


def write_labelled_copy(
    src: str | Path,
    dst: str | Path,
    read: ScanRead | CloudRead,
    labels: np.ndarray,
    *,
    params_json: str | None = None,
) -> None:
    """Copy the MCAP ``src`` to ``dst`` message by message (log-time order, every schema,
    channel, attachment and metadata record) and add the labels.

    For laser scans (``read`` a :class:`ScanRead`, labels (n_scans, n_beams)): after each
    classified scan, a copy on /scan/static with only its static beams and one on /scan/dynamic
    with only its dynamic beams (the other beams +inf), at the same log time. For clouds (a
    :class:`CloudRead`, labels (n_scans, n_players)): a PointCloud2 of the players with a
    ``label`` field (0 static, 1 dynamic) on ``<topic>/labelled``.
    """
    from mcap_ros2._dynamic import serialize_dynamic

    src, dst = Path(src), Path(dst)
    rows = {int(o): k for k, o in enumerate(read.ordinals)}
    is_cloud = isinstance(read, CloudRead)
    new_topics = [read.topic + LABELLED_SUFFIX] if is_cloud else [STATIC_TOPIC, DYNAMIC_TOPIC]
    decode = _Decoder(src)
    with _open_reader(src) as (reader, summary), atomic_path(dst, suffix=".mcap") as tmp, open(tmp, "wb") as fh:
        if summary is None:
            raise LogFormatError(src, "has no summary section; re-index it (mcap recover) before labelling a copy")
        clash = [t for t in new_topics if t in {c.topic for c in summary.channels.values()}]
        if clash:
            raise InputError(f"{src}: already has topic {clash[0]}; it looks labelled already")
        try:
            header = reader.get_header()
        except _DAMAGE as err:
            raise LogFormatError(src, f"not a complete MCAP file ({_brief(err)})") from None
        w = McapWriter(fh, compression=CompressionType.ZSTD)
        w.start(profile=header.profile or "ros2", library="dynslam-jax")
        schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channel_ids = {
            cid: w.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), dict(c.metadata))
            for cid, c in summary.channels.items()
        }
        src_channel = next(c for c in summary.channels.values() if c.topic == read.topic)
        schema = summary.schemas[src_channel.schema_id]
        if is_cloud:
            out_schema = w.register_schema(POINT_CLOUD2, "ros2msg", MSGDEFS[POINT_CLOUD2].encode())
            encode = serialize_dynamic(POINT_CLOUD2, MSGDEFS[POINT_CLOUD2])[POINT_CLOUD2]
        else:
            out_schema = schema_ids[schema.id]
            encode = serialize_dynamic(schema.name, schema.data.decode())[schema.name]
        out = [w.register_channel(t, "cdr", out_schema) for t in new_topics]
        if params_json is not None:
            w.add_metadata("dynslam", {"params": params_json})
        ordinal = 0
        for sch, channel, message in _iter_raw(src, reader, None):
            w.add_message(channel_ids[channel.id], message.log_time, message.data, message.publish_time, message.sequence)
            if channel.topic != read.topic:
                continue
            k = rows.get(ordinal)
            ordinal += 1
            if k is None:
                continue  # a scan outside the odometry's span: not classified
            msg = decode(sch, channel, message)
            with _message_fields(src, channel, message):
                if is_cloud:
                    pts, ok = read.log.players()
                    extra = [_labelled_cloud(msg, pts[k][ok[k]], labels[k][ok[k]])]
                else:
                    extra = _labelled_scans(msg, labels[k])
            for cid, m in zip(out, extra):
                w.add_message(cid, message.log_time, encode(m), message.publish_time, message.sequence)
        try:
            for att in reader.iter_attachments():
                w.add_attachment(att.create_time, att.log_time, att.name, att.media_type, att.data)
            for meta in reader.iter_metadata():
                if meta.name != "dynslam":
                    w.add_metadata(meta.name, dict(meta.metadata))
        except _DAMAGE as err:
            raise LogFormatError(src, f"corrupt attachment or metadata ({_brief(err)})") from None
        w.finish()


def write_mcap_clouds(
    clouds: list[np.ndarray],
    stamps: np.ndarray,
    path: str | Path,
    *,
    poses: np.ndarray | None = None,
    topic: str = "/points",
    frame_id: str = "lidar",
    odom_frame: str = "odom",
) -> None:
    """Write point clouds (each (m_k, 3), sensor frame) as PointCloud2 (x, y, z float32) on
    ``topic``; with ``poses`` (n, 4, 4), the sensor poses as Odometry on /odom too."""
    from mcap_ros2.writer import Writer as Ros2Writer

    ns = _stamps_ns(stamps, str(path))
    zeros36 = [0.0] * 36
    with atomic_path(path, suffix=".mcap") as tmp, open(tmp, "wb") as fh:
        w = Ros2Writer(fh)
        pc2 = w.register_msgdef(POINT_CLOUD2, MSGDEFS[POINT_CLOUD2])
        odom_schema = w.register_msgdef(ODOMETRY, MSGDEFS[ODOMETRY]) if poses is not None else None
        fields = [{"name": n, "offset": 4 * i, "datatype": 7, "count": 1} for i, n in enumerate("xyz")]
        for k, cloud in enumerate(clouds):
            t = int(ns[k])
            stamp = {"sec": t // _NS, "nanosec": t % _NS}
            pts = np.ascontiguousarray(cloud, dtype="<f4")
            if poses is not None:
                q = tf.matrix_to_quat(poses[k, :3, :3])
                p = poses[k, :3, 3]
                w.write_message("/odom", odom_schema, {
                    "header": {"stamp": stamp, "frame_id": odom_frame},
                    "child_frame_id": frame_id,
                    "pose": {"pose": {"position": dict(zip("xyz", map(float, p))),
                                      "orientation": dict(zip("xyzw", map(float, q)))}, "covariance": zeros36},
                    "twist": {"twist": {"linear": {"x": 0.0, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}, "covariance": zeros36},
                }, log_time=t)
            w.write_message(topic, pc2, {
                "header": {"stamp": stamp, "frame_id": frame_id}, "height": 1, "width": len(pts),
                "fields": fields, "is_bigendian": False, "point_step": 12, "row_step": 12 * len(pts),
                "data": pts.tobytes(), "is_dense": True,
            }, log_time=t)
        w.finish()

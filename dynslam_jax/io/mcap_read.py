"""Reading ROS 2 MCAP files (``mcap`` + ``mcap-ros2-support``, no ROS installation).

This module opens the file and decodes its messages (:class:`McapSource`); what is read from
them -- topic selection, odometry, laser scans, point clouds -- is :mod:`.ros_read`, shared
with the rosbag reader. A truncated or corrupt file is a :class:`~dynslam_jax.LogFormatError`
with a one-line message.
"""

from __future__ import annotations

import contextlib
import io
import json
import struct
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from ..errors import LogFormatError
from ..log import LaserLog
from .ros_read import Catalog, CloudMessages, ScanRead, brief, read_clouds, read_scans, recording_kind

__all__ = [
    "McapSource",
    "open_mcap",
    "read_mcap_log",
    "read_mcap_scans",
    "read_mcap_cloud_messages",
    "mcap_kind",
    "mcap_topics",
    "GEOMETRY_METADATA",
]

#: Name of the metadata record in which :func:`~.mcap_write.write_mcap_log` keeps the exact
#: (float64) beam angles of its LaserScan topics (topic -> JSON list), which the messages hold
#: only as a float32 start and increment.
GEOMETRY_METADATA = "dynslam.scan_geometry"

# Errors the mcap and zstandard/lz4 libraries raise on a damaged file (lz4 raises RuntimeError).
try:
    from zstandard import ZstdError as _ZstdError
except ImportError:  # pragma: no cover - zstandard comes with mcap's zstd support
    class _ZstdError(Exception):
        pass
DAMAGE = (
    McapError, struct.error, EOFError, ValueError, KeyError, IndexError, UnicodeDecodeError, RuntimeError,
    _ZstdError, OverflowError, MemoryError, OSError,  # OSError: a seek past the end of a tiny file
)


@contextlib.contextmanager
def open_reader(path: Path):
    """(mcap reader, summary or None) of ``path``; damage is a LogFormatError."""
    try:
        fh = open(path, "rb")
    except OSError as err:
        raise LogFormatError(path, f"cannot read ({err.strerror or err})") from None
    with fh:
        try:
            reader = make_reader(fh)
            summary = reader.get_summary()
        except DAMAGE as err:
            raise LogFormatError(path, f"not a complete MCAP file (truncated or corrupt: {brief(err)})") from None
        yield reader, summary


def iter_raw(path: Path, reader, topics: list[str] | None) -> Iterator[tuple[Any, Any, Any]]:
    """(schema, channel, message) in log-time order; damage becomes a LogFormatError."""
    it = reader.iter_messages(topics=topics, log_time_order=True)
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except DAMAGE as err:
            raise LogFormatError(path, f"truncated or corrupt MCAP data ({brief(err)})") from None
        yield item


class Decoder:
    """Decodes the CDR messages of a file; failures are LogFormatErrors naming the topic."""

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
                self.path, f"topic {channel.topic}: message at log time {message.log_time} ns cannot be decoded ({brief(err)})"
            ) from None


def _catalog(path: Path, reader, summary) -> Catalog:
    if summary is not None:
        chans = summary.channels.values()
        schemas = summary.schemas
        types = {c.topic: (schemas[c.schema_id].name if c.schema_id in schemas else "") for c in chans}
        return Catalog(types, {c.topic: c.message_encoding for c in chans})
    types, encodings = {}, {}
    for schema, channel, _ in iter_raw(path, reader, None):  # an unindexed file: one pass
        types[channel.topic] = schema.name if schema is not None else ""
        encodings[channel.topic] = channel.message_encoding
    return Catalog(types, encodings)


class McapSource:
    """An open MCAP file as a :class:`~.ros_read.Source`."""

    encodings = ("cdr",)
    encoding_name = "ROS 2 'cdr'"

    def __init__(self, path: Path, reader, summary):
        self.path = path
        self.reader = reader
        self.summary = summary
        self.catalog = _catalog(path, reader, summary)
        self._decode = Decoder(path)
        self._geometry: dict[str, np.ndarray] | None = None

    def decoded(self, topics: list[str]) -> Iterator[tuple[str, int, Any]]:
        for schema, channel, message in iter_raw(self.path, self.reader, topics):
            yield channel.topic, message.log_time, self._decode(schema, channel, message)

    def exact_geometry(self, topic: str) -> np.ndarray | None:
        if self._geometry is None:
            self._geometry = {}
            if self.summary is not None and self.summary.metadata_indexes:
                try:
                    for meta in self.reader.iter_metadata():
                        if meta.name == GEOMETRY_METADATA:
                            for name, text in meta.metadata.items():
                                self._geometry[name] = np.asarray(json.loads(text), np.float64)
                except (*DAMAGE, TypeError) as err:
                    raise LogFormatError(self.path, f"corrupt {GEOMETRY_METADATA} metadata ({brief(err)})") from None
        return self._geometry.get(topic)


@contextlib.contextmanager
def open_mcap(path: str | Path) -> Iterator[McapSource]:
    """The MCAP file ``path``, open as a :class:`McapSource`."""
    path = Path(path)
    with open_reader(path) as (reader, summary):
        yield McapSource(path, reader, summary)


def mcap_topics(path: str | Path) -> dict[str, str]:
    """Topic -> message type of an MCAP file."""
    with open_mcap(path) as src:
        return dict(src.catalog.types)


def mcap_kind(path: str | Path, *, scan_topic: str = "", cloud_topic: str = "") -> str:
    """'scan' if the file is read as laser scans, 'cloud' as point clouds.

    A given topic decides; otherwise LaserScan topics win over PointCloud2 ones.
    """
    if scan_topic or cloud_topic:
        return "scan" if scan_topic else "cloud"
    with open_mcap(path) as src:
        return recording_kind(src)


def read_mcap_log(
    path: str | Path,
    *,
    max_range_m: float = 80.0,
    min_range_m: float = 0.0,
    scan_topic: str = "",
    odom_topic: str = "",
    odom_frame: str = "",
) -> LaserLog:
    """Read the LaserScan scans of a ROS 2 MCAP file with their odometry.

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
      The :class:`LaserLog` (laser poses in the odometry frame, stamps in seconds); see
      :mod:`.ros_read` for how scans, ranges and poses are read.
    """
    return read_mcap_scans(
        path, max_range_m=max_range_m, min_range_m=min_range_m, scan_topic=scan_topic,
        odom_topic=odom_topic, odom_frame=odom_frame,
    ).log


def read_mcap_scans(path: str | Path, **options: Any) -> ScanRead:
    """:func:`read_mcap_log`, also returning which scan messages the log holds."""
    with open_mcap(path) as src:
        return read_scans(src, **options)


def read_mcap_cloud_messages(path: str | Path, **options: Any) -> CloudMessages:
    """The PointCloud2 clouds of a ROS 2 MCAP file (:func:`.ros_read.read_clouds`; options
    ``max_range_m``, ``min_range_m``, ``cloud_topic``, ``odom_topic``, ``odom_frame``)."""
    with open_mcap(path) as src:
        return read_clouds(src, **options)

"""Reading ROS 1 ``.bag`` and ROS 2 ``.db3`` bags (``rosbags``: pure Python, no ROS installation).

This module opens the bag and decodes its messages (:class:`BagSource`); what is read from them
-- topic selection, odometry, laser scans, point clouds, and every error message -- is
:mod:`.ros_read`, the same as for MCAP files. A ROS 2 ``.db3`` file is read on its own (a bag
split into several files is several logs); a bag without message definitions (ROS 2 before
Iron) is decoded with the standard ROS 2 types. Writing labels back stays MCAP
(:func:`~.mcap_write.write_mcap_log`).
"""

from __future__ import annotations

import contextlib
import sqlite3
import struct
from pathlib import Path
from typing import Any, Iterator

from ..errors import LogFormatError
from ..log import LaserLog
from .ros_read import Catalog, CloudMessages, ScanRead, brief, read_clouds, read_scans, recording_kind

__all__ = ["BagSource", "is_bag_directory", "open_bag", "read_bag_log", "read_bag_scans", "read_bag_cloud_messages", "bag_kind", "BAG_SUFFIXES"]

#: Extensions read as bags: ROS 1 bags and ROS 2 sqlite3 storage files.
BAG_SUFFIXES = (".bag", ".db3")


def _damage() -> tuple[type[BaseException], ...]:
    """What rosbags and the layers under it raise on a damaged or foreign file."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    return (AnyReaderError, Reader1Error, Reader2Error, SerdeError, TypesysError, sqlite3.Error, struct.error,
            EOFError, ValueError, KeyError, IndexError, UnicodeDecodeError, AssertionError, OSError, RuntimeError)


class BagSource:
    """An open bag as a :class:`~.ros_read.Source`."""

    def __init__(self, path: Path, reader, damage: tuple[type[BaseException], ...]):
        self.path = path
        self.reader = reader
        self._damage = damage
        ros2 = reader.is2
        self.encodings = ("cdr",) if ros2 else ("ros1",)
        self.encoding_name = "ROS 2 'cdr'" if ros2 else "ROS 1"
        types: dict[str, str] = {}
        encodings: dict[str, str] = {}
        for c in reader.connections:
            types.setdefault(c.topic, c.msgtype)
            encodings.setdefault(c.topic, getattr(c.ext, "serialization_format", "ros1"))
        self.catalog = Catalog(types, encodings)

    def decoded(self, topics: list[str]) -> Iterator[tuple[str, int, Any]]:
        conns = [c for c in self.reader.connections if c.topic in topics]
        if not conns:  # rosbags reads every connection when given none
            return
        it = self.reader.messages(connections=conns)
        while True:
            try:
                conn, log_time, raw = next(it)
            except StopIteration:
                return
            except self._damage as err:
                raise LogFormatError(self.path, f"truncated or corrupt bag data ({brief(err)})") from None
            try:
                msg = self.reader.deserialize(raw, conn.msgtype)
            except Exception as err:  # generated deserialisers raise anything on bad bytes
                raise LogFormatError(
                    self.path, f"topic {conn.topic}: message at log time {log_time} ns cannot be decoded ({brief(err)})"
                ) from None
            yield conn.topic, log_time, msg

    def exact_geometry(self, topic: str) -> None:
        return None  # bags carry the LaserScan's float32 geometry only


def is_bag_directory(path: str | Path) -> bool:
    """A ROS 2 bag as ``ros2 bag record`` writes it: a directory holding ``metadata.yaml`` and its
    storage files (sqlite3 ``.db3`` or ``.mcap``). It is one log, read as a bag."""
    path = Path(path)
    return path.is_dir() and (path / "metadata.yaml").is_file()


@contextlib.contextmanager
def open_bag(path: str | Path) -> Iterator[BagSource]:
    """The bag ``path`` (``.bag``: ROS 1, ``.db3``: ROS 2, or a ROS 2 bag directory, sqlite3 or MCAP
    storage), open as a :class:`BagSource`."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    damage = _damage()
    bag_dir = is_bag_directory(path)
    if not (path.is_file() or bag_dir):
        raise LogFormatError(path, "no such file" if not path.exists() else
                             "not a file (expected a .bag or .db3 file, or a ROS 2 bag directory with metadata.yaml)")
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except damage as err:
        kind = ("ROS 1 bag" if path.suffix.lower() == ".bag" else "ROS 2 bag directory" if bag_dir
                else "ROS 2 bag (sqlite3 .db3)")
        raise LogFormatError(path, f"not a complete {kind} (truncated or corrupt: {brief(err)})") from None
    try:
        yield BagSource(path, reader, damage)
    finally:
        with contextlib.suppress(*damage):
            reader.close()


def bag_kind(path: str | Path, *, scan_topic: str = "", cloud_topic: str = "") -> str:
    """'scan' if the bag is read as laser scans, 'cloud' as point clouds (as for MCAP)."""
    if scan_topic or cloud_topic:
        return "scan" if scan_topic else "cloud"
    with open_bag(path) as src:
        return recording_kind(src)


def read_bag_log(
    path: str | Path,
    *,
    max_range_m: float = 80.0,
    min_range_m: float = 0.0,
    scan_topic: str = "",
    odom_topic: str = "",
    odom_frame: str = "",
) -> LaserLog:
    """Read the LaserScan scans of a ROS 1 or ROS 2 bag with their odometry.

    The same options, topic selection, odometry (Odometry or tf) and errors as
    :func:`~.mcap_read.read_mcap_log`.
    """
    return read_bag_scans(
        path, max_range_m=max_range_m, min_range_m=min_range_m, scan_topic=scan_topic,
        odom_topic=odom_topic, odom_frame=odom_frame,
    ).log


def read_bag_scans(path: str | Path, **options: Any) -> ScanRead:
    """:func:`read_bag_log`, also returning which scan messages the log holds."""
    with open_bag(path) as src:
        return read_scans(src, **options)


def read_bag_cloud_messages(path: str | Path, **options: Any) -> CloudMessages:
    """The PointCloud2 clouds of a bag (:func:`.ros_read.read_clouds`)."""
    with open_bag(path) as src:
        return read_clouds(src, **options)

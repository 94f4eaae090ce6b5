"""A ROS recording whatever its container (:class:`Source`: its topics and decoded messages),
topic selection, message stamps and frames: what the MCAP and bag readers and
:mod:`.ros_read` share."""

from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path
from typing import Any, Iterator, Protocol

import numpy as np

from ..errors import LogFormatError

__all__ = ["LASER_SCAN", "ODOMETRY", "TF_MESSAGE", "TF_TYPES", "POINT_CLOUD2", "NS", "brief", "Catalog", "Source",
           "message_fields", "pick_topic", "recording_kind", "header_stamp", "frame_name"]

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


def header_stamp(header, log_time_ns: int) -> float:
    """Header stamp in seconds; the log time where the stamp is unset (zero)."""
    sec, nsec = int(header.stamp.sec), int(header.stamp.nanosec)
    if sec == 0 and nsec == 0:
        return log_time_ns / NS
    return sec + nsec / NS


def frame_name(name: str) -> str:
    return name.lstrip("/")  # ROS 1 style '/odom' names the same frame as 'odom'



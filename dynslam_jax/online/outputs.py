"""Where ``dynslam stream`` sends labelled scans: an MCAP written as they are produced.

Every output has ``scan(labelled, pose)`` (one labelled scan and the laser pose to show it at),
``grid(occupancy_grid, stamp)`` (the online map) and ``close(ok)``. :class:`McapOutput` encodes
LaserScans as the MCAP writer of :mod:`dynslam_jax.io.mcap_write` does (``scan_message``,
``split_ranges``: the other beams +inf) and hands each message to the writer at once, in a
temporary file beside the output that is renamed onto it when the stream ends (after an
error or Ctrl-C nothing is left). The live view is :mod:`.live`.
"""

from __future__ import annotations

import contextlib
import struct
from pathlib import Path

import numpy as np

from .. import transforms as tf
from ..errors import InputError
from ..io.atomic import atomic_path
from ..io.mcap_write import DYNAMIC_TOPIC, STATIC_TOPIC, scan_message, split_ranges, stamps_ns
from ..io.ros_read import LASER_SCAN, TF_MESSAGE
from ..io.ros2_msgs import MSGDEFS
from ..mapping.grid import OccupancyGrid, probabilities
from .stream import LabelledScan

__all__ = ["McapOutput", "OCCUPANCY_GRID", "OCCUPANCY_GRID_MSGDEF", "occupancy_values", "encode_occupancy_grid"]

OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
_SEP = "=" * 80
OCCUPANCY_GRID_MSGDEF = "\n".join([
    "# This represents a 2-D grid map\nstd_msgs/Header header\nMapMetaData info\nint8[] data",
    f"{_SEP}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id",
    f"{_SEP}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec",
    f"{_SEP}\nMSG: nav_msgs/MapMetaData\nbuiltin_interfaces/Time map_load_time\nfloat32 resolution\n"
    "uint32 width\nuint32 height\ngeometry_msgs/Pose origin",
    f"{_SEP}\nMSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
    f"{_SEP}\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z",
    f"{_SEP}\nMSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
]) + "\n"
_NS = 1_000_000_000
SCAN_TOPIC, TF_TOPIC, TF_STATIC_TOPIC, MAP_TOPIC = "/scan", "/tf", "/tf_static", "/map"


def occupancy_values(grid: OccupancyGrid) -> np.ndarray:
    """(H, W) int8 in nav_msgs/OccupancyGrid's convention: occupancy probability in percent,
    -1 for cells no beam reached. Row 0 is the lowest y (as the message's data)."""
    seen = (grid.hits + grid.misses) > 0
    return np.where(seen, np.rint(100 * probabilities(grid)), -1).astype(np.int8)


def _stamp(ns: int) -> dict:
    return {"sec": ns // _NS, "nanosec": ns % _NS}


def _encoder(name: str, msgdef: str):
    from mcap_ros2._dynamic import serialize_dynamic

    return serialize_dynamic(name, msgdef)[name]


def encode_occupancy_grid(grid: OccupancyGrid, ns: int, frame_id: str) -> bytes:
    """CDR bytes of a nav_msgs/OccupancyGrid of ``grid``.

    The generic encoder writes an int8[] element by element (a quarter of a second for a
    million-cell map), so the message is encoded with no data, whose last field is then the
    array's uint32 length (4-aligned after the float64 origin), replaced by the length and the
    cells' bytes.
    """
    h, w = grid.hits.shape
    head = _encoder(OCCUPANCY_GRID, OCCUPANCY_GRID_MSGDEF)({
        "header": {"stamp": _stamp(ns), "frame_id": frame_id},
        "info": {"map_load_time": _stamp(ns), "resolution": float(grid.resolution_m), "width": int(w), "height": int(h),
                 "origin": {"position": {"x": float(grid.origin_xy_m[0]), "y": float(grid.origin_xy_m[1]), "z": 0.0},
                            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}},
        "data": [],
    })
    cells = occupancy_values(grid).tobytes()
    return head[:-4] + struct.pack("<I", len(cells)) + cells


class McapOutput:
    """A ROS 2 MCAP of the stream: /scan, /scan/static, /scan/dynamic (sensor_msgs/LaserScan),
    /tf (odom -> base_link, the laser pose the scan is shown at), /tf_static (base_link ->
    laser, identity) and, when mapping, /map (nav_msgs/OccupancyGrid in the odom frame).
    Chunked, indexed and finished with a summary (it opens in Foxglove).

    Raises:
      InputError: unevenly spaced beams (a LaserScan cannot hold them).
      OutputError: the output cannot be written there.
    """

    def __init__(self, path: str | Path, beam_angles_rad: np.ndarray, *, range_min_m: float = 0.0,
                 range_max_m: float = 80.0, params_json: str | None = None, source: str = "<stream>",
                 odom_frame: str = "odom", base_frame: str = "base_link", laser_frame: str = "laser"):
        from mcap.writer import CompressionType
        from mcap.writer import Writer as McapWriter

        angles = np.asarray(beam_angles_rad, np.float64)
        if len(angles) > 1 and not np.allclose(np.diff(angles), (angles[-1] - angles[0]) / (len(angles) - 1), atol=1e-7):
            raise InputError(f"{source}: beam angles are not evenly spaced; a LaserScan cannot hold them")
        self.angles, self.range_min_m, self.range_max_m, self.source = angles, range_min_m, range_max_m, source
        self.frames = (odom_frame, base_frame, laser_frame)
        self._stack = contextlib.ExitStack()
        tmp = self._stack.enter_context(atomic_path(path, suffix=".mcap"))
        self._fh = self._stack.enter_context(open(tmp, "wb"))
        self._w = McapWriter(self._fh, compression=CompressionType.ZSTD)
        self._w.start(profile="ros2", library="dynslam-jax stream")
        defs = {LASER_SCAN: MSGDEFS[LASER_SCAN], TF_MESSAGE: MSGDEFS[TF_MESSAGE], OCCUPANCY_GRID: OCCUPANCY_GRID_MSGDEF}
        schema = {name: self._w.register_schema(name, "ros2msg", text.encode()) for name, text in defs.items()}
        self._encode = {name: _encoder(name, text) for name, text in defs.items() if name != OCCUPANCY_GRID}
        kinds = {SCAN_TOPIC: LASER_SCAN, STATIC_TOPIC: LASER_SCAN, DYNAMIC_TOPIC: LASER_SCAN, TF_TOPIC: TF_MESSAGE,
                 TF_STATIC_TOPIC: TF_MESSAGE, MAP_TOPIC: OCCUPANCY_GRID}
        self._channel = {topic: self._w.register_channel(topic, "cdr", schema[kind]) for topic, kind in kinds.items()}
        self._kind = kinds
        if params_json is not None:
            self._w.add_metadata("dynslam", {"params": params_json})
        self._first = True
        self.messages = 0

    def _ns(self, stamp: float) -> int:
        return int(stamps_ns(np.array([stamp]), self.source)[0])

    def _write(self, topic: str, data: dict | bytes, ns: int) -> None:
        if isinstance(data, dict):
            data = self._encode[self._kind[topic]](data)
        self._w.add_message(self._channel[topic], log_time=ns, data=data, publish_time=ns)
        self.messages += 1

    def scan(self, s: LabelledScan, pose: np.ndarray) -> None:
        odom, base, laser = self.frames
        ns = self._ns(s.stamp)
        if self._first:
            self._write(TF_STATIC_TOPIC, {"transforms": [{
                "header": {"stamp": _stamp(ns), "frame_id": base}, "child_frame_id": laser,
                "transform": {"translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                              "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}]}, ns)
            self._first = False
        q = tf.yaw_to_quat(np.array([pose[2]]))[0]
        self._write(TF_TOPIC, {"transforms": [{
            "header": {"stamp": _stamp(ns), "frame_id": odom}, "child_frame_id": base,
            "transform": {"translation": {"x": float(pose[0]), "y": float(pose[1]), "z": 0.0},
                          "rotation": {"x": 0.0, "y": 0.0, "z": float(q[2]), "w": float(q[3])}}}]}, ns)
        header = {"stamp": _stamp(ns), "frame_id": laser}
        ranges = np.where(s.valid, s.ranges_m, np.float32(np.inf)).astype(np.float32)
        static, dynamic = split_ranges(ranges, s.labels)
        for topic, r in ((SCAN_TOPIC, ranges), (STATIC_TOPIC, static), (DYNAMIC_TOPIC, dynamic)):
            self._write(topic, scan_message(header, self.angles, r, self.range_min_m, self.range_max_m), ns)

    def grid(self, g: OccupancyGrid, stamp: float) -> None:
        ns = self._ns(stamp)
        self._write(MAP_TOPIC, encode_occupancy_grid(g, ns, self.frames[0]), ns)

    def close(self, ok: bool = True) -> None:
        """Finish the file and rename it onto the output (``ok``), or remove it (nothing is left)."""
        if ok:
            self._w.finish()
            self._stack.close()
        else:
            self._stack.__exit__(InputError, InputError("the stream did not finish"), None)

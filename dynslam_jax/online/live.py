"""A live view of the stream in Foxglove: a Foxglove SDK WebSocket server (``foxglove-sdk``, the
optional ``live`` extra) that Foxglove opens as a "Foxglove WebSocket" connection.

Channels (Foxglove's own schemas, protobuf-encoded by the SDK):

* ``/scan/static``, ``/scan/dynamic`` -- ``foxglove.LaserScan`` in the ``laser`` frame, the
  other beams NaN (Foxglove draws only finite ranges);
* ``/tf`` -- ``foxglove.FrameTransforms``: odom -> laser, the pose the scan is shown at;
* ``/pose`` -- ``foxglove.PoseInFrame`` of the laser in the odom frame;
* ``/map`` -- ``foxglove.Grid`` (one int8 field ``occupancy``: percent, -1 unknown; row 0 at
  the origin, the lowest y) in the odom frame, when mapping.

Same interface as :class:`~dynslam_jax.online.outputs.McapOutput`: ``scan``, ``grid``, ``close``.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from ..errors import ConfigError, OutputError
from ..mapping.grid import OccupancyGrid
from .outputs import occupancy_values
from .stream import LabelledScan

__all__ = ["LiveView", "TOPICS"]

TOPICS = {"/scan/static": "foxglove.LaserScan", "/scan/dynamic": "foxglove.LaserScan",
          "/tf": "foxglove.FrameTransforms", "/pose": "foxglove.PoseInFrame", "/map": "foxglove.Grid"}


def _ns(stamp: float) -> int:
    """Nanoseconds of a stamp (stamps before 0, e.g. sequence numbers shifted, clamp to 0)."""
    return max(int(round(stamp * 1e9)), 0)


def _foxglove():
    try:
        import foxglove
        import foxglove.channels
        import foxglove.messages
    except ImportError:
        raise ConfigError("the live view (--serve) needs the Foxglove SDK: pip install 'dynslam-jax[live]'") from None
    return foxglove


class LiveView:
    """Serve the labelled scans, the pose and the map on ``ws://host:port`` (port 0: any free
    port; :attr:`port` says which).

    Raises:
      ConfigError: the ``live`` extra is not installed.
      OutputError: the server cannot listen there (the port is taken, the address is not local).
    """

    def __init__(self, beam_angles_rad: np.ndarray, *, host: str = "127.0.0.1", port: int = 8765,
                 name: str = "dynslam stream", odom_frame: str = "odom", laser_frame: str = "laser"):
        fg = _foxglove()
        ch, m = fg.channels, fg.messages
        self._m = m
        angles = np.asarray(beam_angles_rad, np.float64)
        self.start_angle, self.end_angle = float(angles[0]), float(angles[-1])
        self.odom_frame, self.laser_frame = odom_frame, laser_frame
        self.context = fg.Context()
        self._subscribed = threading.Condition()
        self._subscriptions: set[tuple[int, int]] = set()  # (client id, channel id)

        class Subscriptions(fg.ServerListener):
            def on_subscribe(inner, client, channel) -> None:  # noqa: N805 (the listener's self)
                with self._subscribed:
                    self._subscriptions.add((client.id, channel.id))
                    self._subscribed.notify_all()

            def on_unsubscribe(inner, client, channel) -> None:  # noqa: N805
                with self._subscribed:
                    self._subscriptions.discard((client.id, channel.id))

        self._listener = Subscriptions()
        try:
            self.server = fg.start_server(name=name, host=host, port=port, context=self.context,
                                          server_listener=self._listener)
        except (RuntimeError, OSError) as err:
            raise OutputError(f"{host}:{port}: cannot serve the live view ({err}); expected a free local port (--port)") from None
        self.host = host
        self._static = ch.LaserScanChannel("/scan/static", context=self.context)
        self._dynamic = ch.LaserScanChannel("/scan/dynamic", context=self.context)
        self._tf = ch.FrameTransformsChannel("/tf", context=self.context)
        self._pose = ch.PoseInFrameChannel("/pose", context=self.context)
        self._map = ch.GridChannel("/map", context=self.context)
        self._identity = m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def wait_for_client(self, timeout_s: float, subscriptions: int = 1) -> bool:
        """Wait up to ``timeout_s`` until clients hold ``subscriptions`` subscriptions to
        channels (live messages are not kept for clients that come later); True if they do."""
        with self._subscribed:
            return self._subscribed.wait_for(lambda: len(self._subscriptions) >= subscriptions, timeout_s)

    def _time(self, stamp: float):
        ns = _ns(stamp)
        return self._m.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    def _scan_message(self, ranges: np.ndarray, ts):
        return self._m.LaserScan(timestamp=ts, frame_id=self.laser_frame, start_angle=self.start_angle,
                                 end_angle=self.end_angle, ranges=ranges.astype(np.float64).tolist())

    def scan_messages(self, s: LabelledScan, pose: np.ndarray) -> dict:
        """The messages of one labelled scan, by topic (what :meth:`scan` logs)."""
        m, ts = self._m, self._time(s.stamp)
        r = np.asarray(s.ranges_m, np.float64)
        static = np.where(s.labels == 0, r, np.nan)
        dynamic = np.where(s.labels == 1, r, np.nan)
        half = 0.5 * float(pose[2])
        q = m.Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))
        at = m.Vector3(x=float(pose[0]), y=float(pose[1]), z=0.0)
        return {
            "/scan/static": self._scan_message(static, ts),
            "/scan/dynamic": self._scan_message(dynamic, ts),
            "/tf": m.FrameTransforms(transforms=[m.FrameTransform(
                timestamp=ts, parent_frame_id=self.odom_frame, child_frame_id=self.laser_frame, translation=at,
                rotation=q)]),
            "/pose": m.PoseInFrame(timestamp=ts, frame_id=self.odom_frame, pose=m.Pose(position=at, orientation=q)),
        }

    def scan(self, s: LabelledScan, pose: np.ndarray) -> None:
        msgs = self.scan_messages(s, pose)
        ns = _ns(s.stamp)
        # the transform first, so that a viewer can place the scans that follow
        self._tf.log(msgs["/tf"], log_time=ns)
        self._pose.log(msgs["/pose"], log_time=ns)
        self._static.log(msgs["/scan/static"], log_time=ns)
        self._dynamic.log(msgs["/scan/dynamic"], log_time=ns)

    def grid_message(self, g: OccupancyGrid, stamp: float):
        m = self._m
        h, w = g.hits.shape
        return m.Grid(
            timestamp=self._time(stamp), frame_id=self.odom_frame,
            pose=m.Pose(position=m.Vector3(x=float(g.origin_xy_m[0]), y=float(g.origin_xy_m[1]), z=0.0),
                        orientation=self._identity),
            column_count=int(w), cell_size=m.Vector2(x=float(g.resolution_m), y=float(g.resolution_m)),
            row_stride=int(w), cell_stride=1,
            fields=[m.PackedElementField(name="occupancy", offset=0, type=m.PackedElementFieldNumericType.Int8)],
            data=occupancy_values(g).tobytes(),
        )

    def grid(self, g: OccupancyGrid, stamp: float) -> None:
        self._map.log(self.grid_message(g, stamp), log_time=_ns(stamp))

    def close(self, ok: bool = True) -> None:
        self.server.stop()

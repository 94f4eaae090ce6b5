"""Odometry of a ROS recording: a nav_msgs/Odometry topic (plus the static child -> sensor
transform from /tf_static) or the /tf chain from the sensor frame up to the odometry frame,
interpolated at the scans' stamps (see :mod:`.ros_read`)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from .. import se2
from .. import transforms as tf
from ..errors import LogFormatError
from .ros_source import ODOMETRY, TF_TYPES, Catalog, Source, frame_name, header_stamp, message_fields, pick_topic

__all__ = ["Edge", "Odometry", "is_tf_topic", "load_odometry", "in_span", "sorted_unique", "check_finite_poses"]


@dataclasses.dataclass(eq=False)
class Edge:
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


class Odometry:
    """Sensor poses in the odometry frame at given times, from Odometry messages or tf."""

    def __init__(self, path: Path):
        self.path = path
        self.static: dict[str, Edge] = {}
        self.dynamic: dict[str, Edge] = {}
        self.odom: Edge | None = None  # pose of odom_child in the odometry topic's frame
        self.odom_child = ""
        self.kind = ""

    def add_tf(self, msg, *, static: bool) -> None:
        table = self.static if static else self.dynamic
        for tr in msg.transforms:
            child = frame_name(tr.child_frame_id)
            edge = table.get(child)
            if edge is None:
                edge = table[child] = Edge(frame_name(tr.header.frame_id), [], [], [])
            t, q = tr.transform.translation, tr.transform.rotation
            edge.times.append(header_stamp(tr.header, 0))
            edge.trans.append(np.array([t.x, t.y, t.z]))
            edge.quats.append(np.array([q.x, q.y, q.z, q.w]))

    def add_odometry(self, msg, log_time: int) -> None:
        if self.odom is None:
            self.odom = Edge(frame_name(msg.header.frame_id), [], [], [])
            self.odom_child = frame_name(msg.child_frame_id)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.odom.times.append(header_stamp(msg.header, log_time))
        self.odom.trans.append(np.array([p.x, p.y, p.z]))
        self.odom.quats.append(np.array([q.x, q.y, q.z, q.w]))

    def _chain(self, start: str, stop: str, *, dynamic_ok: bool) -> list[Edge]:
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

    def edges_for(self, sensor_frame: str, odom_frame: str) -> list[Edge]:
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

    def _moving(self, edge: Edge) -> bool:
        return edge is self.odom or any(edge is e for e in self.dynamic.values())

    def span(self, edges: list[Edge]) -> tuple[float, float]:
        """The time span in which every moving edge of ``edges`` has samples."""
        lo, hi = -math.inf, math.inf
        for e in edges:
            if self._moving(e):
                t = np.asarray(e.times)
                lo, hi = max(lo, t.min()), min(hi, t.max())
        return lo, hi

    def poses_se2(self, edges: list[Edge], times: np.ndarray) -> np.ndarray:
        """(Q, 3) planar sensor poses at ``times``; each edge interpolated in SE(2)."""
        pose = np.zeros((len(times), 3))
        for e in reversed(edges):  # from the odometry frame down to the sensor
            t, tr, q = e.arrays()
            samples = tf.se3_to_se2(tf.se3_from(tr, q))
            pose = se2.compose(pose, se2.interpolate(t, samples, times))
        return pose

    def poses_se3(self, edges: list[Edge], times: np.ndarray) -> np.ndarray:
        """(Q, 4, 4) sensor poses at ``times``; each edge by linear + slerp interpolation."""
        pose = np.broadcast_to(np.eye(4), (len(times), 4, 4)).copy()
        for e in reversed(edges):
            t, tr, q = e.arrays()
            pose = pose @ tf.se3_interpolate(t, tr, q, times)
        return pose


def is_tf_topic(cat: Catalog, name: str) -> bool:
    return cat.types.get(name) in TF_TYPES


def load_odometry(src: Source, odom_topic: str, *, required: bool) -> Odometry | None:
    """Read the odometry source: an Odometry topic, or /tf (a given tf topic), + /tf_static."""
    cat, path = src.catalog, src.path
    odo = Odometry(path)
    topic = pick_topic(src, odom_topic, (ODOMETRY, *TF_TYPES), "odom-topic") if odom_topic else None
    if topic is None:
        topic = pick_topic(src, "", (ODOMETRY,), "odom-topic")
    if topic is None and is_tf_topic(cat, "/tf"):
        topic = "/tf"
    if topic is None:
        if required:
            raise LogFormatError(
                path, f"no odometry: no {ODOMETRY} topic and no /tf; the file has: {cat.listing()}"
            )
        return None
    odo.kind = "odometry" if cat.types[topic] == ODOMETRY else "tf"
    topics = [topic]
    if is_tf_topic(cat, "/tf_static") and topic != "/tf_static":
        topics.append("/tf_static")
    if odo.kind == "odometry" and is_tf_topic(cat, "/tf"):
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


def in_span(path: Path, stamps: np.ndarray, span: tuple[float, float], what: str) -> np.ndarray:
    keep = (stamps >= span[0]) & (stamps <= span[1])
    if not keep.any():
        raise LogFormatError(
            path, f"no {what} lies within the odometry's time span [{span[0]:.3f}, {span[1]:.3f}] s "
            f"(scans from {stamps.min():.3f} to {stamps.max():.3f} s)"
        )
    return keep


def sorted_unique(path: Path, stamps: np.ndarray, what: str) -> np.ndarray:
    order = np.argsort(stamps, kind="stable")
    s = stamps[order]
    if np.any(s[1:] <= s[:-1]):
        k = int(np.argmax(s[1:] <= s[:-1]))
        raise LogFormatError(path, f"two {what} messages have the same header stamp {s[k]:.9f} s")
    return order


def check_finite_poses(path: Path, poses: np.ndarray) -> None:
    if not np.all(np.isfinite(poses)):
        k = int(np.argmax(~np.all(np.isfinite(poses.reshape(len(poses), -1)), axis=1)))
        raise LogFormatError(path, f"the odometry gives a NaN or infinite pose for scan {k + 1}; expected finite poses")



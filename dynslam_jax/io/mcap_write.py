"""Writing ROS 2 MCAP files: a LaserLog as a recording, a labelled copy of an input, clouds.

:func:`write_mcap_log` (a LaserLog as a ROS 2 MCAP: LaserScan, Odometry, tf) and
:func:`write_labelled_copy` (a copy of an input MCAP with the labels added as new topics) and
:func:`write_mcap_clouds` (PointCloud2, for tests and examples) write in log-time order, with
full message definitions, finished with a summary and index, and atomically.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from .. import transforms as tf
from ..errors import InputError, LogFormatError
from ..log import LaserLog
from .atomic import atomic_path
from .mcap_read import DAMAGE, GEOMETRY_METADATA, Decoder, iter_raw, open_reader
from .ros2_msgs import MSGDEFS
from .ros_read import (LASER_SCAN, NS, ODOMETRY, POINT_CLOUD2, TF_MESSAGE, CloudRead, ScanRead, brief, cloud_xyz,
                       message_fields)

__all__ = ["write_mcap_log", "write_labelled_copy", "write_mcap_clouds", "STATIC_TOPIC", "DYNAMIC_TOPIC",
           "PERMANENT_TOPIC", "TRANSIENT_TOPIC", "LABELLED_SUFFIX", "scan_message", "split_ranges", "stamps_ns"]

STATIC_TOPIC = "/scan/static"
DYNAMIC_TOPIC = "/scan/dynamic"
PERMANENT_TOPIC = "/scan/permanent"  # map labels 0: the beams a map should be built from
TRANSIENT_TOPIC = "/scan/transient"  # map labels 1: not a permanent part of the world
LABELLED_SUFFIX = "/labelled"  # a cloud topic's labelled copy: <topic>/labelled
_NS = NS


def _time(stamp_s: float) -> dict:
    ns = int(round(stamp_s * _NS))
    return {"sec": ns // _NS, "nanosec": ns % _NS}


def stamps_ns(stamps: np.ndarray, what: str) -> np.ndarray:
    """Stamps in seconds as int64 nanoseconds (MCAP's log times); negative ones are an InputError
    naming ``what``."""
    ns = np.round(np.asarray(stamps, np.float64) * _NS).astype(np.int64)
    if ns.size and ns.min() < 0:
        raise InputError(f"{what}: time stamps must not be negative for MCAP (first {stamps[0]:g} s)")
    return ns


def _increment(angles: np.ndarray) -> float:
    n = len(angles)
    return float((angles[-1] - angles[0]) / (n - 1)) if n > 1 else 0.0


def scan_message(header: dict, angles: np.ndarray, ranges: np.ndarray, range_min: float, range_max: float) -> dict:
    """A sensor_msgs/LaserScan message (a dict for mcap-ros2-support) of ``ranges`` (metres; +inf
    no return) over evenly spaced ``angles`` (radians)."""
    inc = _increment(angles)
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


def split_ranges(ranges: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ranges of the static and of the dynamic beams; the other beams +inf (REP 117: no return)."""
    r = np.asarray(ranges, np.float32)
    inf = np.float32(np.inf)
    return np.where(labels == 0, r, inf), np.where(labels == 1, r, inf)


def write_mcap_log(
    log: LaserLog,
    path: str | Path,
    *,
    labels: np.ndarray | None = None,
    map_labels: np.ndarray | None = None,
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
    ``labels`` (n_scans, n_beams) int8, /scan/static and /scan/dynamic are added, and with
    ``map_labels`` /scan/permanent and /scan/transient. Beam angles
    must be evenly spaced (LaserScan stores a start and an increment). A LaserScan holds them
    as float32; the float64 angles go into a metadata record too
    (:data:`~.mcap_read.GEOMETRY_METADATA`), from which the reader takes them, so that a log
    and its conversion give the same labels.
    """
    from mcap_ros2.writer import Writer as Ros2Writer

    angles = np.asarray(log.beam_angles_rad, np.float64)
    if len(angles) > 1 and not np.allclose(np.diff(angles), (angles[-1] - angles[0]) / (len(angles) - 1), atol=1e-7):
        raise InputError(f"{log.source}: beam angles are not evenly spaced; a LaserScan cannot hold them")
    for lab in (labels, map_labels):
        if lab is not None and lab.shape != log.ranges_m.shape:
            raise InputError(f"labels have shape {lab.shape}, the log {log.ranges_m.shape}")
    ns = stamps_ns(log.stamps, log.source)
    ranges = np.where(log.valid, log.ranges_m, np.float32(np.inf)).astype(np.float32)
    quats = tf.yaw_to_quat(log.laser_poses[:, 2])
    zeros36 = [0.0] * 36
    with atomic_path(path, suffix=".mcap") as tmp, open(tmp, "wb") as fh:
        w = Ros2Writer(fh)
        schemas = {name: w.register_msgdef(name, text) for name, text in MSGDEFS.items() if name != POINT_CLOUD2}
        if params_json is not None:
            w.add_metadata("dynslam", {"params": params_json})
        geometry = json.dumps([float(a) for a in angles])  # repr: exact float64
        scan_topics = (["/scan"] + ([STATIC_TOPIC, DYNAMIC_TOPIC] if labels is not None else [])
                       + ([PERMANENT_TOPIC, TRANSIENT_TOPIC] if map_labels is not None else []))
        w.add_metadata(GEOMETRY_METADATA, {t: geometry for t in scan_topics})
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
            w.write_message("/scan", schemas[LASER_SCAN], scan_message(header, angles, ranges[k], range_min_m, range_max_m), log_time=t)
            for lab, topics in ((labels, (STATIC_TOPIC, DYNAMIC_TOPIC)), (map_labels, (PERMANENT_TOPIC, TRANSIENT_TOPIC))):
                if lab is not None:
                    for topic, part in zip(topics, split_ranges(ranges[k], lab[k])):
                        w.write_message(topic, schemas[LASER_SCAN], scan_message(header, angles, part, range_min_m,
                                                                               range_max_m), log_time=t)
        w.finish()


def _as_dict(obj) -> Any:
    """A decoded ROS 2 message as plain dicts/lists, for re-encoding."""
    if hasattr(obj, "__slots__"):
        return {name: _as_dict(getattr(obj, name)) for name in obj.__slots__}
    if isinstance(obj, list):
        return [_as_dict(v) for v in obj]
    return obj


def _labelled_scans(msg, *label_rows: np.ndarray) -> list[dict]:
    """Copies of a LaserScan with only the beams of each label (0, then 1) of each row kept."""
    base = _as_dict(msg)
    out = []
    for row in label_rows:
        out += [{**base, "ranges": part.tolist()} for part in split_ranges(np.asarray(msg.ranges, np.float32), row)]
    return out


def _labelled_cloud(msg, points: np.ndarray, labels: np.ndarray, map_labels: np.ndarray | None = None) -> dict:
    """A PointCloud2 of ``points`` (n, 3) float32 with an int8 ``label`` field (16-byte points),
    and an int8 ``map_label`` field after it with ``map_labels``; dense unless a point is NaN or
    infinite."""
    names, formats, offsets = ["x", "y", "z", "label"], ["<f4", "<f4", "<f4", "i1"], [0, 4, 8, 12]
    if map_labels is not None:
        names, formats, offsets = names + ["map_label"], formats + ["i1"], offsets + [13]
    rec = np.zeros(len(points), np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": 16}))
    rec["x"], rec["y"], rec["z"], rec["label"] = points[:, 0], points[:, 1], points[:, 2], labels
    if map_labels is not None:
        rec["map_label"] = map_labels
    fields = [{"name": n, "offset": o, "datatype": 7, "count": 1} for n, o in (("x", 0), ("y", 4), ("z", 8))]
    fields += [{"name": n, "offset": o, "datatype": 1, "count": 1} for n, o in zip(names[3:], offsets[3:])]
    return {
        "header": _as_dict(msg.header), "height": 1, "width": len(points), "fields": fields,
        "is_bigendian": False, "point_step": 16, "row_step": 16 * len(points),
        "data": rec.tobytes(), "is_dense": bool(np.isfinite(points).all()),
    }


def write_labelled_copy(
    src: str | Path,
    dst: str | Path,
    read: ScanRead | CloudRead,
    labels: np.ndarray,
    *,
    map_labels: np.ndarray | None = None,
    params_json: str | None = None,
    point_labels: list | None = None,
    point_map_labels: list | None = None,
) -> None:
    """Copy the MCAP ``src`` to ``dst`` message by message (log-time order, every schema,
    channel, attachment and metadata record) and add the labels.

    For laser scans (``read`` a :class:`ScanRead`, labels (n_scans, n_beams)): after each
    classified scan, a copy on /scan/static with only its static beams and one on /scan/dynamic
    with only its dynamic beams (the other beams +inf), at the same log time; with ``map_labels``
    also /scan/permanent and /scan/transient (the map labels 0 and 1). For clouds (a
    :class:`CloudRead`, labels (n_scans, n_players)): a PointCloud2 on ``<topic>/labelled``
    with a ``label`` field (0 static, 1 dynamic): every point of the input cloud in its order
    with ``point_labels`` (per scan (m_all,) int8, -1 for points not read), or without them
    the players only; with map labels (``point_map_labels`` for every point, ``map_labels`` for
    the players) a ``map_label`` field too.
    """
    from mcap_ros2._dynamic import serialize_dynamic

    src, dst = Path(src), Path(dst)
    rows = {int(o): k for k, o in enumerate(read.ordinals)}
    is_cloud = isinstance(read, CloudRead)
    new_topics = ([read.topic + LABELLED_SUFFIX] if is_cloud else
                  [STATIC_TOPIC, DYNAMIC_TOPIC] + ([PERMANENT_TOPIC, TRANSIENT_TOPIC] if map_labels is not None else []))
    decode = Decoder(src)
    with open_reader(src) as (reader, summary), atomic_path(dst, suffix=".mcap") as tmp, open(tmp, "wb") as fh:
        if summary is None:
            raise LogFormatError(src, "has no summary section; re-index it (mcap recover) before labelling a copy")
        clash = [t for t in new_topics if t in {c.topic for c in summary.channels.values()}]
        if clash:
            raise InputError(f"{src}: already has topic {clash[0]}; it looks labelled already")
        try:
            header = reader.get_header()
        except DAMAGE as err:
            raise LogFormatError(src, f"not a complete MCAP file ({brief(err)})") from None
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
        for sch, channel, message in iter_raw(src, reader, None):
            w.add_message(channel_ids[channel.id], message.log_time, message.data, message.publish_time, message.sequence)
            if channel.topic != read.topic:
                continue
            k = rows.get(ordinal)
            ordinal += 1
            if k is None:
                continue  # a scan outside the odometry's span: not classified
            msg = decode(sch, channel, message)
            with message_fields(src, channel.topic, message.log_time):
                if is_cloud and point_labels is not None:
                    every = cloud_xyz(msg, src, every=True).astype(np.float32)
                    extra = [_labelled_cloud(msg, every, point_labels[k],
                                             None if point_map_labels is None else point_map_labels[k])]
                elif is_cloud:
                    pts, ok = read.log.players()
                    extra = [_labelled_cloud(msg, pts[k][ok[k]], labels[k][ok[k]],
                                             None if map_labels is None else map_labels[k][ok[k]])]
                else:
                    extra = _labelled_scans(msg, labels[k], *(() if map_labels is None else (map_labels[k],)))
            for cid, m in zip(out, extra):
                w.add_message(cid, message.log_time, encode(m), message.publish_time, message.sequence)
        try:
            for att in reader.iter_attachments():
                w.add_attachment(att.create_time, att.log_time, att.name, att.media_type, att.data)
            for meta in reader.iter_metadata():
                if meta.name != "dynslam":
                    w.add_metadata(meta.name, dict(meta.metadata))
        except DAMAGE as err:
            raise LogFormatError(src, f"corrupt attachment or metadata ({brief(err)})") from None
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
    rings: list[np.ndarray] | None = None,
) -> None:
    """Write point clouds (each (m_k, 3), sensor frame) as PointCloud2 (x, y, z float32, and
    with ``rings`` a uint16 ``ring`` field, as Velodyne and Ouster drivers write) on
    ``topic``; with ``poses`` (n, 4, 4), the sensor poses as Odometry on /odom too."""
    from mcap_ros2.writer import Writer as Ros2Writer

    ns = stamps_ns(stamps, str(path))
    zeros36 = [0.0] * 36
    with atomic_path(path, suffix=".mcap") as tmp, open(tmp, "wb") as fh:
        w = Ros2Writer(fh)
        pc2 = w.register_msgdef(POINT_CLOUD2, MSGDEFS[POINT_CLOUD2])
        odom_schema = w.register_msgdef(ODOMETRY, MSGDEFS[ODOMETRY]) if poses is not None else None
        fields = [{"name": n, "offset": 4 * i, "datatype": 7, "count": 1} for i, n in enumerate("xyz")]
        step = 12
        if rings is not None:
            fields.append({"name": "ring", "offset": 12, "datatype": 4, "count": 1})
            step = 16
        for k, cloud in enumerate(clouds):
            t = int(ns[k])
            stamp = {"sec": t // _NS, "nanosec": t % _NS}
            pts = np.ascontiguousarray(cloud, dtype="<f4")
            if rings is not None:
                rec = np.zeros(len(pts), np.dtype({"names": ["p", "ring"], "formats": [("<f4", 3), "<u2"],
                                                   "offsets": [0, 12], "itemsize": 16}))
                rec["p"], rec["ring"] = pts, rings[k]
                pts = rec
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
                "fields": fields, "is_bigendian": False, "point_step": step, "row_step": step * len(pts),
                "data": pts.tobytes(), "is_dense": True,
            }, log_time=t)
        w.finish()

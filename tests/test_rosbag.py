"""ROS 1 .bag and ROS 2 .db3 bags (issue 17): written here with rosbags' own writers, read with
the same topic selection, odometry and error messages as MCAP files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.writer import Writer as Ros2McapWriter
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from typer.testing import CliRunner

from dynslam_jax import LogFormatError, classify, read_labels, read_log
from dynslam_jax import transforms as tf
from dynslam_jax.cli import app
from dynslam_jax.io.ros2_msgs import MSGDEFS
from dynslam_jax.io.text import beam_angles

from .scenes import fan, room_log

runner = CliRunner()
ROS1 = get_typestore(Stores.ROS1_NOETIC)
# rosbags' noetic store lacks tf2_msgs; a real ROS 1 bag carries its definition
ROS1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
ROS2 = get_typestore(Stores.ROS2_HUMBLE)
SCAN, ODOM, TFM = "sensor_msgs/msg/LaserScan", "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage"


def _plain(log, k, *, laser_frame="laser", base_frame="base_link"):
    """Scan k of ``log`` as plain dicts (LaserScan, Odometry, tf), the one source of every
    container written here."""
    ns = int(round(log.stamps[k] * 1e9))
    stamp = {"sec": ns // 10**9, "nanosec": ns % 10**9}
    a = log.beam_angles_rad
    q = tf.yaw_to_quat(log.laser_poses[k : k + 1, 2])[0]
    pose = {"position": {"x": float(log.laser_poses[k, 0]), "y": float(log.laser_poses[k, 1]), "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": float(q[2]), "w": float(q[3])}}
    scan = {"header": {"stamp": stamp, "frame_id": laser_frame}, "angle_min": float(a[0]), "angle_max": float(a[-1]),
            "angle_increment": float(a[1] - a[0]), "time_increment": 0.0, "scan_time": 0.0, "range_min": 0.0,
            "range_max": 80.0, "ranges": np.where(log.valid[k], log.ranges_m[k], np.inf).astype(np.float32),
            "intensities": np.zeros(0, np.float32)}
    odom = {"header": {"stamp": stamp, "frame_id": "odom"}, "child_frame_id": laser_frame,
            "pose": {"pose": pose, "covariance": np.zeros(36)},
            "twist": {"twist": {"linear": {"x": 0.0, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                      "covariance": np.zeros(36)}}
    tfm = {"transforms": [{"header": {"stamp": stamp, "frame_id": "odom"}, "child_frame_id": laser_frame,
                           "transform": {"translation": pose["position"], "rotation": pose["orientation"]}}]}
    return ns, scan, odom, tfm


def _build(store, typename: str, value):
    """A rosbags message of ``typename`` from plain dicts (ROS 1 headers get a seq)."""
    cls = store.types[typename]
    fields = cls.__dataclass_fields__
    if isinstance(value, dict):
        kwargs = {}
        for name, f in fields.items():
            if name == "__msgtype__":
                continue
            if name == "seq" and name not in value:
                kwargs[name] = 0
                continue
            kwargs[name] = _field(store, f.type, value[name])
        return cls(**kwargs)
    return value


def _field(store, annotation, value):
    name = str(annotation)
    if isinstance(value, dict):
        return _build(store, _typename(store, name), value)
    if isinstance(value, list):
        inner = name.split("[", 1)[1].rsplit("]", 1)[0]
        return [_build(store, _typename(store, inner), v) for v in value]
    return value


def _typename(store, annotation: str) -> str:
    # rosbags annotates fields with their class names, e.g. std_msgs__msg__Header
    name = annotation.strip("'\" ").split(".")[-1]
    for full in store.types:
        if full.replace("/", "__") == name:
            return full
    raise KeyError(annotation)


def write_bag(path: Path, log, *, topics=("/scan",), odometry="odom", storage=StoragePlugin.SQLITE3):
    """``log`` as a ROS 1 .bag or ROS 2 .db3 written by rosbags: LaserScan on ``topics``,
    odometry on /odom (Odometry) or /tf (``odometry='tf'``) or none. ``path`` without a suffix:
    the ROS 2 bag directory as ``ros2 bag record`` leaves it (metadata.yaml and ``storage``)."""
    ros2 = path.suffix in (".db3", "")  # no suffix: the ROS 2 bag directory itself
    store = ROS2 if ros2 else ROS1
    if ros2:
        folder = path.with_suffix("")
        writer = Bag2Writer(folder, version=9, storage_plugin=storage)
    else:
        writer = Bag1Writer(path)
    ser = store.serialize_cdr if ros2 else store.serialize_ros1
    with writer as w:
        conns = {t: w.add_connection(t, SCAN, typestore=store) for t in topics}
        if odometry:
            topic, kind = ("/odom", ODOM) if odometry == "odom" else ("/tf", TFM)
            conns[topic] = w.add_connection(topic, kind, typestore=store)
        for k in range(log.n_scans):
            ns, scan, odom, tfm = _plain(log, k)
            if odometry == "odom":
                w.write(conns["/odom"], ns, ser(_build(store, ODOM, odom), ODOM))
            elif odometry == "tf":
                w.write(conns["/tf"], ns, ser(_build(store, TFM, tfm), TFM))
            for t in topics:
                w.write(conns[t], ns, ser(_build(store, SCAN, scan), SCAN))
    if path.suffix == ".db3":
        (folder / f"{folder.name}.db3").rename(path)
    return path


def write_mcap_like(path: Path, log, *, topics=("/scan",), odometry="odom"):
    """The same content as :func:`write_bag`, as an MCAP written by mcap_ros2 (no dynslam
    metadata), to compare the readers' messages."""
    with open(path, "wb") as fh:
        w = Ros2McapWriter(fh)
        schemas = {n: w.register_msgdef(n, MSGDEFS[n]) for n in (SCAN, ODOM, TFM)}
        for k in range(log.n_scans):
            ns, scan, odom, tfm = _plain(log, k)
            scan = {**scan, "ranges": scan["ranges"].tolist(), "intensities": []}
            odom = {**odom, "pose": {**odom["pose"], "covariance": [0.0] * 36},
                    "twist": {**odom["twist"], "covariance": [0.0] * 36}}
            if odometry == "odom":
                w.write_message("/odom", schemas[ODOM], odom, log_time=ns)
            elif odometry == "tf":
                w.write_message("/tf", schemas[TFM], tfm, log_time=ns)
            for t in topics:
                w.write_message(t, schemas[SCAN], scan, log_time=ns)
        w.finish()
    return path


@pytest.fixture(scope="module")
def small():
    log, _ = room_log(beam_angles(90), n_scans=14, seed=5)
    assert (~log.valid).any()  # some beams have no return
    return log


@pytest.mark.parametrize("suffix", [".bag", ".db3"])
@pytest.mark.parametrize("odometry", ["odom", "tf"])
def test_bag_reads_like_the_log_it_holds(small, tmp_path, suffix, odometry):
    bag = write_bag(tmp_path / f"s{suffix}", small, odometry=odometry)
    log = read_log(bag)
    assert log.source == str(bag) and log.n_scans == small.n_scans
    np.testing.assert_array_equal(log.valid, small.valid)
    np.testing.assert_array_equal(log.ranges_m[log.valid], small.ranges_m[small.valid])
    np.testing.assert_allclose(log.laser_poses, small.laser_poses, atol=1e-9)
    np.testing.assert_allclose(log.stamps, small.stamps, atol=1e-9)
    np.testing.assert_allclose(log.beam_angles_rad, small.beam_angles_rad, atol=1e-6)  # float32 fields
    # the MCAP path reads the same content to the same log
    mc = read_log(write_mcap_like(tmp_path / "s.mcap", small, odometry=odometry))
    for field in ("ranges_m", "valid", "laser_poses", "stamps", "beam_angles_rad"):
        np.testing.assert_array_equal(getattr(log, field), getattr(mc, field))


def test_classify_a_bag_from_the_cli_and_write_labels_as_mcap(tmp_path):
    log, _ = room_log(beam_angles(180), n_scans=40, seed=6)  # the tests' shared compiled shape
    bag = write_bag(tmp_path / "s.bag", log)
    npz, out = tmp_path / "s.labels.npz", tmp_path / "s.labelled.mcap"
    for target in (npz, out):
        res = runner.invoke(app, ["classify", str(bag), "-o", str(target), "-q", "--window", "5"])
        assert res.exit_code == 0, res.output
    labels = read_labels(npz).labels
    np.testing.assert_array_equal(labels, classify(read_log(bag), window=5))
    back = read_log(out, scan_topic="/scan/static")  # labels written back as MCAP
    np.testing.assert_array_equal(back.valid, labels == 0)


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP], ids=["sqlite3", "mcap"])
def test_a_ros2_bag_directory_is_one_log(small, tmp_path, storage):
    """A ROS 2 bag is a directory (metadata.yaml + storage): read as one log, classified to the
    one file -o names (not a folder of outputs), and found as one log inside a directory."""
    bag = write_bag(tmp_path / "run_bag", small, storage=storage)
    assert bag.is_dir() and (bag / "metadata.yaml").is_file()
    log = read_log(bag)
    np.testing.assert_array_equal(log.ranges_m[log.valid], small.ranges_m[small.valid])
    np.testing.assert_allclose(log.laser_poses, small.laser_poses, atol=1e-9)
    out = tmp_path / "run.npz"
    res = runner.invoke(app, ["classify", str(bag), "-o", str(out), "-q", "--window", "5", "--no-map-labels"])
    assert res.exit_code == 0, res.output
    assert out.is_file() and read_labels(out).labels.shape == (small.n_scans, small.n_beams)
    fleet = tmp_path / "fleet"
    fleet.mkdir()
    bag.rename(fleet / "run_bag")
    res = runner.invoke(app, ["classify", str(fleet), "-o", str(tmp_path / "labels"), "-q", "--window", "5",
                              "--no-map-labels"])
    assert res.exit_code == 0, res.output
    assert [p.name for p in (tmp_path / "labels").iterdir()] == ["run_bag.labels.npz"]
    plain = tmp_path / "plain"
    plain.mkdir()
    assert "not a ROS 2 bag (no metadata.yaml)" in _error(plain)


def _error(path: Path, **options) -> str:
    with pytest.raises(LogFormatError) as info:
        read_log(path, **options)
    err = info.value
    assert err.path == str(path) and "\n" not in str(err)
    return err.problem


@pytest.mark.parametrize("suffix", [".bag", ".db3"])
def test_topic_selection_errors_are_those_of_mcap(small, tmp_path, suffix):
    cases = [
        (dict(topics=("/front", "/rear")), {}, "several sensor_msgs/msg/LaserScan topics (/front, /rear); choose one with --scan-topic"),
        (dict(), dict(scan_topic="/nope"), "no topic '/nope'"),
        (dict(), dict(scan_topic="/odom"), "topic /odom carries nav_msgs/msg/Odometry, expected sensor_msgs/msg/LaserScan"),
        (dict(odometry=None), {}, "no odometry: no nav_msgs/msg/Odometry topic and no /tf"),
        (dict(), dict(odom_topic="/nope"), "no topic '/nope'"),
    ]
    for k, (content, options, needle) in enumerate(cases):
        bag = write_bag(tmp_path / f"c{k}{suffix}", small, **content)
        mc = write_mcap_like(tmp_path / f"c{k}.mcap", small, **content)
        problem = _error(bag, **options)
        assert needle in problem, problem
        assert problem == _error(mc, **options)  # word for word the MCAP path's message
    # the other topic is chosen by name
    bag = write_bag(tmp_path / f"two{suffix}", small, topics=("/front", "/rear"))
    assert read_log(bag, scan_topic="/rear").n_scans == small.n_scans


@pytest.mark.parametrize("suffix", [".bag", ".db3"])
def test_damaged_bag_is_one_line(small, tmp_path, suffix):
    bag = write_bag(tmp_path / f"s{suffix}", small)
    data = bag.read_bytes()
    cut = tmp_path / f"cut{suffix}"
    cut.write_bytes(data[: len(data) // 3])
    problem = _error(cut)
    assert "truncated or corrupt" in problem or "not a complete" in problem
    garbage = tmp_path / f"garbage{suffix}"
    garbage.write_bytes(bytes(range(256)) * 8)
    assert "not a complete" in _error(garbage)
    res = runner.invoke(app, ["classify", str(garbage), "-o", str(tmp_path / "g.npz"), "-q"])
    assert res.exit_code == 1 and f"{garbage}: not a complete" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "g.npz").exists()


def test_bag_angles_come_from_the_scan(tmp_path):
    """A 270-degree, 0.25-degree bag: the geometry is the LaserScan's, not assumed."""
    n = 1081
    angles = fan(n, 1.5 * math.pi)
    wide, _ = room_log(angles, n_scans=6, seed=2)
    log = read_log(write_bag(tmp_path / "wide.db3", wide))
    assert log.n_beams == n
    np.testing.assert_allclose(log.beam_angles_rad, angles, atol=1e-6)

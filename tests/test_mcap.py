"""ROS 2 MCAP reading and writing, and 3D point clouds (issue 7)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import cKDTree
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer
from typer.testing import CliRunner

from dynslam_jax import CloudLog, LogFormatError, Params, classify, classify_cloud_log, read_labels, read_log
from dynslam_jax import se2
from dynslam_jax import transforms as tf
from dynslam_jax.cli import app
from dynslam_jax.clouds import LEVEL_PLAYER_M, RingLayout, downsample_to, level_points
from dynslam_jax.core.features import point_features, window_features
from dynslam_jax.core.windows import gather_point_windows, gather_windows, window_indices
from dynslam_jax.io import write_text_log
from dynslam_jax.batch import cloud_point_labels, read_cloud_log
from dynslam_jax.io.mcap import cloud_xyz, read_mcap_log, write_mcap_clouds
from dynslam_jax.io.ros2_msgs import MSGDEFS
from dynslam_jax.classifier import label_window, static_options
from dynslam_jax.pipeline import chunk_for, classify_point_windows
from dynslam_jax.sim import box_scene_3d, demo_scene

runner = CliRunner()


def _messages(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        out = [(c.topic, m.log_time, d) for _, c, m, d in reader.iter_decoded_messages(log_time_order=False)]
    return summary, out


# ------------------------------------------------------------------------------ round trip


@pytest.fixture(scope="module")
def text_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("rt") / "demo.log"
    # 14 scans of 30 beams, classified with window 5: the shapes of other tests' runs (compiled once)
    write_text_log(demo_scene(n_scans=14, n_beams=30, seed=3).log, path)
    return path


def test_text_to_mcap_round_trip_and_labelled_copy(text_log, tmp_path):
    mcap_path = tmp_path / "demo.mcap"
    res = runner.invoke(app, ["convert", str(text_log), str(mcap_path)])
    assert res.exit_code == 0, res.output
    a, b = read_log(text_log), read_log(mcap_path)
    assert b.source == str(mcap_path)
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_array_equal(np.where(a.valid, a.ranges_m, 0), np.where(b.valid, b.ranges_m, 0))
    np.testing.assert_allclose(b.laser_poses, a.laser_poses, atol=1e-9)
    np.testing.assert_allclose(b.stamps, a.stamps, atol=1e-9)
    np.testing.assert_allclose(b.beam_angles_rad, a.beam_angles_rad, atol=1e-6)  # float32 angles
    assert not np.isfinite(b.ranges_m[~b.valid]).any()  # no return is +inf (REP 117)
    labels = classify(a, window=5)
    np.testing.assert_array_equal(classify(b, window=5), labels)
    assert (labels == 1).any()

    # classify IN.mcap -o OUT.mcap: the input copied plus /scan/static, /scan/dynamic (the labels)
    # and /scan/permanent, /scan/transient (the map labels).
    out, npz = tmp_path / "out.mcap", tmp_path / "out.npz"
    for target in (out, npz):
        res = runner.invoke(app, ["classify", str(mcap_path), "-o", str(target), "-q", "--window", "5"])
        assert res.exit_code == 0, res.output
    np.testing.assert_array_equal(read_labels(npz).labels, labels)
    maps = read_labels(npz).map_labels
    assert maps is not None and maps.shape == labels.shape
    summary, msgs = _messages(out)
    _, orig = _messages(mcap_path)
    assert summary is not None and summary.chunk_indexes and summary.statistics.message_count == len(msgs)
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)  # log-time order
    topics = [t for t, _, _ in msgs]
    added = ("/scan/static", "/scan/dynamic", "/scan/permanent", "/scan/transient")
    assert len([m for m in msgs if m[0] not in added]) == len(orig)
    got = {topic: np.array([d.ranges for t, _, d in msgs if t == topic], np.float32) for topic in added}
    assert topics.count("/scan") == a.n_scans and all(v.shape[0] == a.n_scans for v in got.values())
    for topic, lab, value in zip(added, (labels, labels, maps, maps), (0, 1, 0, 1)):
        np.testing.assert_array_equal(np.isfinite(got[topic]), lab == value, err_msg=topic)
    np.testing.assert_array_equal(got["/scan/static"][labels == 0], b.ranges_m[labels == 0])
    np.testing.assert_array_equal(got["/scan/transient"][maps == 1], b.ranges_m[maps == 1])
    meta = {}
    with open(out, "rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert Params.from_dict(__import__("json").loads(meta["dynslam"]["params"])).window == 5


# ------------------------------------------------------------------------------ tf only


def _time(t):
    ns = int(round(t * 1e9))
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def _tf(parent, child, t, x, y, yaw):
    q = tf.yaw_to_quat(yaw)
    return {
        "header": {"stamp": _time(t), "frame_id": parent}, "child_frame_id": child,
        "transform": {"translation": {"x": x, "y": y, "z": 0.3},
                      "rotation": {"x": 0.0, "y": 0.0, "z": float(q[2]), "w": float(q[3])}},
    }


def _scan(t, ranges, frame="laser"):
    return {
        "header": {"stamp": _time(t), "frame_id": frame}, "angle_min": -1.0, "angle_max": 1.0,
        "angle_increment": 0.5, "time_increment": 0.0, "scan_time": 0.1, "range_min": 0.2,
        "range_max": 10.0, "ranges": ranges, "intensities": [],
    }


TWIST = np.array([0.8, 0.1, 0.5])  # the base drives an arc: v_x, v_y (m/s), omega (rad/s)
MOUNT = np.array([0.3, -0.1, 0.2])  # base -> laser, x, y, yaw


def _write_tf_only(path, *, extra_scan_topic=None, scan_type=None):
    with open(path, "wb") as fh:
        w = Ros2Writer(fh)
        tfs = w.register_msgdef("tf2_msgs/msg/TFMessage", MSGDEFS["tf2_msgs/msg/TFMessage"])
        scan = w.register_msgdef("sensor_msgs/msg/LaserScan", MSGDEFS["sensor_msgs/msg/LaserScan"])
        w.write_message("/tf_static", tfs, {"transforms": [_tf("base_link", "laser", 0.0, *MOUNT)]}, log_time=1)
        for k in range(11):  # odometry at 10 Hz on /tf only
            t = 1.0 + 0.1 * k
            x, y, yaw = se2.exp(TWIST * (t - 1.0))
            w.write_message("/tf", tfs, {"transforms": [_tf("odom", "base_link", t, x, y, yaw)]}, log_time=int(t * 1e9))
        for k in range(4):  # scans between the odometry stamps
            t = 1.03 + 0.25 * k
            ranges = [1.0, math.nan, math.inf, 0.1, 11.0]  # valid, NaN, inf, < range_min, > range_max
            ranges = ranges[k % 5:] + ranges[: k % 5]
            w.write_message("/scan", scan, _scan(t, ranges), log_time=int(t * 1e9))
            if extra_scan_topic:
                w.write_message(extra_scan_topic, scan, _scan(t, ranges), log_time=int(t * 1e9))
        if scan_type:
            s = w.register_msgdef(scan_type, "string data\n")
            w.write_message("/chatter", s, {"data": "hi"}, log_time=int(2e9))
        w.finish()


def test_tf_only_mcap_nan_inf_and_static_offset(tmp_path):
    path = tmp_path / "tf.mcap"
    _write_tf_only(path)
    log = read_log(path)
    stamps = 1.03 + 0.25 * np.arange(4)
    np.testing.assert_allclose(log.stamps, stamps, atol=1e-9)
    np.testing.assert_allclose(log.beam_angles_rad, -1.0 + 0.5 * np.arange(5), atol=1e-7)
    base = np.array([1.0, math.nan, math.inf, 0.1, 11.0])
    raw = np.stack([np.roll(base, -k) for k in range(4)])
    np.testing.assert_array_equal(log.valid, raw == 1.0)
    np.testing.assert_array_equal(log.ranges_m[log.valid], 1.0)
    # Interpolated on the arc (SE(2) interpolation is exact for a constant twist), then the mount.
    truth = se2.compose(se2.exp(TWIST[None] * (stamps - 1.0)[:, None]), MOUNT[None])
    np.testing.assert_allclose(log.laser_poses, truth, atol=1e-9)
    # The same file read with the frame named explicitly, and with the tf topic named.
    np.testing.assert_allclose(read_mcap_log(path, odom_topic="/tf", odom_frame="odom").laser_poses, truth, atol=1e-9)


def test_se2_interpolation_against_a_loop():
    rng = np.random.default_rng(0)
    times = np.cumsum(rng.uniform(0.1, 1.0, 6))
    poses = np.column_stack([rng.normal(size=(6, 2)), se2.wrap_angle(rng.normal(size=6) * 2)])
    query = rng.uniform(times[0], times[-1], 20)
    got = se2.interpolate(times, poses, query)
    for q, g in zip(query, got):
        i = min(int(np.searchsorted(times, q, side="right")) - 1, len(times) - 2)
        s = (q - times[i]) / (times[i + 1] - times[i])
        a, b = poses[i], poses[i + 1]
        rel = se2.compose(se2.inverse(a), b)
        # exp(s * log(rel)) by composing n small steps of log(rel)/n (n -> inf: the geodesic)
        step = se2.exp(se2.log(rel) * s / 2000)
        p = a.copy()
        for _ in range(2000):
            p = se2.compose(p, step)
        np.testing.assert_allclose(g[:2], p[:2], atol=1e-7)
        assert abs(se2.wrap_angle(g[2] - p[2])) < 1e-7
    np.testing.assert_allclose(se2.interpolate(times, poses, times), poses, atol=1e-9)


# ------------------------------------------------------------------------------ errors


def test_clear_errors(tmp_path):
    good = tmp_path / "tf.mcap"
    _write_tf_only(good)
    data = good.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(LogFormatError, match="truncated or corrupt") as err:
        read_log(cut)
    assert str(cut) in str(err.value) and "\n" not in str(err.value)
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(LogFormatError, match="MCAP"):
        read_log(tmp_path / "junk.mcap")

    with pytest.raises(LogFormatError, match=r"no topic '/nope'; sensor_msgs/msg/LaserScan topics: /scan "):
        read_log(good, scan_topic="/nope")
    two = tmp_path / "two.mcap"
    _write_tf_only(two, extra_scan_topic="/scan2")
    with pytest.raises(LogFormatError, match=r"several .*LaserScan topics \(/scan, /scan2\); choose one with --scan-topic"):
        read_log(two)
    assert read_log(two, scan_topic="/scan2").n_scans == 4
    with pytest.raises(LogFormatError, match=r"topic /tf carries tf2_msgs/msg/TFMessage, expected .*LaserScan \(unsupported type\)"):
        read_log(good, scan_topic="/tf")
    odd = tmp_path / "odd.mcap"
    _write_tf_only(odd, scan_type="std_msgs/msg/String")
    with pytest.raises(LogFormatError, match="carries std_msgs/msg/String"):
        read_log(odd, odom_topic="/chatter")

    res = runner.invoke(app, ["classify", str(cut), "-o", str(tmp_path / "x.mcap"), "-q"])
    assert res.exit_code == 1 and "truncated or corrupt" in res.output
    assert not (tmp_path / "x.mcap").exists()  # no partial output


# ------------------------------------------------------------------------------ 3D


def test_point_features_3d_match_2d_scans():
    log = demo_scene(n_scans=8, n_beams=60, seed=1).log
    num = Params().numeric()
    ref, nbr = window_indices(log.n_scans, 3)
    batch = gather_windows(log, ref[:1], nbr[:1])
    args = [jnp.asarray(a[0]) for a in batch]
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    f2 = window_features(*args, angles, num)
    # The same endpoints lifted to z = 0 as 3D points.
    ranges_ref, valid_ref, ranges_nbr, valid_nbr, rel, trav = args
    q = jnp.stack([ranges_ref * jnp.cos(angles), ranges_ref * jnp.sin(angles), jnp.zeros_like(angles)], -1)
    ang = angles[None] + rel[:, 2:3]
    p = jnp.stack([rel[:, 0:1] + ranges_nbr * jnp.cos(ang), rel[:, 1:2] + ranges_nbr * jnp.sin(ang), jnp.zeros_like(ang)], -1)
    f3 = point_features(q, valid_ref, p, valid_nbr, trav, num)
    np.testing.assert_array_equal(f2.player, f3.player)
    np.testing.assert_allclose(f2.propensity, f3.propensity, atol=1e-4)


def test_gather_point_windows_and_batched_classify_match_loops():
    rng = np.random.default_rng(0)
    S, M, N = 6, 40, 16
    pts = rng.normal(size=(S, M, 3)).astype(np.float32)
    valid = rng.random((S, M)) > 0.1
    yaw = rng.normal(size=S)
    poses = np.stack([tf.se3_from(rng.normal(size=3), tf.yaw_to_quat(a)) for a in yaw])
    ref, nbr = window_indices(S, 3)
    b = gather_point_windows(pts, valid, poses, N, ref, nbr, pad_to=8)
    assert b.q.shape == (8, N, 3) and b.p.shape == (8, 3, M, 3) and not b.q_valid[6:].any()
    for w in range(S):
        for a, j in enumerate(nbr[w]):
            rel = np.linalg.inv(poses[w]) @ poses[j]
            expect = pts[j].astype(np.float64) @ rel[:3, :3].T + rel[:3, 3]
            np.testing.assert_allclose(b.p[w, a], expect, atol=1e-5)
    num = Params().numeric()
    keys = jax.random.split(jax.random.PRNGKey(0), 8)
    static = static_options(Params())
    labels = np.asarray(classify_point_windows(b, num, keys, **static)[0])
    solve_opts = {k: static[k] for k in ("solver", "max_iter", "init", "unmatched", "static_group")}
    for w in range(S):
        q, q_valid, p, p_valid, travelled = (jnp.asarray(a[w]) for a in b)
        feats = point_features(q, q_valid, p, p_valid, travelled, num)
        one = label_window(feats, q_valid, num, keys[w], **solve_opts)[0]
        np.testing.assert_array_equal(labels[w], np.asarray(one))
    assert chunk_for(4096, Params(chunk_memory_mb=1024)) == 2 and chunk_for(180, Params()) == 128


def test_downsample_spreads_points():
    rng = np.random.default_rng(0)
    dense = np.concatenate([rng.uniform(0, 0.1, (5000, 3)), rng.uniform(5, 6, (500, 3))])
    out = downsample_to(dense, 64, rng)
    assert out.shape == (64, 3) and len(np.unique(out, axis=0)) == 64
    # Voxels, not a uniform draw: the sparse far cluster is not drowned by the dense one.
    assert (out[:, 0] > 4).sum() >= 16


def test_the_voxel_count_of_the_downsampling_is_numpys_unique_count():
    """The bisection counts voxels on sorted keys with the grid's extent from the points'
    maximum; the count must be that of ``np.unique`` over the rows of the cells."""
    from dynslam_jax.clouds import _n_voxels

    rng = np.random.default_rng(3)
    for n, voxel in ((1, 0.1), (2000, 0.05), (2000, 0.7), (5000, 3.0)):
        pts = rng.uniform(0, 1, (n, 3)) * np.array([30.0, 8.0, 2.5])
        shifted = pts - pts.min(axis=0)
        want = len(np.unique(np.floor(shifted / voxel).astype(np.int64), axis=0))
        assert _n_voxels(shifted, voxel) == want
        assert _n_voxels(shifted, voxel, shifted.max(axis=0)) == want


@pytest.fixture(scope="module")
def scene3d():
    return box_scene_3d(n_scans=8, sensor_speed_mps=1.0)


def _truth_of_players(scene, log):
    pts, ok = log.players()
    return [np.where(ok[k], scene.truth[k][cKDTree(scene.clouds[k]).query(pts[k])[1]], -1) for k in range(log.n_scans)]


def test_3d_box_is_dynamic_with_kiss_icp_poses(scene3d, tmp_path):
    path = tmp_path / "lidar.mcap"
    write_mcap_clouds(scene3d.clouds, scene3d.stamps, path)  # no odometry in the file
    read = read_cloud_log(path, Params(cloud_players=512, icp_voxel_m=0.3))
    log = read.log
    assert isinstance(log, CloudLog) and log.pose_source == "kiss-icp"
    truth_rel = np.linalg.inv(scene3d.poses[0]) @ scene3d.poses
    moved = log.poses[-1, :3, 3]
    assert moved[0] > 0.5 * truth_rel[-1, 0, 3]  # KISS-ICP tracked the drive (not identity poses)
    assert np.abs(log.poses[:, :3, 3] - truth_rel[:, :3, 3]).max() < 0.25
    params = Params.clouds(window=4, delta0_m=0.1)  # 8 scans: a short window, a looser delta
    labels = classify_cloud_log(log, params).labels
    truth = np.concatenate(_truth_of_players(scene3d, log))
    lab = labels.ravel()
    assert (lab[truth == 1] == 1).mean() > 0.8  # the box is dynamic
    assert (lab[truth == 0] == 1).mean() < 0.05  # the walls, floor and pillars static

    # classify writes a PointCloud2 with a label field; with odometry in the file it is used.
    odom = tmp_path / "lidar_odom.mcap"
    write_mcap_clouds(scene3d.clouds, scene3d.stamps, odom, poses=scene3d.poses)
    with_odom = read_cloud_log(odom, Params.clouds(cloud_players=512))
    assert with_odom.log.pose_source == "odometry"
    np.testing.assert_allclose(with_odom.log.poses, scene3d.poses, atol=1e-9)
    out, npz = tmp_path / "lidar.out.mcap", tmp_path / "lidar.npz"
    # no --preset: a point-cloud input gets the cloud preset (auto), and the run says so
    flags = ["-q", "--window", "4", "--delta0-m", "0.1", "--cloud-players", "512"]
    for target in (out, npz):
        res = runner.invoke(app, ["classify", str(odom), "-o", str(target), *flags])
        assert res.exit_code == 0, res.output
        assert "preset 'clouds'" in res.output
    written = read_labels(npz)
    used = written.params  # the cloud preset, then --window and --delta0-m on top of it
    assert used["gate_radius_m"] == Params.clouds().gate_radius_m and used["search_beams"] == Params.clouds().search_beams
    assert used["window"] == 4 and used["delta0_m"] == 0.1 and used["init_threshold"] == Params.clouds().init_threshold
    assert used["smooth_radius_m"] == Params.clouds().smooth_radius_m != Params().smooth_radius_m
    # every input point has a label, scan by scan, in the input's order: from its players'
    # (the nearest's, or a dynamic one's within the preset's margin off level planes; on level
    # planes the nearest level player's within LEVEL_PLAYER_M)
    points = written.point_labels
    assert [len(p) for p in points] == [len(c) for c in scene3d.clouds]
    assert used["point_label_margin_m"] == Params.clouds().point_label_margin_m > 0
    again = cloud_point_labels(with_odom, written.labels, margin_m=used["point_label_margin_m"])
    players, ok = with_odom.log.players()
    images = with_odom.log.images
    layout = RingLayout(np.asarray(images.elevations_rad), images.cells.shape[2])
    for k in (0, 5):
        np.testing.assert_array_equal(points[k], again[k])
        cloud, q, lab = scene3d.clouds[k], players[k][ok[k]], written.labels[k][ok[k]]
        nearest = lab[cKDTree(q).query(cloud)[1]]
        level = level_points(cloud, images.cells[k], layout)
        assert level.mean() > 0.1  # the floor
        assert (points[k][~level] >= nearest[~level]).all()  # off level planes the margin only adds dynamic points
        on = level_points(q, images.cells[k], layout) & (lab >= 0)
        d, j = cKDTree(q[on]).query(cloud[level], distance_upper_bound=LEVEL_PLAYER_M)
        np.testing.assert_array_equal(points[k][level], np.where(np.isfinite(d), lab[on][np.minimum(j, on.sum() - 1)],
                                                                 nearest[level]))
    truth_pts = np.concatenate(scene3d.truth)
    lab_pts = np.concatenate(points)
    assert (lab_pts[truth_pts == 1] == 1).mean() > 0.8 and (lab_pts[truth_pts == 0] == 1).mean() < 0.05
    _, msgs = _messages(out)
    clouds = [d for t, _, d in msgs if t == "/points/labelled"]
    assert len(clouds) == log.n_scans
    for k, msg in enumerate(clouds):
        names = [f.name for f in msg.fields]
        assert names == ["x", "y", "z", "label"]
        rec = np.frombuffer(bytes(msg.data), np.dtype({"names": ["label"], "formats": ["i1"], "offsets": [12], "itemsize": msg.point_step}))
        np.testing.assert_array_equal(rec["label"], points[k])
        np.testing.assert_allclose(cloud_xyz(msg), scene3d.clouds[k], atol=1e-6)

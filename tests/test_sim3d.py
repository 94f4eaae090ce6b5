"""The labelled 3D ring-lidar simulator (dynslam_jax.sim.lidar3d) and DUFOMap on its clouds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dynslam_jax.errors import ConfigError
from dynslam_jax.sim import (FAMILIES_3D, SURFACES, RingScene, cast_cylinders, cast_solid_boxes, drift_odometry,
                             ring_scene, ring_sensor, write_ring_scene_mcap)
from dynslam_jax.sim.scene3d import cast_boxes

CODE = {name: i for i, name in enumerate(SURFACES)}
N_LAB = 100  # scans: 10 s, the standing person stands for ~6 s, then walks


@pytest.fixture(scope="module")
def lab() -> RingScene:
    return ring_scene("lab", 0, n_scans=N_LAB)


@pytest.fixture(scope="module")
def lab_layout():
    """The layout ring_scene("lab", 0) draws first from its generator."""
    stamps = np.arange(N_LAB) * 0.1
    return FAMILIES_3D["lab"](np.random.default_rng(0), stamps, ring_sensor(16))


def _world(scene: RingScene, k: int) -> np.ndarray:
    p = scene.poses[k]
    return scene.clouds[k].astype(np.float64) @ p[:3, :3].T + p[:3, 3]


# ------------------------------------------------------------------------------ sensors


@pytest.mark.parametrize("rings, lo, hi, azimuths", [(16, -15.0, 15.0, 900), (32, -30.67, 10.67, 1024),
                                                     (64, -22.5, 22.5, 1024)])
def test_ring_tables(rings, lo, hi, azimuths):
    s = ring_sensor(rings)
    el = np.rad2deg(s.elevations_rad)
    assert el.shape == (rings,) and s.azimuths == azimuths
    np.testing.assert_allclose([el[0], el[-1]], [lo, hi], atol=1e-9)
    np.testing.assert_allclose(np.diff(el), (hi - lo) / (rings - 1), atol=1e-9)  # ascending, even
    if rings == 16:
        np.testing.assert_allclose(np.diff(el), 2.0)


def test_ring_sensor_rejects_other_ring_counts():
    with pytest.raises(ConfigError, match="rings"):
        ring_sensor(8)
    with pytest.raises(ConfigError, match="family"):
        ring_scene("moon", 0, n_scans=1)


def test_ring_indices_of_a_32_ring_scan():
    sc = ring_scene("lab", 1, n_scans=1, rings=32)
    r = sc.rings[0]
    assert r.dtype == np.uint16 and r.min() == 0 and r.max() == 31
    assert np.all(np.diff(r.astype(int)) >= 0)
    assert len(sc.clouds[0]) == 32 * 1024  # a closed room: every beam returns
    # the points' elevation is their ring's elevation (noise is along the ray)
    pts = sc.clouds[0].astype(np.float64)
    el = np.arctan2(pts[:, 2], np.linalg.norm(pts[:, :2], axis=1))
    np.testing.assert_allclose(el, sc.sensor.elevations_rad[r], atol=1e-5)


# ------------------------------------------------------------------------------ scenes


def test_deterministic_per_seed_and_seeds_differ():
    a, b, c = (ring_scene("lab", s, n_scans=3) for s in (5, 5, 6))
    for field in ("clouds", "rings", "truth", "transient", "surface"):
        for x, y in zip(getattr(a, field), getattr(b, field)):
            np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert not np.allclose(a.poses[0], c.poses[0])  # another room, another path
    assert len(a.clouds[0]) != len(c.clouds[0]) or not np.allclose(a.clouds[0], c.clouds[0])
    la = FAMILIES_3D["lab"](np.random.default_rng(5), np.arange(3) * 0.1, ring_sensor())
    lc = FAMILIES_3D["lab"](np.random.default_rng(6), np.arange(3) * 0.1, ring_sensor())
    assert la.box_lo.shape != lc.box_lo.shape or not np.allclose(la.box_lo, lc.box_lo)


@pytest.mark.parametrize("family", sorted(FAMILIES_3D))
def test_every_family_builds_consistent_fields(family):
    n = 4
    sc = ring_scene(family, 2, n_scans=n)
    assert isinstance(sc, RingScene)
    assert all(len(getattr(sc, f)) == n for f in ("clouds", "rings", "truth", "transient", "surface"))
    assert sc.poses.shape == sc.odom.shape == (n, 4, 4)
    np.testing.assert_allclose(sc.odom[0], sc.poses[0])
    np.testing.assert_allclose(sc.stamps, np.arange(n) * 0.1)
    np.testing.assert_allclose(sc.poses[:, 2, 3], sc.sensor.mount_height_m)
    for k in range(n):
        m = len(sc.clouds[k])
        assert 0.5 * 14400 < m <= 14400
        assert sc.clouds[k].dtype == np.float32 and sc.clouds[k].shape == (m, 3)
        assert sc.rings[k].dtype == np.uint16 and sc.rings[k].shape == (m,)
        assert np.all(np.diff(sc.rings[k].astype(int)) >= 0)  # ring-major
        for f in ("truth", "transient", "surface"):
            assert getattr(sc, f)[k].dtype == np.int8 and getattr(sc, f)[k].shape == (m,)
        assert set(np.unique(sc.surface[k])) <= set(range(len(SURFACES)))
        assert np.all(sc.truth[k] <= sc.transient[k])  # what moves is transient
        rng = np.linalg.norm(sc.clouds[k], axis=1)
        assert rng.max() < sc.sensor.max_range_m + 0.2
    if family == "street":
        surf = np.concatenate(sc.surface)
        assert (surf == CODE["car"]).any() and not (surf == CODE["ceiling"]).any()
        assert len(sc.clouds[0]) < 14400  # beams to the sky return nothing


def test_hall_layouts_have_partitions_and_ramps():
    stamps = np.arange(2) * 0.1
    lays = [FAMILIES_3D["hall"](np.random.default_rng(s), stamps, ring_sensor()) for s in range(8)]
    assert all(len(lay.box_lo) >= 5 for lay in lays)  # 4 walls plus a block or partition pieces
    assert any(len(lay.ramps) for lay in lays)


def test_lab_floor_and_ceiling(lab, lab_layout):
    surf = np.concatenate(lab.surface)
    for name in ("floor", "ceiling", "wall", "object", "walker", "standing"):
        assert (surf == CODE[name]).any(), name
    ceiling = lab_layout.plane_z[1]
    for k in (0, N_LAB // 2, N_LAB - 1):
        z = _world(lab, k)[:, 2]
        floor, top = z[lab.surface[k] == CODE["floor"]], z[lab.surface[k] == CODE["ceiling"]]
        assert len(floor) > 1000
        assert np.abs(floor).max() < 0.1 and abs(floor.mean()) < 0.005  # sigma 0.02 m along rays
        np.testing.assert_allclose(top, ceiling, atol=0.1)
        walls = _world(lab, k)[lab.surface[k] == CODE["wall"]]
        assert walls[:, 2].min() > -0.1 and walls[:, 2].max() < ceiling + 0.1


def test_walker_and_standing_labels(lab, lab_layout):
    speed = lab_layout.walker_speed  # (n, W)
    walkers = lab_layout.walker_code == CODE["walker"]
    standing = lab_layout.walker_code == CODE["standing"]
    assert standing.sum() == 1 and walkers.sum() >= 3
    still = speed[:, standing][:, 0] <= 0.05
    first_move = int(np.argmin(still))
    assert 0.5 * N_LAB <= first_move <= 0.7 * N_LAB and not still[first_move:].any()
    seen_still = seen_moving = 0
    for k in range(N_LAB):
        s = lab.surface[k] == CODE["standing"]
        if s.any():
            assert np.all(lab.transient[k][s] == 1)
            assert np.all(lab.truth[k][s] == (0 if still[k] else 1))
            seen_still += bool(still[k])
            seen_moving += not still[k]
        w = lab.surface[k] == CODE["walker"]
        if w.any() and np.all(speed[k, walkers] > 0.05):
            assert np.all(lab.truth[k][w] == 1)
        if w.any() and np.all(speed[k, walkers] <= 0.05):
            assert np.all(lab.truth[k][w] == 0)
        dyn = lab.truth[k] == 1
        assert np.isin(lab.surface[k][dyn], [CODE["walker"], CODE["standing"], CODE["car"]]).all()
        permanent = np.isin(lab.surface[k], [CODE[n] for n in ("floor", "ceiling", "wall", "object")])
        assert not lab.transient[k][permanent].any()
    assert seen_still > 10 and seen_moving > 5
    assert np.concatenate(lab.truth)[np.concatenate(lab.surface) == CODE["walker"]].mean() > 0.5


# ------------------------------------------------------------------------------ ray casting


def test_cylinder_against_analytic_distances():
    c, r, h = np.array([[5.0, 0.0]]), np.array([0.5]), np.array([2.0])
    o = np.array([0.0, 0.0, 1.0])
    e10, e30 = math.radians(10), math.radians(30)
    dirs = np.array([[1.0, 0, 0], [math.cos(e10), 0, math.sin(e10)], [math.cos(e30), 0, math.sin(e30)], [-1.0, 0, 0],
                     [0.0, 1.0, 0.0]])
    d, i = cast_cylinders(o, dirs, c, r, h)
    np.testing.assert_allclose(d[:2], [4.5, 4.5 / math.cos(e10)], atol=1e-9)
    assert np.isinf(d[2:]).all() and list(i) == [0, 0, -1, -1, -1]  # over the top, away, beside
    # off-axis: the circle (x - 5)^2 + y^2 = 0.25 along a ray at angle a from x
    a = math.atan2(0.3, 5.0)
    d, _ = cast_cylinders(o, np.array([[math.cos(a), math.sin(a), 0.0]]), c, r, h)
    b = 5.0 * math.cos(a)
    np.testing.assert_allclose(d, b - math.sqrt(b * b - (25.0 - 0.25)), atol=1e-9)
    # from above: the top cap
    top = np.array([0.0, 0.0, 3.0])
    down = np.array([[5.0, 0.0, -1.0]]) / math.sqrt(26.0)
    d, _ = cast_cylinders(top, down, c, r, h)
    np.testing.assert_allclose(d, math.sqrt(26.0), atol=1e-9)
    # a cylinder holding the origin is not seen; the nearer of two wins
    d, i = cast_cylinders(np.array([5.0, 0.0, 1.0]), dirs[:1], c, r, h)
    assert np.isinf(d[0]) and i[0] == -1
    d, i = cast_cylinders(o, dirs[:1], np.array([[9.0, 0.0], [5.0, 0.0]]), np.array([1.0, 0.5]), np.array([2.0, 2.0]))
    assert i[0] == 1 and d[0] == pytest.approx(4.5)


def test_solid_boxes_match_the_dense_slab_caster():
    rng = np.random.default_rng(3)
    dirs = rng.normal(size=(2000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    o = np.array([0.3, -0.2, 0.7])
    lo = rng.uniform(-10, 10, (25, 3))
    hi = lo + rng.uniform(0.2, 4, (25, 3))
    d, i = cast_solid_boxes(o, dirs, lo, hi)
    ref = cast_boxes(o, dirs, lo, hi, inside=False)
    assert np.isfinite(d).sum() > 200
    np.testing.assert_array_equal(np.isfinite(d), np.isfinite(ref))
    np.testing.assert_allclose(d[np.isfinite(d)], ref[np.isfinite(ref)], atol=1e-9)
    assert np.all((i >= 0) == np.isfinite(d))


# ------------------------------------------------------------------------------ odometry


def test_drift_odometry_on_a_straight_drive():
    n = 21
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 0, 3] = np.arange(n) * 0.5  # 10 m along x
    od = drift_odometry(poses, scale_error=0.02, yaw_drift_rad_per_m=0.0)
    np.testing.assert_allclose(od[:, 0, 3], 1.02 * poses[:, 0, 3], atol=1e-12)
    np.testing.assert_allclose(od[:, :3, :3], poses[:, :3, :3], atol=1e-12)
    od = drift_odometry(poses, scale_error=0.0, yaw_drift_rad_per_m=0.01)
    yaw = np.arctan2(od[:, 1, 0], od[:, 0, 0])
    np.testing.assert_allclose(yaw, 0.01 * poses[:, 0, 3], atol=1e-12)  # 0.1 rad after 10 m
    np.testing.assert_allclose(od[:, 2, 3], 0.0)
    assert od[-1, 1, 3] > 0.3  # the heading error bends the path


def test_scene_odometry_scales_the_path_length():
    sc = ring_scene("street", 1, n_scans=15, odom_scale_error=0.05, odom_yaw_drift_rad_per_m=0.0)
    true_len = np.linalg.norm(np.diff(sc.poses[:, :3, 3], axis=0), axis=1).sum()
    odom_len = np.linalg.norm(np.diff(sc.odom[:, :3, 3], axis=0), axis=1).sum()
    assert true_len > 2.0
    assert odom_len == pytest.approx(1.05 * true_len, rel=1e-9)
    same = ring_scene("street", 1, n_scans=15, odom_scale_error=0.0, odom_yaw_drift_rad_per_m=0.0)
    np.testing.assert_allclose(same.odom, same.poses, atol=1e-9)


# ------------------------------------------------------------------------------ MCAP


def test_mcap_round_trip(tmp_path):
    from dynslam_jax.io import open_recording
    from dynslam_jax.io.ros_read import read_clouds

    sc = ring_scene("street", 3, n_scans=4)
    path = tmp_path / "street.mcap"
    write_ring_scene_mcap(sc, path, poses="odom")
    with open_recording(path) as src:
        got = read_clouds(src, max_range_m=sc.sensor.max_range_m + 1.0)
    assert [len(c) for c in got.clouds] == [len(c) for c in sc.clouds]
    for a, b in zip(got.clouds, sc.clouds):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(got.stamps, sc.stamps, atol=1e-9)
    np.testing.assert_allclose(got.poses, sc.odom, atol=1e-6)
    bare = tmp_path / "bare.mcap"
    write_ring_scene_mcap(sc, bare, poses=None)
    with open_recording(bare) as src:
        assert read_clouds(src, max_range_m=101.0).poses is None
    with pytest.raises(ConfigError, match="poses"):
        write_ring_scene_mcap(sc, tmp_path / "x.mcap", poses="gps")


# ------------------------------------------------------------------------------ DUFOMap


def test_dufomap_on_a_lab_scene(lab):
    pytest.importorskip("dufomap")
    from dynslam_jax.peers import dufomap_cloud_labels

    labels = dufomap_cloud_labels(lab.clouds, lab.odom)
    assert [len(x) for x in labels] == [len(c) for c in lab.clouds]
    assert all(x.dtype == np.int8 for x in labels)
    lab_all, surf = np.concatenate(labels), np.concatenate(lab.surface)
    share = {name: lab_all[surf == CODE[name]].mean() for name in ("walker", "standing", "floor", "wall", "ceiling",
                                                                   "object")}
    assert share["walker"] >= 0.5 and share["standing"] >= 0.5  # measured 0.66 and 0.93
    assert max(share["floor"], share["wall"], share["ceiling"]) <= 0.01  # measured 0
    assert share["object"] <= 0.02


def test_dufomap_cloud_labels_checks_its_input():
    pytest.importorskip("dufomap")
    from dynslam_jax.errors import InputError
    from dynslam_jax.peers import dufomap_cloud_labels

    with pytest.raises(InputError, match="poses"):
        dufomap_cloud_labels([np.zeros((3, 3), np.float32)], np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(InputError, match="shape"):
        dufomap_cloud_labels([np.zeros((3, 2), np.float32)], np.eye(4)[None])

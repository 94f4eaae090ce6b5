"""3D clouds: range images, the projective (point-to-plane) association, per-point labels."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import cKDTree

from dynslam_jax import CloudLog, InputError, Params, read_labels
from dynslam_jax.clouds import (RingLayout, point_labels, range_image, range_images, ring_layout, ring_table, scan_points,
                                voxel_centroids, voxel_medoids, level_points)
from dynslam_jax.core.range_image import image_lookup
from dynslam_jax.io.labels import write_labels
from dynslam_jax.pipeline import classify_cloud_log
from dynslam_jax.sim import box_scene_3d
from dynslam_jax.sim.scene3d import cast_boxes

ELEV = np.deg2rad(np.linspace(-15.0, 15.0, 16))


def _room_cloud(origin=(0.0, 0.0, 0.7), azimuths=900):
    """One 16-ring scan of an empty 20 x 20 x 3 m room, sensor frame (axes aligned)."""
    az = np.linspace(-np.pi, np.pi, azimuths, endpoint=False)
    e, a = np.meshgrid(ELEV, az, indexing="ij")
    dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    o = np.asarray(origin, float)
    d = cast_boxes(o, dirs, np.array([[-10.0, -10.0, 0.0]]), np.array([[10.0, 10.0, 3.0]]), inside=True)
    return dirs * d[:, None]


def test_ring_table_finds_the_sensor_rings():
    cloud = _room_cloud()
    np.testing.assert_allclose(ring_table([cloud]), ELEV, atol=1e-9)
    # with a ring index per point (a PointCloud2 ring field) the table is the same
    rings = np.repeat(np.arange(16), 900)
    np.testing.assert_allclose(ring_table([cloud], [rings]), ELEV, atol=1e-9)
    layout = ring_layout([cloud])
    assert layout.columns >= 900 and layout.columns % 8 == 0
    # a cloud without rings (uniform random elevations) falls back to even 0.5 degree bins
    rng = np.random.default_rng(0)
    blob = rng.normal(size=(20000, 3))
    table = ring_table([blob])
    assert 100 < len(table) <= 400 and np.all(np.diff(table) > 0)


def test_range_image_planes_and_corners():
    cloud = _room_cloud()
    layout = ring_layout([cloud])
    cells = range_image(cloud, layout)
    kind, normal, pts = cells[..., 7], cells[..., 3:6], cells[..., :3]
    assert (kind > 0).sum() == len(cloud)  # one return per cell: nothing lost
    floor = (kind == 2) & (np.abs(pts[..., 2] + 0.7) < 1e-6)
    assert floor.sum() > 0.9 * (np.abs(pts[..., 2] + 0.7) < 1e-6).sum()
    nz = np.abs(normal[floor][:, 2])
    assert np.quantile(nz, 0.9) > 1 - 1e-6 and nz.min() > 0.999  # a few patches near walls tilt < 3 degrees
    # cells whose patch spans the floor and a wall are no plane
    corner = (kind > 0) & (np.abs(pts[..., 2] + 0.7) < 1e-6) & (np.max(np.abs(pts[..., :2]), axis=-1) > 9.9)
    assert corner.any() and not (kind[corner] == 2).any()
    # where two points land in one cell, the nearer is kept
    pair = np.array([[5.0, 0.0, 0.0], [6.0, 0.0, 0.0]])
    one = range_image(pair, RingLayout(np.array([0.0]), 64))
    assert (one[..., 7] > 0).sum() == 1 and one[..., 0].max() == 5.0


def test_point_to_plane_keeps_a_floor_still_and_sees_through_a_gone_point():
    """The floor seen by a companion 0.5 m ahead, sampled at other places: a reference floor
    point is on its plane (its nearest companion sample is tens of centimetres away); a point
    where the companion looks through to a wall is far from every surface; a point behind the
    wall is hidden."""
    ref_cloud = _room_cloud()
    comp_cloud = _room_cloud(origin=(0.5, 0.0, 0.7))
    layout = ring_layout([ref_cloud])
    cells = range_image(comp_cloud, layout)
    flat = jnp.asarray(cells.reshape(-1, 8))
    elev = jnp.asarray(layout.elevations_rad, jnp.float32)
    floor_ref = ref_cloud[(np.abs(ref_cloud[:, 2] + 0.7) < 1e-6) & (np.linalg.norm(ref_cloud[:, :2], axis=1) < 6)]
    qc = floor_ref - np.array([0.5, 0.0, 0.0])  # the same points in the companion's frame
    nearest = cKDTree(comp_cloud).query(qc)[0]
    assert np.median(nearest) > 0.1  # point to point: the footprint slid
    dist, visible = image_lookup(jnp.asarray(qc, jnp.float32), flat, 0, elev, columns=layout.columns, search_cols=3,
                                 occlusion_margin_m=0.3)
    dist, visible = np.asarray(dist), np.asarray(visible)
    assert np.quantile(dist[visible], 0.95) < 0.01
    # the floor points the companion cannot see are those below its lowest ring (half a gap)
    low = np.arctan2(qc[:, 2], np.hypot(qc[:, 0], qc[:, 1])) < ELEV[0] - np.deg2rad(1.0)
    np.testing.assert_array_equal(~visible, low)
    q = np.array([[4.0, 0.0, 0.3], [12.0, 0.0, 0.3]], np.float32)  # in the open; behind the wall (x = 9.5)
    dist, visible = image_lookup(jnp.asarray(q), flat, 0, elev, columns=layout.columns, search_cols=3,
                                 occlusion_margin_m=0.3)
    assert bool(visible[0]) and float(dist[0]) > 1.0
    assert not bool(visible[1])


@pytest.fixture(scope="module")
def floor_scene():
    sc = box_scene_3d(n_scans=16, sensor_speed_mps=1.0, rings=16, azimuths=900)
    pts, valid = zip(*(scan_points(c, 512, 4, seed=k) for k, c in enumerate(sc.clouds)))
    log = CloudLog(np.stack(pts), np.stack(valid), sc.poses, sc.stamps, 512, "true",
                   images=range_images(sc.clouds, ring_layout(sc.clouds)))
    ok = log.valid[:, :512]
    truth = np.array([sc.truth[k][cKDTree(sc.clouds[k]).query(log.points_m[k, :512])[1]] for k in range(16)])
    world_z = np.einsum("kij,knj->kni", sc.poses[:, :3, :3], log.points_m[:, :512].astype(float)) + sc.poses[:, None, :3, 3]
    floor = ok & (np.abs(world_z[..., 2]) < 0.05) & (truth == 0)
    return log, ok, truth, floor


def test_projective_association_keeps_the_floor_static(floor_scene):
    """On a scene with a floor, the point-to-plane association leaves it static and catches
    the box; the nearest-point association (the paper's) calls much of the floor dynamic.
    (Measuring the projective association point to point instead of along the plane's normal
    labels about a third of the floor dynamic here, and fails this test.)"""
    log, ok, truth, floor = floor_scene
    params = Params.clouds(window=8, delta0_m=0.1)  # a short scene of 16 scans: a short window, a looser delta
    lab = classify_cloud_log(log, params).labels
    assert (lab[floor] == 1).mean() < 0.01
    assert (lab[ok & (truth == 0)] == 0).mean() > 0.99
    assert (lab[ok & (truth == 1)] == 1).mean() > 0.6
    near = classify_cloud_log(log, params.replace(association="nearest")).labels
    assert (near[floor] == 1).mean() > 0.2


def test_point_labels_follow_the_nearest_player():
    players = np.array([[0.0, 0, 0], [10.0, 0, 0], [20.0, 0, 0]])
    labels = np.array([0, 1, -1], np.int8)
    pts = np.array([[1.0, 0, 0], [9.0, 0, 0], [19.0, 0, 0]])
    np.testing.assert_array_equal(point_labels(pts, players, labels), [0, 1, 1])  # -1 players unused
    np.testing.assert_array_equal(point_labels(pts, players, np.full(3, -1, np.int8)), [-1, -1, -1])


def test_point_labels_margin_gives_a_movers_points_its_label():
    """A point 0.3 m from a static player and 0.5 m from a dynamic one: the nearest player's
    label is static; within a margin of 0.25 m the mover's; all-static or all-dynamic players
    give their one label whatever the margin."""
    players = np.array([[0.0, 0, 0], [0.8, 0, 0], [5.0, 0, 0]])
    labels = np.array([0, 1, 0], np.int8)
    pts = np.array([[0.3, 0, 0], [0.1, 0, 0], [4.0, 0, 0]])
    np.testing.assert_array_equal(point_labels(pts, players, labels), [0, 0, 0])
    np.testing.assert_array_equal(point_labels(pts, players, labels, margin_m=0.25), [1, 0, 0])
    # a point on a level plane (a floor round a walker's feet) keeps its nearest player's label
    level = np.array([True, False, False])
    np.testing.assert_array_equal(point_labels(pts, players, labels, margin_m=0.25, level=level), [0, 0, 0])
    np.testing.assert_array_equal(point_labels(pts, players, labels, margin_m=3.5), [1, 1, 1])
    np.testing.assert_array_equal(point_labels(pts, players, np.zeros(3, np.int8), margin_m=1.0), [0, 0, 0])
    np.testing.assert_array_equal(point_labels(pts, players, np.ones(3, np.int8), margin_m=1.0), [1, 1, 1])


def test_floor_points_take_the_nearest_floor_players_label_not_a_walkers_foot():
    """A floor point 0.1 m from a walker's foot player (dynamic) and 0.4 m from a floor player
    (static): on a level plane with the players' levels known, it takes the floor player's
    label; without them, its nearest player's (the foot's). A floor player farther than
    LEVEL_PLAYER_M does not count: the nearest player's label again."""
    from dynslam_jax.clouds import LEVEL_PLAYER_M

    players = np.array([[2.0, 0, 0.1], [2.5, 0, 0.0], [8.0, 0, 0.0]])  # foot, floor, far floor
    labels = np.array([1, 0, 0], np.int8)
    player_level = np.array([False, True, True])
    pts = np.array([[2.1, 0, 0.0], [2.0, 0, 0.5]])  # a floor point by the foot; the walker's shin
    level = np.array([True, False])
    np.testing.assert_array_equal(point_labels(pts, players, labels, margin_m=0.5, level=level), [1, 1])
    np.testing.assert_array_equal(
        point_labels(pts, players, labels, margin_m=0.5, level=level, player_level=player_level), [0, 1])
    far = players.copy()
    far[1, 0] = 2.1 + LEVEL_PLAYER_M + 0.5
    np.testing.assert_array_equal(
        point_labels(pts, far, labels, margin_m=0.5, level=level, player_level=player_level), [1, 1])


def _corner_cloud(rng, spacing=0.02, noise=0.005):
    """Points on a floor (z = 0, x in [0, 2]) meeting a wall (x = 0, z in [0, 2]), y in [0, 2]:
    the junction of two surfaces, as at the foot of every wall, pillar and parked car."""
    g = np.arange(0.0, 2.0, spacing)
    a, b = np.meshgrid(g, g, indexing="ij")
    floor = np.stack([a.ravel(), b.ravel(), np.zeros(a.size)], -1)
    wall = np.stack([np.zeros(a.size), b.ravel(), a.ravel()], -1)
    pts = np.concatenate([floor, wall])
    return pts + rng.normal(0.0, noise, pts.shape)


def test_level_points_are_the_floor_and_ceiling():
    """In a room's range image, the points on the floor and the ceiling are on level planes,
    those on the walls are not (nor the rings next to a wall: their patch holds a corner)."""
    cloud = _room_cloud()
    layout = ring_layout([cloud])
    level = level_points(cloud, range_image(cloud, layout), layout)
    z, across = cloud[:, 2], np.hypot(cloud[:, 0], cloud[:, 1])
    floor, ceiling = np.abs(z + 0.7) < 1e-6, np.abs(z - 2.3) < 1e-6
    assert level[floor & (across < 6.0)].mean() > 0.95
    assert level[ceiling & (z / across > np.tan(np.deg2rad(14.0)))].mean() > 0.95  # the top ring, 8.6 m out
    assert level[~floor & ~ceiling].mean() < 0.02


def test_voxel_medoids_lie_on_the_surfaces_where_centroids_float():
    """Where a floor meets a wall, a voxel holding both has its centroid between them, off
    every surface (a companion reads the gap as motion); its medoid is a measured point, one
    per voxel, the nearest to the centroid."""
    pts = _corner_cloud(np.random.default_rng(0))
    voxel = 0.3
    med, cen = voxel_medoids(pts, voxel), voxel_centroids(pts, voxel)
    assert len(med) == len(cen)
    assert np.all(cKDTree(pts).query(med)[0] == 0.0)  # measured points
    assert len(np.unique(np.floor((med - pts.min(axis=0)) / voxel), axis=0)) == len(med)  # one per voxel

    def off_surface(q):
        return np.minimum(np.abs(q[:, 0]), np.abs(q[:, 2]))  # distance to the nearer of the two planes

    assert off_surface(cen).max() > 0.05  # the junction's centroids float
    assert off_surface(med).max() < 0.03  # within the noise (5 mm sigma)
    # the players of a scan drawn with 'medoid' are points of the cloud
    players, valid = scan_points(pts, 64, 0, seed=1, sampling="medoid")
    assert valid.all() and np.all(cKDTree(pts).query(players)[0] < 1e-6)


def test_point_labels_in_the_labels_file(tmp_path):
    labels = np.zeros((2, 4), np.int8)
    points = [np.array([0, 1, -1], np.int8), np.array([1], np.int8)]
    path = tmp_path / "a.npz"
    write_labels(path, labels, np.arange(2.0), "{}", point_labels=points)
    back = read_labels(path).point_labels
    assert len(back) == 2 and all(np.array_equal(a, b) for a, b in zip(back, points))
    assert read_labels(path).point_labels[1].dtype == np.int8
    # a file whose offsets do not add up is refused with one line naming it
    bad = tmp_path / "bad.npz"
    np.savez(bad, labels=labels, stamps=np.arange(2.0), params=np.array("{}"), point_labels=np.zeros(3, np.int8),
             point_offsets=np.array([0, 2, 5]))
    with pytest.raises(InputError, match="bad.npz: point_labels"):
        read_labels(bad)
    half = tmp_path / "half.npz"
    np.savez(half, labels=labels, stamps=np.arange(2.0), params=np.array("{}"), point_labels=np.zeros(3, np.int8))
    with pytest.raises(InputError, match="half.npz: point_labels without point_offsets"):
        read_labels(half)


def test_ring_field_gives_the_ring_table(tmp_path):
    """Where the elevations do not fall into narrow rings (lasers mounted off the centre smear
    them), clustering cannot find the rings; a PointCloud2 ``ring`` field gives one row each."""
    from dynslam_jax.batch import read_cloud_log
    from dynslam_jax.io.mcap import write_mcap_clouds

    rng = np.random.default_rng(0)
    clouds, rings = [], []
    for k in range(12):
        c = _room_cloud(origin=(0.2 * k, 0.0, 0.7))
        ring = np.repeat(np.arange(16), 900)
        c = c + np.c_[np.zeros((len(c), 2)), rng.normal(0.0, 0.1, len(c))]  # smeared elevations
        clouds.append(c)
        rings.append(ring)
    poses = np.tile(np.eye(4), (12, 1, 1))
    poses[:, 0, 3] = 0.2 * np.arange(12)
    assert len(ring_table(clouds)) > 16  # the elevations alone: even bins
    path = tmp_path / "rings.mcap"
    write_mcap_clouds(clouds, np.arange(12) * 0.1, path, poses=poses, rings=rings)
    log = read_cloud_log(path, Params.clouds(cloud_players=256)).log
    assert log.images.elevations_rad.shape == (16,)
    np.testing.assert_allclose(log.images.elevations_rad, ELEV, atol=np.deg2rad(0.5))


def test_alignment_recovers_a_drifted_increment():
    """A companion 0.5 m ahead whose odometry increment is off by 5 cm and 1 degree of yaw: the
    point-to-plane alignment against its range image finds the true increment."""
    from dynslam_jax.core.range_image import align_to_image

    ref = _room_cloud()
    comp = _room_cloud(origin=(0.5, 0.0, 0.7))
    layout = ring_layout([comp])
    flat = jnp.asarray(range_image(comp, layout).reshape(-1, 8))
    rng = np.random.default_rng(0)
    q = ref[rng.choice(len(ref), 1024, replace=False)].astype(np.float32)
    true = np.eye(4)
    true[0, 3] = -0.5  # reference frame -> companion frame
    yaw = np.deg2rad(1.0)
    err = np.eye(4)
    err[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    err[:3, 3] = [0.05, -0.03, 0.0]
    T0 = (err @ true).astype(np.float32)
    T = np.asarray(align_to_image(jnp.asarray(q), jnp.ones(len(q), bool), flat, 0, jnp.asarray(T0),
                                  jnp.asarray(layout.elevations_rad, jnp.float32), columns=layout.columns,
                                  search_cols=1, iterations=8, kernel_m=0.1, gate_m=1.0))
    np.testing.assert_allclose(T[:3, 3], true[:3, 3], atol=0.01)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=2e-3)
    before = np.abs(T0[:3, 3] - true[:3, 3]).max()
    assert before > 0.04  # it did move


def test_simulate_classify_score_a_3d_scene_per_point(tmp_path):
    """The newcomer's path for 3D: simulate a ring-lidar scene, classify it (the cloud preset
    picked from the input), score it per point against the truth."""
    import json

    from typer.testing import CliRunner

    from dynslam_jax.cli import app

    runner = CliRunner()
    res = runner.invoke(app, ["simulate", "lab3d", "-o", str(tmp_path), "--seed", "11", "--set", "n_scans=24"])
    assert res.exit_code == 0, res.output
    log, truth = tmp_path / "lab3d-seed11.mcap", tmp_path / "lab3d-seed11.truth.npz"
    t = read_labels(truth)
    assert len(t.point_labels) == 24 and (np.concatenate(t.point_labels) == 1).any()
    out = tmp_path / "lab.labels.npz"
    res = runner.invoke(app, ["classify", str(log), "-o", str(out), "-q", "--cloud-players", "512", "--window", "12"])
    assert res.exit_code == 0, res.output
    assert "preset 'clouds'" in res.output
    assert [len(a) for a in read_labels(out).point_labels] == [len(a) for a in t.point_labels]
    assert read_labels(out).point_map_labels is None  # map labels are off for clouds by default
    # with --map-labels the file holds every point's map label too, scan by scan
    mapped = tmp_path / "lab.map.npz"
    res = runner.invoke(app, ["classify", str(log), "-o", str(mapped), "-q", "--cloud-players", "512", "--window", "12",
                              "--map-labels"])
    assert res.exit_code == 0, res.output
    m = read_labels(mapped)
    assert m.map_labels is not None and m.map_labels.shape == m.labels.shape
    assert [len(a) for a in m.point_map_labels] == [len(a) for a in t.point_labels]
    assert set(np.unique(np.concatenate(m.point_map_labels))) <= {-1, 0, 1}
    np.testing.assert_array_equal(np.concatenate(m.point_labels), np.concatenate(read_labels(out).point_labels))
    assert [len(a) for a in t.point_map_labels] == [len(a) for a in t.point_labels]  # the transient truth
    res = runner.invoke(app, ["score", str(truth), str(mapped), "--json"])
    assert res.exit_code == 0, res.output
    scored = json.loads(res.output)
    assert scored["point_map_labels"]["n_dynamic"] == int((np.concatenate(t.point_map_labels) == 1).sum())
    assert scored["point_map_labels"]["aa"] > 0.8  # measured 0.966
    assert "point_map_labels" not in json.loads(runner.invoke(app, ["score", str(truth), str(out), "--json"]).output)
    res = runner.invoke(app, ["score", str(truth), str(out), "--json"])
    assert res.exit_code == 0, res.output
    points = json.loads(res.output)["points"]
    assert points["sa"] > 0.95 and points["da"] > 0.75  # measured 0.998 / 0.807
    # a prediction for other clouds is refused with one line naming it
    other = tmp_path / "other.npz"
    write_labels(other, np.zeros((24, 4), np.int8), np.arange(24.0), "{}",
                 point_labels=[np.zeros(3, np.int8)] * 24)
    res = runner.invoke(app, ["score", str(truth), str(other)])
    assert res.exit_code != 0 and "other.npz: point labels" in res.output


def test_scan_to_scan_alignment_undoes_odometry_drift(floor_scene):
    """Odometry whose heading drifts by 0.03 rad a scan moves walls 10 m away by 30 cm a scan:
    refined scan to scan (the default) the static world stays static; from the odometry as it
    is, much of it is labelled dynamic."""
    log, ok, truth, _ = floor_scene
    drifted = log.poses.copy()
    for k in range(log.n_scans):
        yaw = 0.03 * k
        R = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
        drifted[k, :3, :3] = R @ log.poses[k, :3, :3]
    import dataclasses

    bad = dataclasses.replace(log, poses=drifted)
    params = Params.clouds(window=8, delta0_m=0.1)  # a short scene of 16 scans: a short window, a looser delta
    static = ok & (truth == 0)
    refined = classify_cloud_log(bad, params).labels
    raw = classify_cloud_log(bad, params.replace(pose_refinement="odometry")).labels
    assert (refined[static] == 1).mean() < 0.02
    assert (raw[static] == 1).mean() > 0.1


@pytest.fixture(scope="module")
def lab_with_map_labels(tmp_path_factory):
    """A generated 16-ring lab (40 scans, odometry poses) classified with map labels on."""
    from dynslam_jax.batch import read_cloud_log
    from dynslam_jax.sim.lidar3d import ring_scene, write_ring_scene_mcap

    scene = ring_scene("lab", 11, n_scans=40)
    path = tmp_path_factory.mktemp("lab3d") / "lab.mcap"
    write_ring_scene_mcap(scene, path, poses="odom")
    params = Params.clouds(cloud_players=512, window=12, map_labels=True)
    read = read_cloud_log(path, params)
    res = classify_cloud_log(read.log, params)
    pts, ok = read.log.players()
    nearest = [cKDTree(scene.clouds[k]).query(pts[k])[1] for k in range(read.log.n_scans)]

    def of_players(per_point):
        return np.stack([np.where(ok[k], per_point[k][nearest[k]], -1) for k in range(read.log.n_scans)])

    return res, of_players(scene.transient), of_players(scene.surface), of_players(scene.truth)


def test_cloud_map_labels_catch_what_stands_and_leaves(lab_with_map_labels):
    """The person who stands for most of the log and then walks away is not moving while it
    stands (the window labels call it static) but other times of the log see through where it
    stood: the map labels call it not permanent (measured 0.96 of its players; the window
    labels 0), and keep the permanent world permanent (0.993). (Without the long-horizon
    evidence -- map_threshold 100, far above any companion count -- none of the standing
    person's players is caught and the first assertion fails.)"""
    from dynslam_jax.sim.lidar3d import STANDING

    res, transient, surface, truth = lab_with_map_labels
    assert res.map_labels is not None and res.map_labels.shape == res.labels.shape
    standing = (surface == STANDING) & (truth == 0) & (transient == 1)  # standing still, not permanent
    assert standing.sum() > 50
    assert (res.map_labels[standing] == 1).mean() > 0.6
    assert (res.labels[standing] == 1).mean() < 0.3
    permanent = (transient == 0) & (res.labels >= 0)
    assert (res.map_labels[permanent] == 0).mean() > 0.95
    moving = (truth == 1) & (res.labels == 1)
    assert (res.map_labels[moving] == 1).mean() > 0.9  # what moves now is not permanent either


def test_cloud_map_labels_off_by_default_for_clouds():
    assert Params.clouds().map_labels is False and Params().map_labels is True


def test_labelled_cloud_carries_map_labels():
    """The labelled PointCloud2 gets a map_label field after label where map labels exist."""
    from types import SimpleNamespace

    from dynslam_jax.io.mcap_write import _labelled_cloud

    header = SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0), frame_id="lidar")
    pts = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], np.float32)
    plain = _labelled_cloud(SimpleNamespace(header=header), pts, np.array([0, 1], np.int8))
    assert [f["name"] for f in plain["fields"]] == ["x", "y", "z", "label"]
    both = _labelled_cloud(SimpleNamespace(header=header), pts, np.array([0, 1], np.int8), np.array([1, 1], np.int8))
    assert [f["name"] for f in both["fields"]] == ["x", "y", "z", "label", "map_label"]
    rec = np.frombuffer(both["data"], np.dtype({"names": ["label", "map_label"], "formats": ["i1", "i1"],
                                                 "offsets": [12, 13], "itemsize": 16}))
    np.testing.assert_array_equal(rec["label"], [0, 1])
    np.testing.assert_array_equal(rec["map_label"], [1, 1])

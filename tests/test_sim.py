"""The simulator: geometry, truth labels, odometry drift, files."""

import math

import numpy as np
import pytest

from dynslam_jax.errors import ConfigError
from dynslam_jax.io import read_labels, read_log
from dynslam_jax.sim import SCENES, OdometryNoise, Sensor, World, demo_scene, make_scene, odometry, simulate, write_scene
from dynslam_jax.sim.raycast import box_segments, cast_boxes, cast_circles, cast_segments
from dynslam_jax.sim.kinematics import increments
from dynslam_jax.sim.world import LEG_RADIUS_M, _mover_states

QUIET = OdometryNoise(0.0, 0.0, 0.0, 0.0, 0.0)


def test_beam_towards_a_wall_reads_its_distance():
    world = World(np.array([(5.0, -20.0, 5.0, 20.0)]))
    sensor = Sensor(n_beams=181, range_noise_m=0.01, range_noise_per_m=0.0, dropout=0.0)
    sc = simulate(world, [], np.array([[0.0, 0.0], [1.0, 0.0]]), robot_speed_mps=0.0, n_scans=3, seed=0,
                  sensor=sensor, odom=QUIET)
    ang = sc.log.beam_angles_rad
    front = np.abs(ang) < 1.2  # beams that reach the wall within 20 m of the axis
    expected = 5.0 / np.cos(ang[front])
    err = sc.log.ranges_m[:, front] - expected
    assert np.all(np.abs(err) < 5 * 0.01)  # within five standard deviations
    assert abs(err.std() - 0.01) < 0.003
    assert np.all(sc.truth[:, front] == 0)


def test_boxes_match_their_four_walls():
    rng = np.random.default_rng(0)
    o = rng.uniform(-6, 6, (400, 2))
    a = rng.uniform(-np.pi, np.pi, 400)
    d = np.stack([np.cos(a), np.sin(a)], 1)
    c, th, half = np.array([1.0, -0.5]), 0.7, np.array([2.0, 0.8])
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    w = corners @ rot.T + c
    segs = np.array([np.r_[w[i], w[(i + 1) % 4]] for i in range(4)])
    outside = ~np.all(np.abs((o - c) @ rot) < half, axis=1)
    got, which = cast_boxes(o, d, c[None], np.array([th]), half[None])
    ref = cast_segments(o, d, segs)
    np.testing.assert_allclose(got[outside], ref[outside], rtol=1e-9)
    assert np.all((which >= 0) == np.isfinite(got))
    assert np.all(np.isfinite(ref[outside]) | np.isinf(got[outside]))
    assert len(box_segments(0, 0, 1, 1)) == 4


def _ray_circle(o, d, c, r):
    w = c - o
    b = w @ d
    disc = b * b - (w @ w - r * r)
    if disc < 0:
        return math.inf
    t = b - math.sqrt(disc)
    return t if t > 1e-9 else math.inf


def test_labels_are_one_exactly_for_beams_on_moving_objects():
    """Recompute every beam by a plain loop over shapes and compare the truth labels."""
    sc = make_scene("stop_and_go", 3, n_scans=30, n_beams=45, dropout=0.0, n_people=6)
    from dynslam_jax.sim import scenes as sc_mod  # rebuild the same movers the family drew

    captured = {}
    orig = sc_mod.simulate

    def spy(world, movers, robot_path, **kw):
        captured.update(world=world, movers=movers)
        return orig(world, movers, robot_path, **kw)

    sc_mod.simulate = spy
    try:
        again = sc_mod.make_scene("stop_and_go", 3, n_scans=30, n_beams=45, dropout=0.0, n_people=6)
    finally:
        sc_mod.simulate = orig
    np.testing.assert_array_equal(again.truth, sc.truth)  # deterministic per seed
    world, movers = captured["world"], captured["movers"]
    t = np.arange(30) * 0.2
    legs, owner, _, _, _, _, moving = _mover_states(movers, t)
    walls = np.concatenate([world.segments] + [
        np.array([np.r_[p, q] for p, q in zip(w, np.roll(w, -1, 0))])
        for w in (np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * b[3:5]
                  @ np.array([[np.cos(b[2]), np.sin(b[2])], [-np.sin(b[2]), np.cos(b[2])]]) + b[:2]
                  for b in world.boxes)])
    n_moving_hits = n_still_hits = 0
    for k in range(30):
        x, y, th = sc.true_poses[k]
        for i, a in enumerate(sc.log.beam_angles_rad):
            o, d = np.array([x, y]), np.array([math.cos(th + a), math.sin(th + a)])
            best, label = cast_segments(o[None], d[None], walls)[0], 0
            for j, leg in enumerate(legs[k]):
                if np.linalg.norm(leg - o) < LEG_RADIUS_M + 0.05:
                    continue
                tt = _ray_circle(o, d, leg, LEG_RADIUS_M)
                if tt < best:
                    best, label = tt, int(moving[k, owner[j]])
            expected = label if best < 30.0 else -1
            assert sc.truth[k, i] == expected, (k, i)
            if expected == 1:
                n_moving_hits += 1
            elif best < 30.0 and any(_ray_circle(o, d, leg, LEG_RADIUS_M) == best for leg in legs[k]):
                n_still_hits += 1
    assert n_moving_hits > 0 and n_still_hits > 0  # both walking and standing people were seen


def test_odometry_drift_has_the_configured_statistics():
    n = 20000
    step = 0.05
    s = np.arange(n) * step
    true = np.stack([s, np.zeros(n), np.zeros(n)], 1)
    noise = OdometryNoise(trans_sigma_m_per_sqrt_m=0.02, rot_sigma_rad_per_sqrt_m=0.01,
                          turn_sigma_rad_per_sqrt_rad=0.0, rot_bias_rad_per_m=0.003, scale_bias=0.01)
    odo = odometry(true, noise, np.random.default_rng(1))
    err = increments(odo) - increments(true)
    z = err / math.sqrt(step)
    assert abs(z[:, 1].std() - 0.02) < 0.02 * 0.05
    assert abs((err[:, 0] - 0.01 * step).std() / math.sqrt(step) - 0.02) < 0.02 * 0.05
    assert abs(err[:, 0].mean() / step - 0.01) < 0.002  # scale bias
    assert abs((err[:, 2] - 0.003 * step).std() / math.sqrt(step) - 0.01) < 0.01 * 0.05
    se = 0.01 * math.sqrt(step) / math.sqrt(n) / step  # standard error of the bias estimate
    assert abs(err[:, 2].mean() / step - 0.003) < 4 * se  # heading bias per metre
    # and it drifts: the heading error after 1 km is about the bias times the distance
    assert abs(odo[-1, 2] - 0.003 * s[-1]) < 5 * 0.01 * math.sqrt(s[-1])


def test_every_family_builds_and_is_deterministic():
    for name in SCENES:
        a = make_scene(name, 5, n_scans=25)
        b = make_scene(name, 5, n_scans=25)
        c = make_scene(name, 6, n_scans=25)
        np.testing.assert_array_equal(a.log.ranges_m, b.log.ranges_m)
        np.testing.assert_array_equal(a.truth, b.truth)
        assert not np.array_equal(a.log.ranges_m, c.log.ranges_m)
        assert np.array_equal(a.log.valid, a.truth >= 0)
        dyn = (a.truth == 1).sum()
        assert (dyn == 0) == (name == "corridor" or name.endswith("_static")), name


def test_family_properties():
    crowd = make_scene("crowd", 0)
    share = (crowd.truth == 1).sum(1) / (crowd.truth >= 0).sum(1)
    assert share.max() > 0.5  # movers are the majority of beams in some scans
    follow = make_scene("follow", 0, gap_m=1.5)
    k, i = np.nonzero(follow.truth == 1)
    r = follow.log.ranges_m[k, i]
    assert np.all(r < 1.8) and np.all(r > 1.1)  # the person stays just ahead
    street = make_scene("street", 0)
    k, i = np.nonzero(street.truth == 1)
    assert street.log.ranges_m[k, i].max() > 20.0  # movers seen at long range
    with pytest.raises(ConfigError):
        make_scene("street", 0, max_range_m=100.0)
    with pytest.raises(ConfigError):
        make_scene("nope")


def test_written_scene_reads_back(tmp_path):
    sc = make_scene("street", 2, n_scans=25)
    paths = write_scene(sc, tmp_path, "street", {"scene": "street"})
    log = read_log(paths["log"])
    np.testing.assert_array_equal(log.valid, sc.log.valid)
    np.testing.assert_allclose(log.ranges_m[log.valid], sc.log.ranges_m[sc.log.valid], atol=1e-5)
    np.testing.assert_allclose(log.laser_poses, sc.log.laser_poses, atol=1e-6)  # 6 decimals in the file
    np.testing.assert_allclose(log.stamps, sc.log.stamps, atol=1e-6)
    truth = read_labels(paths["truth"])
    np.testing.assert_array_equal(truth.labels, sc.truth)
    tum = np.loadtxt(paths["poses"])
    assert tum.shape == (25, 8)
    np.testing.assert_allclose(tum[:, 1:3], sc.true_poses[:, :2], atol=1e-6)
    np.testing.assert_allclose(2 * np.arctan2(tum[:, 6], tum[:, 7]), sc.true_poses[:, 2], atol=1e-6)


def test_circles_accept_a_batch_of_scans():
    rng = np.random.default_rng(2)
    o, a = rng.uniform(-3, 3, (4, 10, 2)), rng.uniform(-np.pi, np.pi, (4, 10))
    d = np.stack([np.cos(a), np.sin(a)], -1)
    c = rng.uniform(-3, 3, (4, 5, 2))
    r = np.full(5, 0.4)
    dist, which = cast_circles(o, d, c, r)
    for k in range(4):
        ref, rw = cast_circles(o[k], d[k], c[k], r)
        np.testing.assert_allclose(dist[k], ref)
        np.testing.assert_array_equal(which[k], rw)


def test_demo_scene_still_has_a_walker():
    sc = demo_scene(n_scans=30)
    assert (sc.truth == 1).sum() > 0 and sc.log.n_scans == 30


def test_recording_gives_the_world_a_family_built():
    """`recording()` yields what `simulate` was called with: the true geometry of a generated
    scene (diagnostics cast rays into it); outside the block nothing is recorded."""
    from dynslam_jax.sim import World, make_scene, recording

    with recording() as built:
        scene = make_scene("parking", 1, n_scans=20)
    make_scene("corridor", 1, n_scans=20)  # after the block: not recorded
    assert len(built) == 1
    world, movers = built[0]
    assert isinstance(world, World) and len(world.segments) > 0
    assert len(movers) > 0 and scene.map_truth is not None and (scene.map_truth == 1).any()

"""The simulator's sensors, timing faults, trajectories and the families whose geometry follows
the seed (rooms, hall, turning and their static variants)."""

import dataclasses
import hashlib
import math

import numpy as np
import pytest

from dynslam_jax.errors import ConfigError
from dynslam_jax.io import read_labels, read_log
from dynslam_jax.io.text import beam_angles
from dynslam_jax.sim import (
    Mover, OdometryNoise, Sensor, World, drive, log_suffix, make_scene, sensor_angles, simulate,
    write_scene,
)
from dynslam_jax.sim.building import point_box_distance, point_segment_distance, random_building
from dynslam_jax.sim.hall import random_hall
from dynslam_jax.sim.visits import RouteKnobs, robot_route, walkers
from dynslam_jax.sim.raycast import cast_boxes, cast_circles, cast_segments
from dynslam_jax.sim.scenes import FURNISHED_LAYOUT, ROOMS_LAYOUT, TURNING_LAYOUT, drawn_sensor as _drawn_sensor
from dynslam_jax.sim.scenes import seed_stream as _stream
from dynslam_jax.sim.world import LEG_RADIUS_M, _cast_walls, _mover_states

QUIET = OdometryNoise(0.0, 0.0, 0.0, 0.0, 0.0)
NEW = ("rooms", "rooms_static", "hall", "turning", "turning_static", "furnished", "furnished_static")


def _digest(sc) -> str:
    h = hashlib.sha256()
    for a in (sc.log.ranges_m, sc.log.valid, sc.log.beam_angles_rad, sc.log.laser_poses, sc.log.stamps, sc.truth,
              sc.true_poses):
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


# Computed on commit 40e36db (before sensors with other fields of view, timing faults and the
# new families), numpy 2 on x86-64: the older families must stay the same bit for bit.
PINNED = {("office", 11): "00e4de46fde824f1", ("crowd", 12): "82ca6320bb95bcb6", ("corridor", 1): "222b57f1ace37ee7",
          ("street", 1): "d915bebf43d2ac84", ("stop_and_go", 1): "aabe61276a29e607", ("follow", 1): "656b47898201c8d3"}


def test_existing_families_are_unchanged_bit_for_bit():
    for (name, seed), digest in PINNED.items():
        assert _digest(make_scene(name, seed)) == digest, name


# ------------------------------------------------------------------------------ sensors


def test_sensor_angles():
    np.testing.assert_array_equal(sensor_angles(Sensor(n_beams=361)), beam_angles(361))  # bit for bit
    wide = sensor_angles(Sensor(n_beams=1080, fov_rad=math.radians(270)))
    np.testing.assert_allclose(wide, np.radians(-135 + 0.25 * np.arange(1080)), atol=1e-12)
    full = sensor_angles(Sensor(n_beams=360, fov_rad=2 * math.pi))
    assert full[0] == -math.pi and full[-1] < math.pi


def test_drawn_sensors_vary_with_the_seed_and_overrides_win():
    drawn = [_drawn_sensor(_stream(s, 7, 3), "random", n_beams=0, fov_deg=0.0, max_range_m=0.0, range_noise_m=-1.0,
                           scan_time_s=-1.0, dropout=0.005, dt_s=0.2) for s in range(40)]
    fov = np.degrees([d.fov_rad for d in drawn])
    spacing = fov / [d.n_beams for d in drawn]
    assert set(np.round(fov)) == {180, 190, 240, 270}
    assert np.all((spacing > 0.249) & (spacing < 1.001)) and len(set(np.round(spacing, 3))) == 4
    assert all(8 <= d.max_range_m <= 30 and 0.005 <= d.range_noise_m <= 0.03 for d in drawn)
    assert all(0 < d.scan_time_s <= 0.1 for d in drawn)
    sc = make_scene("rooms", 3, n_scans=4, sensor="default")
    np.testing.assert_array_equal(sc.log.beam_angles_rad, beam_angles(180))
    sc = make_scene("rooms", 3, n_scans=4, fov_deg=270.0, n_beams=540)
    assert sc.log.n_beams == 540
    np.testing.assert_allclose(sc.log.beam_angles_rad, np.radians(-135 + 0.5 * np.arange(540)), atol=1e-12)
    with pytest.raises(ConfigError):
        make_scene("rooms", 3, sensor="fancy")


def test_skewed_scan_casts_each_beam_at_its_own_instant():
    """Driving at 1 m/s at a wall 6 m ahead, a 0.2 s sweep: beam i reads the wall from where the
    robot is when it fires; a person crossing is labelled where the leg is at that instant."""
    world = World(np.array([(6.0, -30.0, 6.0, 30.0)]))
    sensor = Sensor(n_beams=181, range_noise_m=0.0, range_noise_per_m=0.0, dropout=0.0, scan_time_s=0.2)
    person = Mover("person", np.array([[4.0, -3.0], [4.0, 3.0]]), 1.0, start_m=0.0)
    sc = simulate(world, [person], np.array([[0.0, 0.0], [10.0, 0.0]]), robot_speed_mps=1.0, n_scans=6, seed=0,
                  sensor=sensor, odom=QUIET)
    ang = sc.log.beam_angles_rad
    t_beam = np.arange(6)[:, None] * 0.2 + np.arange(181)[None, :] / 181 * 0.2
    x = t_beam * 1.0  # the robot's position at each beam's instant
    front = np.abs(ang) < 1.3
    wall = sc.truth == 0
    expected = (6.0 - x) / np.cos(ang)[None, :]
    np.testing.assert_allclose(sc.log.ranges_m[wall & front[None]], expected[wall & front[None]], rtol=1e-5)
    legs, *_ = _mover_states([person], t_beam.reshape(-1))  # (N*B, 2, 2) legs at each beam's instant
    o = np.stack([x.reshape(-1), np.zeros(x.size)], 1)[:, None, :]
    d = np.stack([np.cos(ang), np.sin(ang)], 1)[None].repeat(6, 0).reshape(-1, 1, 2)
    d_leg, _ = cast_circles(o, d, legs, np.full(2, LEG_RADIUS_M))
    on_leg = (d_leg.reshape(6, 181) < expected) & np.isfinite(d_leg.reshape(6, 181))
    assert on_leg.sum() > 0
    np.testing.assert_array_equal(sc.truth == 1, on_leg)


# ------------------------------------------------------------------------------ trajectories and timing


def _turning_trajectory(duration=25.0):
    # 3 m east, turn in place left 90 deg, 3 m north, smooth right turn, 3 m east
    wp = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [6.0, 3.0]])
    return drive(wp, speed_mps=0.5, in_place=np.array([False, True, False, False]),
                 turn_rates_rad_s=np.full(4, 1.3), duration_s=duration)


def test_drive_turns_in_place_and_smoothly():
    tr = _turning_trajectory()
    rate = tr.turn_rate(tr.t)
    step = np.linalg.norm(np.diff(tr.poses[:, :2], axis=0), axis=1) / np.diff(tr.t)
    assert step.max() <= 0.5 + 1e-9 and np.abs(rate).max() <= 1.3 + 1e-9
    assert np.all(np.abs(np.diff(tr.poses[:, 2])) < 1.3 * 0.01 + 1e-9)  # heading continuous
    in_place = (np.abs(rate) > 0.05) & (tr.poses[:, 0] == 3.0) & (tr.poses[:, 1] == 0.0)
    assert 1.2 < in_place.sum() * 0.01 < 2.0  # 90 deg in place at up to 1.3 rad/s, 3 rad/s^2
    assert np.all(step[in_place[:-1] & in_place[1:]] == 0)  # standing while rotating
    smooth = (np.abs(rate) > 0.05) & (tr.poses[:, 1] > 2.0)
    assert smooth.any() and step[smooth[:-1]].min() > 0.45  # the arc is driven at speed
    np.testing.assert_allclose(tr.poses[-1], [6.0, 3.0, 0.0], atol=1e-9)  # left 90 deg, then right 90 deg


def test_time_offset_makes_the_logged_heading_lead_by_omega_times_offset():
    tr = _turning_trajectory()
    world = World(np.array([(-2.0, -2.0, 8.0, -2.0), (8.0, -2.0, 8.0, 6.0), (8.0, 6.0, -2.0, 6.0), (-2.0, 6.0, -2.0, -2.0)]))
    sensor = Sensor(n_beams=30, dt_s=0.1)
    plain = simulate(world, [], tr, n_scans=120, seed=1, sensor=sensor, odom=QUIET)
    np.testing.assert_allclose(plain.log.laser_poses, plain.true_poses, atol=1e-12)  # no noise, no offset
    late = simulate(world, [], tr, n_scans=120, seed=1, sensor=sensor, odom=dataclasses.replace(QUIET, time_offset_s=0.05))
    t = np.arange(120) * 0.1
    np.testing.assert_allclose(late.log.stamps, t + 0.05, atol=1e-12)
    np.testing.assert_allclose(late.true_poses, plain.true_poses)
    np.testing.assert_allclose(late.log.laser_poses, tr.at(t + 0.05), atol=1e-9)  # the pose at the stamp
    lead = late.log.laser_poses[:, 2] - late.true_poses[:, 2]
    omega = tr.turn_rate(t)
    steady = (np.abs(omega) > 1.25) & (np.abs(tr.turn_rate(t + 0.05)) > 1.25)
    assert steady.sum() >= 3
    np.testing.assert_allclose(lead[steady], omega[steady] * 0.05, atol=2e-3)
    # With other odometry errors, the offset reads the same odometry later: the lead is the
    # odometry's own turn over the offset (3 % more with a turn scale bias of 0.03).
    for noise, tol in ((dataclasses.replace(QUIET, turn_scale_bias=0.03), 0.01),
                       (OdometryNoise(turn_scale_bias=0.03, slip_per_rad=0.03), 0.35)):
        a = simulate(world, [], tr, n_scans=120, seed=1, sensor=sensor, odom=noise)
        b = simulate(world, [], tr, n_scans=120, seed=1, sensor=sensor, odom=dataclasses.replace(noise, time_offset_s=0.05))
        gain = (b.log.laser_poses[steady, 2] - a.log.laser_poses[steady, 2]) / (omega[steady] * 0.05)
        assert np.all(np.abs(gain - 1.03) < tol) and abs(gain.mean() - 1.03) < tol / 2


def test_stamp_jitter_keeps_stamps_strictly_increasing_and_acquisition_regular():
    sc = make_scene("turning_static", 2, n_scans=200)
    dt, jitter, offset = 0.1, 0.03, 0.04
    d = np.diff(sc.log.stamps)
    assert np.all(d > 0) and d.min() >= dt - 2 * jitter - 1e-12 and d.max() <= dt + 2 * jitter + 1e-12
    assert d.std() > 0.01  # intervals vary, like robotdata5's 0.07 / 0.15 s
    err = sc.log.stamps - offset - np.arange(200) * dt  # acquisition regular from t = 0
    assert np.all(np.abs(err) <= jitter + 1e-12) and err.std() > 0.01
    with pytest.raises(ConfigError):
        make_scene("turning", 0, stamp_jitter_s=0.05)  # not below dt_s / 2: stamps could cross
    shifted = simulate(World(np.zeros((0, 4))), [], np.array([[0.0, 0.0], [1.0, 0.0]]), robot_speed_mps=0.1, n_scans=50,
                       seed=3, odom=dataclasses.replace(QUIET, stamp_jitter_s=0.05))
    assert shifted.log.stamps.min() >= 0 and np.all(np.diff(shifted.log.stamps) > 0)


def test_turning_faults_break_odometry_in_turns():
    """The heading error accumulated over 0.5 s (5 scans) during turns of turning_static, with
    its default timing and turn faults and with them switched off; and what a classifier that
    trusts odometry compares (projective range differences of 5-10 m returns, 0.5 s apart)."""
    off = dict(time_offset_s=0.0, stamp_jitter_s=0.0, turn_scale_bias=0.0, slip_per_rad=0.0, lateral_slip_m_per_rad=0.0)
    rel, rel_off, disc_log, disc_true = [], [], [], []
    for seed in range(4):
        for faults, out in (({}, rel), (off, rel_off)):
            sc = make_scene("turning_static", seed, **faults)
            w = np.gradient(sc.true_poses[:, 2]) / 0.1
            turn = np.maximum(np.abs(w[5:]), np.abs(w[:-5])) > 0.3
            err = (sc.log.laser_poses[5:, 2] - sc.log.laser_poses[:-5, 2]) - (sc.true_poses[5:, 2] - sc.true_poses[:-5, 2])
            out += list(np.abs(err[turn]))
            if not faults:
                for k in np.nonzero(turn)[0]:
                    t = _projective(sc, sc.true_poses, k, k + 5)
                    seen = np.isfinite(t) & (t < 0.3)
                    if seen.sum() >= 5:
                        disc_true.append(np.median(t[seen]))
                        disc_log.append(np.nanmedian(_projective(sc, sc.log.laser_poses, k, k + 5)[seen]))
    # measured (seeds 0-3): 1.54 deg vs 0.51 deg; true poses 0.013 m, 98 % of pairs < 0.05 m;
    # log poses 0.041 m, 36 % of pairs > 0.2 m
    assert np.degrees(np.median(rel)) > 1.2 and np.median(rel) > 2 * np.median(rel_off)
    assert np.median(disc_true) < 0.03 and np.mean(np.array(disc_true) < 0.05) > 0.95
    assert np.nanmean(np.array(disc_log) > 0.2) > 0.25 and np.nanmedian(disc_log) > 2 * np.median(disc_true)


def _projective(sc, poses, k, j):
    """|range of scan k's 5-10 m returns seen from pose j - scan j's range in that direction|."""
    log = sc.log
    r = log.ranges_m[k].astype(float)
    a = poses[k, 2] + log.beam_angles_rad
    q = poses[k, :2] + np.stack([r * np.cos(a), r * np.sin(a)], 1) - poses[j, :2]
    phi = np.angle(np.exp(1j * (np.arctan2(q[:, 1], q[:, 0]) - poses[j, 2])))
    ang = log.beam_angles_rad
    i = np.clip(np.searchsorted(ang, phi) - 1, 0, len(ang) - 2)
    f = (phi - ang[i]) / (ang[i + 1] - ang[i])
    use = log.valid[k] & (r > 5) & (r < 10) & (phi > ang[0]) & (phi < ang[-1]) & log.valid[j, i] & log.valid[j, i + 1]
    out = np.full(len(r), np.nan)
    rj = (1 - f) * log.ranges_m[j, i] + f * log.ranges_m[j, i + 1]
    out[use] = np.abs(np.hypot(q[use, 0], q[use, 1]) - rj[use])
    return out


# ------------------------------------------------------------------------------ the families


def test_new_families_are_deterministic_and_their_geometry_follows_the_seed():
    for name in NEW:
        a, b = make_scene(name, 5, n_scans=15), make_scene(name, 5, n_scans=15)
        for x, y in ((a.log.ranges_m, b.log.ranges_m), (a.truth, b.truth), (a.true_poses, b.true_poses),
                     (a.log.laser_poses, b.log.laser_poses), (a.log.stamps, b.log.stamps)):
            np.testing.assert_array_equal(x, y)
        assert np.array_equal(a.log.valid, a.truth >= 0)
        assert ((a.truth == 1).sum() == 0) == name.endswith("_static"), name

    def walls(b):
        return {tuple(np.round(s, 3)) for s in b.segments}

    for layout, fam in ((ROOMS_LAYOUT, 7), (TURNING_LAYOUT, 9), (FURNISHED_LAYOUT, 10)):
        sets = [walls(random_building(_stream(s, fam, 0), layout)) for s in range(4)]
        assert all(sets[i] != sets[j] for i in range(4) for j in range(i))
        assert walls(random_building(_stream(1, fam, 0), layout)) == sets[1]
    halls = [random_hall(_stream(s, 8, 0), RouteKnobs(), 10.0, 2, speed_mps=1.0, stop_go_p=0.3)[0] for s in range(3)]
    assert not np.array_equal(halls[0], halls[1]) and not np.array_equal(halls[1], halls[2])


def test_static_variants_share_the_world_and_the_route():
    for name in ("rooms", "turning", "furnished"):
        full, empty = make_scene(name, 4, n_scans=40), make_scene(f"{name}_static", 4, n_scans=40)
        np.testing.assert_array_equal(full.true_poses, empty.true_poses)
        np.testing.assert_array_equal(full.log.laser_poses, empty.log.laser_poses)
        np.testing.assert_array_equal(full.log.beam_angles_rad, empty.log.beam_angles_rad)
        same = (full.truth == 0) & (empty.truth == 0)
        assert np.mean(full.log.ranges_m[same] == empty.log.ranges_m[same]) > 0.99


def test_the_robot_turns_and_the_hall_walls_are_far():
    for seed in range(3):
        sc = make_scene("rooms", seed, n_scans=150, sensor="default")
        assert np.degrees(np.abs(np.diff(sc.true_poses[:, 2])).sum()) > 80
    segs, *_, traj, _ = random_hall(_stream(0, 8, 0), RouteKnobs(), 30.0, 2, speed_mps=1.0, stop_go_p=0.3)
    d = point_segment_distance(traj.poses[::20, :2], segs).min(axis=1)
    assert d.min() > 15.0


@pytest.mark.parametrize("kind", ["rooms", "turning", "hall", "furnished"])
def test_people_keep_out_of_walls_furniture_and_the_robot(kind):
    t = np.arange(0.0, 30.0, 0.05)
    for seed in range(4):
        if kind == "hall":
            segs, pillars, boxes, traj, people = random_hall(_stream(seed, 8, 0), RouteKnobs(p_in_place=0.8), 31.0, 5,
                                                             speed_mps=1.1, stop_go_p=0.3)
        else:
            fam, layout = {"rooms": (7, ROOMS_LAYOUT), "turning": (9, TURNING_LAYOUT),
                           "furnished": (10, FURNISHED_LAYOUT)}[kind]
            b = random_building(_stream(seed, fam, 0), layout)
            traj, entered = robot_route(b, _stream(seed, fam, 1), RouteKnobs(), 31.0)
            people = walkers(b, _stream(seed, fam, 2), 6, traj, entered)
            segs, pillars, boxes = b.segments, b.pillars, b.boxes
            assert b.is_free(traj.at(t)[:, :2]).all()  # the robot drives in free space
            if len(pillars):  # ... and clear of pillars and furniture legs (the laser is at its centre)
                robot = traj.at(t)[:, :2]
                assert (np.linalg.norm(robot[:, None] - pillars[None, :, :2], axis=-1) - pillars[:, 2]).min() > 0.25
            if len(boxes):
                assert point_box_distance(traj.at(t)[:, :2], boxes).min() > 0.25
        assert len(people) >= 4
        legs, *_ = _mover_states(people, t)
        flat = legs.reshape(-1, 2)
        assert point_segment_distance(flat, segs).min() > LEG_RADIUS_M  # no leg cuts into a wall
        if len(pillars):
            assert (np.linalg.norm(flat[:, None] - pillars[None, :, :2], axis=-1) - pillars[:, 2]).min() > LEG_RADIUS_M
        if len(boxes):
            assert point_box_distance(flat, boxes).min() > LEG_RADIUS_M
        centres = legs.reshape(len(t), -1, 2, 2).mean(axis=2)
        gap = 0.6 if kind == "hall" else 0.45  # legs at least 0.26 m from the laser
        assert np.linalg.norm(centres - traj.at(t)[:, None, :2], axis=-1).min() >= gap  # never inside the robot


def test_people_are_labelled_dynamic_exactly_while_they_move():
    """A rooms scene recast person by person: a beam is 1 iff its nearest surface is a leg of a
    person walking at that instant (people stop and go)."""
    from dynslam_jax.sim import scenes as sc_mod

    captured = {}
    orig = sc_mod.simulate

    def spy(world, movers, path, **kw):
        captured.update(world=world, movers=movers, path=path)
        return orig(world, movers, path, **kw)

    sc_mod.simulate = spy
    try:
        sc = sc_mod.make_scene("rooms", 6, n_scans=60, sensor="default", dropout=0.0, stop_go_p=0.6, min_people=5)
    finally:
        sc_mod.simulate = orig
    world, movers, traj = captured["world"], captured["movers"], captured["path"]
    t = np.arange(60) * 0.2
    poses = traj.at(t)
    ang = poses[:, 2:3] + sc.log.beam_angles_rad[None, :]
    o = np.broadcast_to(poses[:, None, :2], ang.shape + (2,))
    d = np.stack([np.cos(ang), np.sin(ang)], -1)
    d_static = cast_segments(o.reshape(-1, 2), d.reshape(-1, 2), world.segments).reshape(ang.shape)
    d_static = np.minimum(d_static, cast_circles(o, d, world.pillars[:, :2], world.pillars[:, 2])[0])
    d_static = np.minimum(d_static, cast_boxes(o, d, world.boxes[:, :2], world.boxes[:, 2], world.boxes[:, 3:5])[0])
    nearest_person = np.full(ang.shape, np.inf)
    label = np.zeros(ang.shape, bool)
    seen_moving = seen_standing = 0
    for m in movers:
        legs, _, _, _, _, _, moving = _mover_states([m], t)
        dist = cast_circles(o, d, legs, np.full(2, LEG_RADIUS_M))[0]
        closer = dist < nearest_person
        nearest_person = np.where(closer, dist, nearest_person)
        label = np.where(closer, moving[:, :1], label)
        visible = (dist < d_static).any(axis=1)
        seen_moving += int((visible & moving[:, 0]).sum())
        seen_standing += int((visible & ~moving[:, 0]).sum())
    on_person = (nearest_person < d_static) & (nearest_person < 30.0)
    expected = np.where(on_person, label, False)
    hit = sc.truth >= 0
    np.testing.assert_array_equal(sc.truth[hit] == 1, expected[hit])
    assert seen_moving > 0 and seen_standing > 0  # both walking and standing people were seen
    assert (sc.truth == 1).sum() > 0


def test_culled_wall_casting_matches_brute_force():
    b = random_building(np.random.default_rng(4))
    rng = np.random.default_rng(0)
    lo, hi = b.segments[:, :2].min(0), b.segments[:, :2].max(0)
    pts = rng.uniform(lo, hi, (400, 2))
    pts = pts[b.is_free(pts)][:20]
    n, nb = len(pts), 1080
    ang = rng.uniform(-np.pi, np.pi, n)[:, None] + np.linspace(-2.35, 2.35, nb)[None]
    origins = pts[:, None, :] + np.linspace(0.0, 0.05, nb)[None, :, None]  # skewed: origins move along a scan
    dirs = np.stack([np.cos(ang), np.sin(ang)], -1)
    ref = cast_segments(origins.reshape(-1, 2), dirs.reshape(-1, 2), b.segments).reshape(n, nb)
    for max_range in (8.0, 30.0):
        got = _cast_walls(b.segments, origins, dirs, max_range)
        near = ref < max_range
        np.testing.assert_array_equal(got[near], ref[near])
        assert np.all(got[~near] >= max_range)


def test_scenes_write_a_log_or_an_mcap_by_their_sensor(tmp_path):
    narrow = make_scene("turning", 1, n_scans=12)
    wide = make_scene("rooms", 2, n_scans=12, fov_deg=270.0, n_beams=270)
    assert log_suffix(narrow.log) == ".log" and log_suffix(wide.log) == ".mcap"
    for sc, stem in ((narrow, "narrow"), (wide, "wide")):
        paths = write_scene(sc, tmp_path, stem, {"scene": stem})
        log = read_log(paths["log"])
        np.testing.assert_allclose(log.beam_angles_rad, sc.log.beam_angles_rad, atol=1e-6)  # MCAP: float32 angles
        np.testing.assert_array_equal(log.valid, sc.log.valid)
        np.testing.assert_allclose(log.ranges_m[log.valid], sc.log.ranges_m[sc.log.valid], atol=1e-5)
        np.testing.assert_allclose(log.stamps, sc.log.stamps, atol=1e-6)
        dth = np.angle(np.exp(1j * (log.laser_poses[:, 2] - sc.log.laser_poses[:, 2])))
        assert np.abs(dth).max() < 1e-6 and np.abs(log.laser_poses[:, :2] - sc.log.laser_poses[:, :2]).max() < 1e-6
        np.testing.assert_array_equal(read_labels(paths["truth"]).labels, sc.truth)
    assert paths["log"].suffix == ".mcap"


# ------------------------------------------------------------------------------ clutter: legs, mixed pixels


def _wall_and_post(mixed_pixel_p: float, movers=(), n_scans: int = 40):
    """A wall 6 m ahead and a box 3 m ahead covering some of the beams; the robot creeps along."""
    world = World(np.array([[6.0, -20.0, 6.0, 20.0]]), boxes=np.array([[3.0, 0.0, 0.0, 0.2, 0.6]]))
    sensor = Sensor(n_beams=181, range_noise_m=0.0, range_noise_per_m=0.0, dropout=0.0, dt_s=0.1,
                    mixed_pixel_p=mixed_pixel_p)
    return simulate(world, list(movers), np.array([[0.0, -1.0], [0.0, 1.0]]), robot_speed_mps=0.2,
                    n_scans=n_scans, seed=3, sensor=sensor, odom=QUIET)


def test_mixed_pixels_lie_between_the_surfaces_of_a_depth_jump_and_only_there():
    clean, mixed = _wall_and_post(0.0), _wall_and_post(1.0)
    np.testing.assert_array_equal(clean.log.valid, mixed.log.valid)
    r0, r1 = clean.log.ranges_m.astype(np.float64), mixed.log.ranges_m.astype(np.float64)
    jump = np.zeros_like(clean.log.valid)  # beams whose true neighbour lies on the other surface
    big = np.abs(np.diff(r0, axis=1)) > 0.15
    jump[:, 1:] |= big
    jump[:, :-1] |= big
    changed = np.abs(r1 - r0) > 1e-6
    assert changed.any() and np.array_equal(changed & ~jump, np.zeros_like(changed))  # nowhere else
    assert changed[jump].mean() > 0.95  # p = 1: (nearly) every jump beam (u = 0 leaves one as it was)
    lo = np.minimum(r0[:, :-1], r0[:, 1:])
    hi = np.maximum(r0[:, :-1], r0[:, 1:])
    k, i = np.nonzero(changed[:, 1:-1])
    i = i + 1
    between = ((r1[k, i] >= lo[k, i - 1] - 1e-6) & (r1[k, i] <= hi[k, i - 1] + 1e-6)) | (
        (r1[k, i] >= lo[k, i] - 1e-6) & (r1[k, i] <= hi[k, i] + 1e-6))
    assert between.all()  # in the gap between the two surfaces, never beyond them
    np.testing.assert_array_equal(mixed.truth[mixed.log.valid], 0)  # static surfaces: static mixed pixels
    r_clean = _wall_and_post(0.0, n_scans=200).log.ranges_m.astype(np.float64)
    r_some = _wall_and_post(0.3, n_scans=200).log.ranges_m.astype(np.float64)
    jump = np.zeros(r_clean.shape, bool)
    big = np.abs(np.diff(r_clean, axis=1)) > 0.15
    jump[:, 1:] |= big
    jump[:, :-1] |= big
    share = (np.abs(r_some - r_clean) > 1e-6)[jump].mean()
    assert 0.2 < share < 0.4, share  # about mixed_pixel_p of the jump beams
    with pytest.raises(ConfigError):
        _wall_and_post(1.5)


def test_a_mixed_pixel_next_to_a_walking_person_is_dynamic():
    person = Mover("person", np.array([[2.0, -3.0], [2.0, 3.0]]), 1.0)
    mixed, clean = _wall_and_post(1.0, [person]), _wall_and_post(0.0, [person])
    on_person = clean.truth == 1
    r = clean.log.ranges_m.astype(np.float64)
    big = np.abs(np.diff(r, axis=1)) > 0.15  # a jump between beams i and i + 1
    # static beams whose only jump is to a person beam: the surface they are mixed with is the person's
    only = np.zeros_like(on_person)
    only[:, 1:-1] = (big[:, :-1] & on_person[:, :-2] & ~big[:, 1:]) | (big[:, 1:] & on_person[:, 2:] & ~big[:, :-1])
    changed = np.abs(mixed.log.ranges_m - clean.log.ranges_m) > 1e-6
    beside = changed & only & (clean.truth == 0)
    assert beside.any() and (mixed.truth[beside] == 1).all()
    assert (mixed.truth[on_person] == 1).all()


def test_furnished_rooms_hold_tables_and_chairs_on_thin_legs():
    for seed in range(3):
        b = random_building(_stream(seed, 10, 0), FURNISHED_LAYOUT)
        legs = b.pillars[b.pillars[:, 2] < 0.03]
        assert len(legs) >= 8, seed  # at least two pieces of furniture on legs
        # legs come in fours, the corners of a rectangle: each has a partner leg 0.3-1.8 m away
        d = np.linalg.norm(legs[:, None, :2] - legs[None, :, :2], axis=-1)
        np.fill_diagonal(d, np.inf)
        assert (d.min(axis=1) < 1.8).all()
    plain = random_building(_stream(0, 7, 0), ROOMS_LAYOUT)
    assert not (plain.pillars[:, 2] < 0.03).any()  # the other families keep their solid furniture
    sc = make_scene("furnished_static", 1, n_scans=60, mixed_pixel_p=0.0)
    assert sc.log.valid.any()

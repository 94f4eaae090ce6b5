"""Map labels: what is not a permanent part of the world, from the whole log, through the energy.

The simulator's map truth, the map poses and long-horizon companions (horizon.py), the
time-ordered long-horizon evidence and the map energy (core/permanence.py), and the map pass of
classify_log; each term of the map energy is removed once and the labels must get worse.
"""


import jax.numpy as jnp
import numpy as np
import pytest

from dynslam_jax import Params, classify_log
from dynslam_jax.core.permanence import MapMatches, long_evidence, map_energy_terms, map_matches, sightings, surface_tangents
from dynslam_jax.core.windows import relative_poses
from dynslam_jax.horizon import keyframes, long_companions, map_poses, with_poses
from dynslam_jax.metrics import score
from dynslam_jax.poses import prepare_log
from dynslam_jax.sim import Mover, World, make_scene, simulate
from dynslam_jax.sim.raycast import box_segments
from dynslam_jax.solvers import solve_couplings

ROOM = np.array(box_segments(-2.0, -4.0, 14.0, 4.0), float)


def _drive(n_scans=200, dt=0.2):
    """A robot driving along the room and back (two passes)."""
    from dynslam_jax.sim.trajectory import drive

    pts = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]])
    return drive(pts, speed_mps=0.5, in_place=np.array([False, True, False]), turn_rates_rad_s=np.full(3, 1.0),
                 duration_s=n_scans * dt + 1.0)


# ------------------------------------------------------------------------------ the simulator's map truth


def test_map_truth_marks_movers_that_move_at_some_time_and_fixtures_there_for_part_of_the_log():
    """A person who stands for the first half and then walks off is static in the instantaneous
    truth while standing, and not permanent in the map truth throughout; a box removed half-way is
    not permanent; a box there the whole log, and a 'mover' that never moves, are permanent."""
    n, dt = 120, 0.2
    stander = Mover("person", np.array([[4.0, 2.0], [4.0, -3.5]]), 1.0, schedule_s=(12.0, 17.0), schedule_m=(0.0, 5.0))
    statue = Mover("person", np.array([[8.0, -2.5], [8.0, 2.5]]), 0.0)  # speed 0: never moves
    world = World(ROOM, boxes=np.array([[11.0, 3.2, 0.0, 0.5, 0.3]]),
                  fixtures=np.array([[6.0, -3.2, 0.0, 0.5, 0.3], [11.0, -3.2, 0.0, 0.5, 0.3]]),
                  fixture_times=np.array([[-np.inf, 12.0], [-np.inf, np.inf]]))
    sc = simulate(world, [stander, statue], np.array([[0.0, 0.0], [1.0, 0.0]]), robot_speed_mps=0.05, n_scans=n,
                  seed=1)
    pts = _true_endpoints(sc)
    on = lambda x, y, r=0.35: (np.hypot(pts[..., 0] - x, pts[..., 1] - y) < r) & (sc.truth >= 0)  # noqa: E731
    standing = on(4.0, 2.0) & (np.arange(n) * dt < 11.0)[:, None]
    assert standing.sum() > 20
    assert (sc.truth[standing] == 0).all() and (sc.map_truth[standing] == 1).all()
    removed = on(6.0, -3.2, 0.6) & (np.arange(n) * dt < 11.0)[:, None]
    assert removed.sum() > 20 and (sc.map_truth[removed] == 1).all() and (sc.truth[removed] == 0).all()
    for x, y in ((8.0, -2.5), (11.0, 3.2), (11.0, -3.2)):  # the statue, a box, a fixture there always
        sel = on(x, y, 0.6)
        assert sel.sum() > 20 and (sc.map_truth[sel] == 0).all(), (x, y)
    # everything moving now is not permanent either
    assert (sc.map_truth[sc.truth == 1] == 1).all()


def _true_endpoints(sc):
    ang = sc.true_poses[:, 2:3] + sc.log.beam_angles_rad[None]
    r = np.where(sc.log.valid, sc.log.ranges_m, np.nan)
    return np.stack([sc.true_poses[:, 0:1] + r * np.cos(ang), sc.true_poses[:, 1:2] + r * np.sin(ang)], axis=-1)


def test_a_timetable_reverses_without_turning_round():
    car = Mover("car", np.array([[0.0, 0.0], [10.0, 0.0]]), 1.0, schedule_s=(0.0, 5.0, 8.0), schedule_m=(0.0, 5.0, 2.0))
    from dynslam_jax.sim.world import _mover_states

    t = np.array([1.0, 4.0, 6.0, 7.0, 9.0])
    s, moving = car.arc_at(t)
    np.testing.assert_allclose(s, [1.0, 4.0, 4.0, 3.0, 2.0])
    assert moving.tolist() == [True, True, True, True, False]
    _, _, xy, heading, *_ = _mover_states([car], t)
    np.testing.assert_allclose(heading[:, 0], 0.0, atol=1e-9)  # reversing keeps the heading
    np.testing.assert_allclose(xy[:, 0, 0], s)


@pytest.mark.parametrize("seed", [1, 2])
def test_revisit_changes_are_seen_in_both_visits_and_the_static_variant_is_the_same_world(seed):
    sc, st = make_scene("revisit", seed), make_scene("revisit_static", seed)
    assert sc.log.ranges_m.shape == st.log.ranges_m.shape
    np.testing.assert_array_equal(sc.true_poses, st.true_poses)
    assert (st.map_truth[st.map_truth >= 0] == 0).all()
    # the two truths part: beams not moving now but not permanent, in the first and in the second half
    part = (sc.map_truth == 1) & (sc.truth == 0)
    half = sc.log.n_scans // 2
    assert part[:half].sum() > 50 and part[half:].sum() > 50


# ------------------------------------------------------------------------------ map poses and companions


def _pair_errors(poses, true_poses, ref, nbr):
    e = relative_poses(poses, ref, nbr[:, None])[:, 0] - relative_poses(true_poses, ref, nbr[:, None])[:, 0]
    return np.hypot(e[:, 0], e[:, 1]), np.abs(np.angle(np.exp(1j * e[:, 2])))


def test_map_poses_agree_across_revisits_better_than_the_chained_poses():
    """On the revisit scenes the scan-to-scan poses drift between the two visits; the keyframe
    pose graph brings the scans a map label compares back together (replacing map_poses by the
    chain fails this)."""
    params = Params()
    for seed in (1, 3):
        sc = make_scene("revisit_static", seed)
        log = prepare_log(sc.log, params)
        mp = map_poses(log, params)
        comp = long_companions(with_poses(log, mp.poses), mp.poses, params)
        ref = np.repeat(np.arange(log.n_scans), comp.shape[1])
        nbr = comp.ravel()
        ref, nbr = ref[nbr >= 0], nbr[nbr >= 0]
        pos_chain, rot_chain = _pair_errors(log.laser_poses, sc.true_poses, ref, nbr)
        pos_map, rot_map = _pair_errors(mp.poses, sc.true_poses, ref, nbr)
        assert np.median(pos_map) < 0.6 * np.median(pos_chain), seed
        assert np.quantile(pos_map, 0.9) < 0.5 * np.quantile(pos_chain, 0.9), seed
        assert np.median(rot_map) < 0.7 * np.median(rot_chain), seed
        assert len(mp.edges) > len(mp.keyframes)  # alignments beyond the consecutive keyframes


def test_long_companions_are_in_time_order_spread_over_both_visits():
    params = Params()
    sc = make_scene("revisit_static", 1)
    log = prepare_log(sc.log, params)
    comp = long_companions(log, log.laser_poses, params)
    assert comp.shape == (log.n_scans, params.map_companions)
    t = np.where(comp >= 0, log.stamps[np.maximum(comp, 0)], np.inf)
    assert (np.diff(t, axis=1) >= 0).all()  # time order, the missing ones last
    assert not (comp == np.arange(log.n_scans)[:, None]).any()  # never itself
    half = log.stamps[log.n_scans // 2]
    early = (t < half).any(axis=1)
    late = (np.isfinite(t) & (t > half)).any(axis=1)
    assert (early & late).mean() > 0.8  # most scans compared with both visits


def test_keyframes_by_travel_turn_and_time():
    poses = np.zeros((50, 3))
    poses[:, 0] = np.linspace(0, 4.9, 50)  # 0.1 m a scan
    stamps = np.arange(50.0)
    kf = keyframes(poses, stamps, step_m=0.5, step_rad=1.0, step_s=np.inf)
    np.testing.assert_array_equal(kf[:4], [0, 5, 10, 15])
    assert kf[-1] == 49
    still = keyframes(np.zeros((50, 3)), stamps, step_m=0.5, step_rad=1.0, step_s=10.0)
    np.testing.assert_array_equal(still, [0, 10, 20, 30, 40, 49])


# ------------------------------------------------------------------------------ the long-horizon evidence


def _matches(through, hit):
    """MapMatches whose sightings are ``through`` and ``hit`` (M, n) 0/1 (map_through 3, delta 0.05 m)."""
    through, hit = np.asarray(through, bool), np.asarray(hit, bool)
    far = np.float32(1e3)
    dist = np.where(hit, 0.0, far).astype(np.float32)
    point_dist = np.where(through, far, 0.0).astype(np.float32)
    beyond = np.where(through, far, -1.0).astype(np.float32)
    observed = through | hit
    m, n = through.shape
    return MapMatches(jnp.asarray(dist), jnp.asarray(point_dist), jnp.asarray(beyond), jnp.asarray(observed),
                      jnp.ones((m, n), jnp.float32), jnp.zeros((m,), jnp.float32), jnp.ones((m, n), jnp.float32),
                      jnp.zeros((n, 2), jnp.float32))


def _num(**changes):
    return Params(map_delta0_m=0.05, map_delta_per_range=0.0, map_delta_per_turn=0.0, map_through=3.0,
                  map_hit_weight=1.0, **changes).numeric()


def test_evidence_counts_the_throughs_outside_the_stretch_that_explains_the_hits():
    H, T, _ = 1, 2, 0
    cols = [
        [H] * 10,  # a wall: hit throughout -> 0
        [T, T, T, H, H, H, H, T, T, T],  # a stay: three before, three after -> 6
        [H, H, H, H, H, T, T, T, T, T],  # removed half-way -> 5
        [H, T, H, H, T, H, H, T, H, H],  # a thin leg: throughs scattered among the hits -> 0
        [T, H, H, H, H, H, H, H, H, H],  # one stray through at the start -> 1
        [_] * 10,  # never observed -> 0
    ]
    code = np.array(cols).T  # (M, n)
    e = np.asarray(long_evidence(_matches(code == T, code == H), _num()))
    np.testing.assert_allclose(e, [0, 6, 5, 0, 1, 0])


def test_a_ray_along_the_surface_does_not_see_through_it():
    """A companion whose ray meets the endpoint's surface edge-on passes beside it within the
    poses' error: not a through (with map_min_incidence_rad 0, it is)."""
    m = _matches(np.ones((1, 1), bool), np.zeros((1, 1), bool))
    grazing = m._replace(facing=jnp.full((1, 1), 0.05, jnp.float32))
    assert float(sightings(grazing, _num())[0][0, 0]) == 0.0
    assert float(sightings(grazing, _num(map_min_incidence_rad=0.0))[0][0, 0]) == 1.0
    assert float(sightings(m, _num())[0][0, 0]) == 1.0


def test_a_thin_post_whose_return_moved_between_beams_is_not_seen_through():
    """A post 3 m ahead (one return) in front of a wall 6 m ahead; a companion from the same place
    sees the post three beams over (the poses' error at 0.5 degree beams): the beams at the post's
    bearing reach the wall, but the post is 8 cm away, within the margin: a hit, not a through
    (judged by the two beams either side and the next one out alone, it would be a through).
    The same companion with no post at all sees through it."""
    angles = np.radians(np.arange(-90.0, 90.25, 0.5)).astype(np.float32)
    n, b = angles.size, 180  # beam b looks straight ahead
    wall = (6.0 / np.cos(np.clip(angles, -1.3, 1.3))).astype(np.float32)
    ref = wall.copy()
    ref[b] = 3.0
    moved, gone = wall.copy(), wall.copy()
    moved[b + 3] = 3.0
    num = _num()
    valid = np.ones(n, bool)

    def seen(companion):
        m = map_matches(jnp.asarray(ref), jnp.asarray(valid), jnp.asarray(companion[None]), jnp.asarray(valid[None]),
                        jnp.zeros((1, 3), jnp.float32), jnp.ones((1,), bool), jnp.asarray(angles), 20.0, num,
                        search_beams=3)
        through, hit = sightings(m, num)
        return float(through[0, b]), float(hit[0, b])

    assert seen(moved) == (0.0, 1.0)
    assert seen(gone) == (1.0, 0.0)


def test_surface_tangents_follow_a_noisy_wall_not_the_noise():
    rng = np.random.default_rng(0)
    ang = np.linspace(-0.3, 0.3, 200)  # dense beams on a wall 1.2 m ahead: millimetres apart
    r = 1.2 / np.cos(ang) + rng.normal(0, 0.013, ang.shape)
    q = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1).astype(np.float32)
    t = np.asarray(surface_tangents(jnp.asarray(q), jnp.ones(200, bool)))
    # the wall runs along y: the tangent is (0, +-1) within a few degrees (from the neighbours
    # alone it points anywhere: the noise is four times the beams' spacing)
    err = np.degrees(np.arcsin(np.abs(t[24:-24, 0])))
    assert np.quantile(err, 0.95) < 8, np.quantile(err, 0.95)


# ------------------------------------------------------------------------------ the map energy's terms


def _solve_map(evidence, motion, points, num):
    valid = jnp.ones(evidence.shape, bool)
    terms = map_energy_terms(jnp.asarray(points), valid, jnp.asarray(evidence), jnp.asarray(motion), num, span=2)
    x0 = (terms.h < 0).astype(jnp.int8)
    res = solve_couplings(terms.J, valid, x0, jnp.ones(evidence.shape), None, method="seeded", max_iter=10,
                          h=terms.h, staticness=-terms.h)
    return np.asarray(res.labels)


def test_coherence_carries_a_standing_persons_label_over_its_unseen_beams():
    """Beams 10-19 are one surface (a standing person); 12-17 lack long-horizon evidence (no
    other time saw through them), their neighbours have it. With the coherence they join; with
    map_smooth_weight 0 they do not."""
    n = 30
    points = np.stack([np.full(n, 3.0), np.arange(n) * 0.02], axis=1).astype(np.float32)
    points[10:20, 0] = 2.0  # the person, in front of the wall
    evidence = np.zeros(n, np.float32)
    evidence[[10, 11, 18, 19]] = 4.0
    num = Params(map_threshold=0.5, map_smooth_weight=1.0, smooth_radius_m=0.1, smooth_per_range=0.0).numeric()
    with_coherence = _solve_map(evidence, np.zeros(n), points, num)
    assert with_coherence[10:20].all() and not with_coherence[:10].any() and not with_coherence[20:].any()
    without = _solve_map(evidence, np.zeros(n), points, num._replace(map_smooth_weight=np.float32(0.0)))
    assert not without[12:18].any()


def test_the_motion_field_makes_a_moving_beam_not_permanent():
    n = 10
    points = np.stack([np.full(n, 3.0), np.arange(n) * 0.5], axis=1).astype(np.float32)  # no neighbours
    motion = np.zeros(n, np.float32)
    motion[3] = 1.0
    num = Params(map_threshold=0.5, map_motion_weight=2.0).numeric()
    assert _solve_map(np.zeros(n, np.float32), motion, points, num).tolist() == [0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
    assert not _solve_map(np.zeros(n, np.float32), motion, points, num._replace(map_motion_weight=np.float32(0))).any()


@pytest.fixture(scope="module")
def revisit_scene():
    return make_scene("revisit", 3, n_scans=240)


def test_the_map_labels_find_what_the_window_labels_cannot(revisit_scene):
    """On a revisit scene the window labels miss what stood still (furniture moved, doors, people
    who stood); the map labels find it and keep the permanent beams."""
    sc = revisit_scene
    res = classify_log(sc.log, Params())
    window = score(sc.map_truth, res.labels)
    maps = score(sc.map_truth, res.map_labels)
    assert window.da < 0.55 < 0.8 < maps.da, (window.da, maps.da)
    assert maps.sa > 0.99
    assert ((res.map_labels == -1) == (res.labels == -1)).all()
    assert (res.map_labels[res.labels == 1] == 1).mean() > 0.95  # moving now is not permanent
    # the instantaneous labels are the map pass's input, not changed by it
    np.testing.assert_array_equal(res.labels, classify_log(sc.log, Params(map_labels=False)).labels)


def test_removing_the_long_horizon_field_loses_what_stood_still(revisit_scene):
    sc = revisit_scene
    base = score(sc.map_truth, classify_log(sc.log, Params()).map_labels)
    ablated = score(sc.map_truth, classify_log(sc.log, Params(map_field_cap=1e-4, map_threshold=1.0)).map_labels)
    assert ablated.da < base.da - 0.1, (base, ablated)


def test_removing_the_motion_field_loses_movers_other_times_do_not_see_through():
    """People walking in and out of offices: other times of the log often do not look where they
    walked (a room seen through its door only from in front of it); the window sees them move."""
    sc = make_scene("office", 2)
    base = score(sc.map_truth, classify_log(sc.log, Params()).map_labels)
    ablated = score(sc.map_truth, classify_log(sc.log, Params(map_motion_weight=0.0)).map_labels)
    assert base.da > 0.95 and ablated.da < base.da - 0.05, (base, ablated)


def test_no_map_labels_when_turned_off_and_none_in_the_output(tmp_path):
    sc = make_scene("corridor", 1, n_scans=40)
    res = classify_log(sc.log, Params(map_labels=False))
    assert res.map_labels is None
    from dynslam_jax.io import read_labels, write_labels

    write_labels(tmp_path / "a.npz", res.labels, sc.log.stamps, "{}")
    assert read_labels(tmp_path / "a.npz").map_labels is None

"""The scan-aware (projective) association and the default classifier's accuracy."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from dynslam_jax import Params, classify
from dynslam_jax.core.projective import local_match, projective_features, to_companion
from dynslam_jax.core.windows import path_length, relative_poses
from dynslam_jax.io.text import beam_angles
from dynslam_jax.metrics import score
from dynslam_jax.sim import cast_circles, cast_segments, make_scene

from .reference import projective_reference
from .test_features import _moving_point_log


def _numpy_local_match(qc, ranges, valid, angles, K, edge_max, edge_per_range):
    """Brute force: for each point, the beams within K+1 of its bearing's beam, and the
    segments between consecutive ones that are short enough."""
    m = len(ranges)
    p = np.stack([ranges * np.cos(angles), ranges * np.sin(angles)], axis=1)
    step = (angles[-1] - angles[0]) / (m - 1)
    out = []
    for q in qc:
        b = int(np.clip(np.floor((np.arctan2(q[1], q[0]) - angles[0]) / step), 0, m - 1))
        cand = [j for j in range(b - K - 1, b + K + 2) if 0 <= j < m]
        best = np.inf
        for j in cand:
            if valid[j]:
                best = min(best, np.linalg.norm(q - p[j]))
            if j + 1 in cand and valid[j] and valid[j + 1]:
                e = p[j + 1] - p[j]
                longest = edge_max + edge_per_range * 0.5 * (ranges[j] + ranges[j + 1])
                if 0 < e @ e <= longest**2:
                    u = np.clip((q - p[j]) @ e / (e @ e), 0, 1)
                    best = min(best, np.linalg.norm(q - p[j] - u * e))
        out.append(best)
    return np.array(out)


def test_local_match_equals_brute_force():
    rng = np.random.default_rng(0)
    angles = beam_angles(90)
    ranges = (3.0 + np.cumsum(rng.normal(0, 0.2, 90))).clip(0.5, None).astype(np.float32)
    valid = rng.random(90) > 0.1
    q = rng.uniform([-4, -4], [6, 6], size=(200, 2)).astype(np.float32)
    pose = jnp.asarray([0.3, -0.2, 0.1], jnp.float32)
    qc = to_companion(jnp.asarray(q), pose)
    got = local_match(qc, jnp.ones(200, bool), jnp.asarray(ranges), jnp.asarray(valid), jnp.asarray(angles, jnp.float32),
                      search_beams=2, edge_max_m=0.5, occlusion_margin_m=0.2, edge_per_range=0.1)
    want = _numpy_local_match(np.asarray(qc, np.float64), ranges.astype(np.float64), valid, angles, 2, 0.5, 0.1)
    finite = np.isfinite(want)
    np.testing.assert_array_equal(np.isfinite(np.asarray(got.dist)), finite)
    np.testing.assert_allclose(np.asarray(got.dist)[finite], want[finite], rtol=1e-4, atol=1e-5)


def test_point_on_a_wall_between_beams_has_zero_line_distance():
    angles = beam_angles(180)
    # a wall x = 4: every beam with |angle| < 60 deg hits it
    ranges = np.where(np.abs(angles) < np.pi / 3, 4.0 / np.cos(angles), 0.0).astype(np.float32)
    valid = ranges > 0
    q = jnp.asarray([[4.0, 0.0123], [4.0, 1.234], [3.0, 0.5]], jnp.float32)  # on, on, 1 m off
    got = local_match(q, jnp.ones(3, bool), jnp.asarray(ranges), jnp.asarray(valid), jnp.asarray(angles, jnp.float32),
                      search_beams=3, edge_max_m=1.0, occlusion_margin_m=0.3)
    dist = np.asarray(got.dist)
    assert dist[0] < 1e-4 and dist[1] < 1e-4, dist
    assert dist[2] > 0.9, dist
    assert bool(got.is_line[0]) and bool(got.visible[0])
    # a point behind the wall is hidden by it
    hidden = local_match(jnp.asarray([[6.0, 0.0]], jnp.float32), jnp.ones(1, bool), jnp.asarray(ranges),
                         jnp.asarray(valid), jnp.asarray(angles, jnp.float32), search_beams=3, edge_max_m=1.0,
                         occlusion_margin_m=0.3)
    assert not bool(hidden.visible[0])


@pytest.mark.parametrize("noise_m", [0.0, 0.005])
def test_defaults_label_the_hand_made_mover_dynamic(noise_m):
    log, mover = _moving_point_log(n_scans=12, noise_m=noise_m)
    labels = classify(log, window=6)
    assert np.all(labels[:, :][mover] == 1)
    wall = log.valid & ~mover
    assert (labels[wall] == 0).mean() > 0.97


def test_defaults_reach_aa_09_on_a_small_generated_scene():
    scene = make_scene("office", seed=5, n_scans=60)
    s = score(scene.truth, classify(scene.log))
    assert s.aa >= 0.9, s
    empty = make_scene("corridor", seed=5, n_scans=60)
    assert score(empty.truth, classify(empty.log)).sa >= 0.98


def test_paper_preset_differs_from_defaults():
    p = Params.paper()
    assert (p.association, p.window_placement, p.static_group, p.unmatched) == ("nearest", "forward", "size", "dynamic")
    # the paper's numbers are pinned, whatever the defaults are tuned to
    assert (p.gate_radius_m, p.delta0_m, p.delta_per_m, p.sigma_min, p.init_threshold) == (1.0, 0.05, 0.01, 1e-3, 1.0)
    assert (p.field_weight, p.smooth_weight, p.pair_weight, p.pair_normalise) == (0.0, 0.0, 1.0, False)
    assert p.propensity_cap == float("inf") and p.pose_refinement == "odometry" and p.evidence == "mean"
    assert Params().association == "projective"


# ------------------------------------------------------------------------------ features vs the README


def _random_window(rng, n_beams=90, t=6):
    """A random room (walls, a few free segments), a robot moving through it and a blob moving
    past it: the reference scan (index t // 2 of the t + 1 scans) and its t companions, as
    core/windows.py gathers them (float32, companions' poses in the reference laser frame)."""
    from dynslam_jax.sim.raycast import box_segments

    w, h = rng.uniform(4, 12, 2)
    segs = box_segments(-w / 2, -h / 2, w / 2, h / 2)
    for _ in range(rng.integers(2, 6)):
        c, length, a = rng.uniform([-w / 2, -h / 2], [w / 2, h / 2]), rng.uniform(0.3, 2.0), rng.uniform(0, np.pi)
        segs.append((c[0], c[1], c[0] + length * np.cos(a), c[1] + length * np.sin(a)))
    segs = np.array(segs, float)
    poses = [np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi)])]
    for _ in range(t):
        step = [rng.uniform(0, 0.15), rng.normal(0, 0.02), rng.normal(0, 0.05)]
        poses.append(np.asarray(_compose(poses[-1], step)))
    poses = np.array(poses)
    k_ref = t // 2
    angles = beam_angles(n_beams)
    heading = poses[k_ref, 2] + rng.uniform(-1, 1)
    blob = poses[k_ref, :2] + rng.uniform(1.0, 3.0) * np.array([np.cos(heading), np.sin(heading)])
    velocity, radius = rng.normal(0, 0.25, 2), rng.uniform(0.15, 0.5)
    ranges = np.empty((t + 1, n_beams))
    for k in range(t + 1):
        dirs = np.stack([np.cos(poses[k, 2] + angles), np.sin(poses[k, 2] + angles)], axis=1)
        origins = np.repeat(poses[k, None, :2], n_beams, axis=0)
        hit_circle, _ = cast_circles(origins, dirs, (blob + (k - k_ref) * velocity)[None], np.array([radius]))
        ranges[k] = np.minimum(cast_segments(origins, dirs, segs), hit_circle) + rng.normal(0, 0.01, n_beams)
    valid = np.isfinite(ranges) & (ranges < 30) & (rng.random(ranges.shape) > 0.05)
    ranges = np.where(valid, ranges, 0.0).astype(np.float32)
    comp = [k for k in range(t + 1) if k != k_ref]
    rel = relative_poses(poses, np.array([k_ref]), np.array([comp]))[0].astype(np.float32)
    travelled = np.abs(path_length(poses)[comp] - path_length(poses)[k_ref]).astype(np.float32)
    return ranges[k_ref], valid[k_ref], ranges[comp], valid[comp], rel, travelled, angles.astype(np.float32)


def _compose(a, b):
    c, s = np.cos(a[2]), np.sin(a[2])
    return [a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]]


def _reference(window, params):
    return projective_reference(
        *window, search_beams=params.search_beams, gate=params.gate_radius_m, delta0=params.delta0_m,
        delta_per_m=params.delta_per_m, delta_per_range=params.delta_per_range, edge_max=params.edge_max_m,
        edge_per_range=params.edge_per_range, occlusion_margin=params.occlusion_margin_m,
        sigma_min=params.sigma_min, min_observed=params.min_observed)


@pytest.mark.parametrize("params", [
    Params(),
    Params(search_beams=2, edge_per_range=0.0, min_observed=2, delta_per_range=0.05, occlusion_margin_m=0.1,
           gate_radius_m=0.6, delta_per_m=0.2),
], ids=["defaults", "other"])
def test_projective_features_match_the_readme_reference_on_random_windows(params):
    """projective_features (the default path) against tests/reference.py's numpy version of
    the README's steps 3-4, on random rooms with a moving blob: players, which companions
    observe each player, its displacements, mean, size and propensities."""
    rng = np.random.default_rng(16)
    num = params.numeric()
    fn = jax.jit(lambda *a: projective_features(*a, num, search_beams=params.search_beams, align_iterations=0))
    seen = {"observed": 0, "unobserved": 0, "saturated": 0, "below_min_observed": 0}
    for _ in range(8):
        window = list(_random_window(rng))
        ref = _reference(window, params)
        got = fn(*(jnp.asarray(a) for a in window))
        player, observed = np.asarray(got.player), np.asarray(got.observed)
        np.testing.assert_array_equal(player, ref["player"])
        np.testing.assert_array_equal(observed, ref["observed"])
        np.testing.assert_allclose(np.asarray(got.d)[observed], ref["d"][observed], rtol=1e-4, atol=1e-4)
        np.testing.assert_array_equal(np.asarray(got.d)[:, ~player], 0.0)
        np.testing.assert_allclose(np.asarray(got.mean_d), ref["mean_d"], rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(np.asarray(got.sizes), ref["sizes"], rtol=1e-3, atol=1e-3)
        np.testing.assert_allclose(np.asarray(got.propensity), ref["propensity"], atol=1e-4)
        seen["observed"] += int(observed.sum())
        seen["unobserved"] += int((~observed & player[None, :]).sum())
        seen["saturated"] += int((observed & (ref["dist"] > params.gate_radius_m)).sum())
        seen["below_min_observed"] += int((window[1] & ~player).sum())
    # the windows exercise every branch: observed, hidden or out of view, gone (saturated)
    assert seen["observed"] > 2000 and seen["unobserved"] > 100 and seen["saturated"] > 50, seen
    if params.min_observed > 1:
        assert seen["below_min_observed"] > 0, seen


def test_occlusion_left_of_the_first_beam_is_judged_by_the_nearest_beam():
    """A point a third of a beam left of a companion's first beam, on the wall that beam 0
    sees; beam 1 sees something much nearer. The nearest beam in angle (0) shows nothing in
    front of the point, so the companion observes it."""
    angles = beam_angles(90).astype(np.float32)
    step = float(angles[1] - angles[0])
    ranges = np.full(90, 4.0, np.float32)
    ranges[1] = 1.0
    a = float(angles[0]) - step / 3
    q = jnp.asarray([[4.0 * np.cos(a), 4.0 * np.sin(a)]], jnp.float32)
    got = local_match(q, jnp.ones(1, bool), jnp.asarray(ranges), jnp.ones(90, bool), jnp.asarray(angles),
                      search_beams=3, edge_max_m=1.0, occlusion_margin_m=0.3)
    assert bool(got.visible[0])

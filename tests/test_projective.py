"""The scan-aware (projective) association and the default classifier's accuracy."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from dynslam_jax import Params, classify
from dynslam_jax.core.projective import local_match, to_companion
from dynslam_jax.io.text import beam_angles
from dynslam_jax.metrics import score
from dynslam_jax.sim import make_scene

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
    assert Params().association == "projective"

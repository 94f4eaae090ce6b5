"""The JAX features and pipeline against the numpy reference and against a plain loop."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from dynslam_jax import LaserLog, Params, classify, classify_log
from dynslam_jax.core.features import observed_median, point_features, window_features
from dynslam_jax.core.windows import gather_windows, window_indices
from dynslam_jax.io.text import beam_angles
from dynslam_jax.classifier import initial_labels
from dynslam_jax.sim import cast_circles, cast_segments

from .reference import icm_reference, orient, paper_couplings, window_reference

P0 = Params.paper()  # the numpy reference implements the paper's formulas


def _features_jax(log, refs, params=P0):
    ref, nbr = window_indices(log.n_scans, params.window)
    batch = gather_windows(log, ref[refs], nbr[refs])
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    fn = jax.jit(jax.vmap(window_features, in_axes=(0, 0, 0, 0, 0, 0, None, None)))
    return fn(*batch, angles, params.numeric()), nbr[refs]


@pytest.mark.parametrize("name, refs", [("robotdata1.log", [0, 350, 712]), ("run_1.log", [10, 600, 914])])
def test_features_match_numpy_reference(real_logs, name, refs):
    log = real_logs[name]
    feats, nbrs = _features_jax(log, np.array(refs))
    for w, k in enumerate(refs):
        player, d, sizes, P = window_reference(
            log, k, nbrs[w], gate=P0.gate_radius_m, delta0=P0.delta0_m, delta_per_m=P0.delta_per_m,
            sigma_min=P0.sigma_min,
        )
        got_player = np.asarray(feats.player[w])
        # float32 vs float64 may disagree only for a match within a hair of the gate
        assert (got_player != player).sum() <= 1
        both = got_player & player
        np.testing.assert_allclose(np.asarray(feats.d[w])[:, both], d[:, both], rtol=2e-4, atol=2e-4)
        np.testing.assert_allclose(np.asarray(feats.sizes[w])[both], sizes[both], rtol=2e-2, atol=1e-2)
        np.testing.assert_allclose(np.asarray(feats.propensity[w])[np.ix_(both, both)], P[np.ix_(both, both)], atol=2e-3)


def test_pipeline_labels_match_numpy_reference(real_logs):
    log = real_logs["robotdata1.log"].slice(0, 120)
    refs = [0, 40, 119]
    got = classify(log, P0)
    _, nbr = window_indices(log.n_scans, P0.window)
    for k in refs:
        player, d, sizes, P = window_reference(
            log, k, nbr[k], gate=P0.gate_radius_m, delta0=P0.delta0_m, delta_per_m=P0.delta_per_m,
            sigma_min=P0.sigma_min,
        )
        x0 = ((d.mean(axis=0) > P0.init_threshold) & player).astype(np.int8)
        x = orient(icm_reference(paper_couplings(P, sizes, player), player, x0, max_sweeps=P0.max_sweeps), player,
                   sizes)
        want = np.where(log.valid[k], np.where(player, x, 1), -1)
        assert (got[k] != want).sum() <= 2, f"scan {k}: {np.flatnonzero(got[k] != want)}"


def test_vmapped_batch_equals_loop_over_windows(real_logs):
    log = real_logs["run_1.log"].slice(0, 60)
    refs = np.arange(0, 60, 7)
    batched, _ = _features_jax(log, refs)
    ref, nbr = window_indices(log.n_scans, P0.window)
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    one = jax.jit(window_features)
    for w, k in enumerate(refs):
        b = gather_windows(log, ref[k : k + 1], nbr[k : k + 1])
        f = one(*(a[0] for a in b), angles, P0.numeric())
        np.testing.assert_array_equal(np.asarray(f.player), np.asarray(batched.player[w]))
        np.testing.assert_allclose(np.asarray(f.d), np.asarray(batched.d[w]), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(np.asarray(f.propensity), np.asarray(batched.propensity[w]), rtol=1e-6, atol=1e-6)
    # and the chunked pipeline gives the same labels whatever the chunk size
    a = classify(log, P0, chunk_windows=8)
    b = classify(log, P0, chunk_windows=64)
    np.testing.assert_array_equal(a, b)
    a = classify(log, chunk_windows=8)  # the defaults (projective association) too
    b = classify(log, chunk_windows=64)
    np.testing.assert_array_equal(a, b)


def _moving_point_log(n_scans=8, step_m=0.3, noise_m=0.0, seed=0):
    """A robot standing before a wall with a small object moving 30 cm per scan along it."""
    rng = np.random.default_rng(seed)
    angles = beam_angles(180)
    walls = np.array([[4.0, -6.0, 4.0, 6.0], [-1.0, 3.0, 4.0, 3.0], [-1.0, -3.0, 4.0, -3.0]])
    origin = np.zeros((180, 2))
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    ranges = np.empty((n_scans, 180), np.float32)
    mover = np.zeros((n_scans, 180), bool)
    for k in range(n_scans):
        dw = cast_segments(origin, dirs, walls)
        dc, _ = cast_circles(origin, dirs, np.array([[2.5, -1.0 + step_m * k]]), np.array([0.05]))
        ranges[k] = np.minimum(dw, dc) + rng.normal(0, noise_m, 180)
        mover[k] = dc < dw
    log = LaserLog(ranges, np.isfinite(ranges), angles, np.zeros((n_scans, 3)), np.arange(n_scans, dtype=float))
    return log, mover


@pytest.mark.parametrize("noise_m", [0.0, 0.005])
def test_hand_made_window_moving_point_is_dynamic(noise_m):
    log, mover = _moving_point_log(noise_m=noise_m)
    # gate wide enough that the mover is a player: the energy, not the policy, decides
    labels = classify(log, Params.paper(), window=5, gate_radius_m=3.0, unmatched="static")
    assert mover[0].sum() >= 1
    assert np.all(labels[0][mover[0]] == 1)
    wall = log.valid[0] & ~mover[0]
    assert np.all(labels[0][wall] == 0)


def test_point_features_3d_equal_2d_with_zero_height(real_logs):
    log = real_logs["robotdata1.log"]
    feats, nbrs = _features_jax(log, np.array([100]))
    ref, nbr = window_indices(log.n_scans, P0.window)
    b = gather_windows(log, ref[100:101], nbr[100:101])
    from dynslam_jax.core.features import endpoints

    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    q = endpoints(jnp.asarray(b.ranges_ref[0]), angles, jnp.zeros(3))
    p = endpoints(jnp.asarray(b.ranges_nbr[0]), angles, jnp.asarray(b.rel_pose[0]))
    pad = lambda a: jnp.concatenate([a, jnp.zeros(a.shape[:-1] + (1,), a.dtype)], axis=-1)
    f3 = point_features(pad(q), jnp.asarray(b.valid_ref[0]), pad(p), jnp.asarray(b.valid_nbr[0]),
                        jnp.asarray(b.travelled_m[0]), P0.numeric())
    np.testing.assert_array_equal(np.asarray(f3.player), np.asarray(feats.player[0]))
    np.testing.assert_allclose(np.asarray(f3.d), np.asarray(feats.d[0]), rtol=1e-4, atol=1e-4)


def test_paper_initialisation():
    from dynslam_jax.core.features import WindowFeatures

    d = jnp.asarray([[0.5, 2.0, 0.5, 3.0], [0.9, 1.5, 1.5, 0.1]], jnp.float32)  # (t=2, n=4)
    feats = WindowFeatures(jnp.asarray([True, True, True, False]), d, d.mean(axis=0), jnp.ones(4), jnp.zeros((4, 4)))
    # player 0: every d <= 1 -> static; 1: every d > 1 -> dynamic; 2: undecided, mean 1.0 -> threshold
    np.testing.assert_array_equal(np.asarray(initial_labels(feats, "paper", 0.9)), [0, 1, 1, 0])
    np.testing.assert_array_equal(np.asarray(initial_labels(feats, "paper", 1.2)), [0, 1, 0, 0])
    np.testing.assert_array_equal(np.asarray(initial_labels(feats, "threshold", 1.2)), [0, 1, 0, 0])


def test_no_nan_and_every_beam_labelled(real_logs):
    for log in real_logs.values():
        res = classify_log(log)
        assert res.labels.shape == (log.n_scans, log.n_beams) and res.labels.dtype == np.int8
        np.testing.assert_array_equal(res.labels == -1, ~log.valid)
        assert np.isin(res.labels, (0, 1, -1)).all()
        assert np.all(np.isfinite(res.energy))
        assert res.map_labels.shape == res.labels.shape and res.map_labels.dtype == np.int8
        np.testing.assert_array_equal(res.map_labels == -1, ~log.valid)
        assert np.isin(res.map_labels, (0, 1, -1)).all()
        # the motion field is a field, not a rule: strong evidence of permanence can outweigh it
        assert (res.map_labels[res.labels == 1] == 1).mean() > 0.97  # measured 0.997, 0.988
        assert np.all(res.status == 0)


def test_observed_median_is_numpys_median_of_the_observing_companions():
    """Columns of every count from 0 to t, with ties, against np.median; its gradient reaches
    the one or two entries the median is made of."""
    rng = np.random.default_rng(3)
    fn = jax.jit(observed_median)
    for t, n in [(1, 7), (2, 9), (5, 40), (20, 180)]:
        d = np.round(rng.random((t, n)) * 6).astype(np.float32) / 6  # many ties
        observed = rng.random((t, n)) < rng.random(n)[None, :]
        observed[:, 0] = False  # nobody observes: 0
        observed[:, 1] = True
        got = np.asarray(fn(d, observed))
        want = np.array([np.median(d[observed[:, i], i]) if observed[:, i].any() else 0.0 for i in range(n)])
        np.testing.assert_array_equal(got, want.astype(np.float32))
        np.testing.assert_array_equal(np.asarray(jax.jit(lambda x: observed_median(x, None))(d)),
                                      np.median(d, axis=0).astype(np.float32))
    d = np.array([[0.1], [0.5], [0.3], [0.9]], np.float32)
    g = np.asarray(jax.grad(lambda x: observed_median(x, jnp.ones((4, 1), bool))[0])(jnp.asarray(d)))
    np.testing.assert_allclose(g[:, 0], [0.0, 0.5, 0.5, 0.0])  # median of 4: (0.3 + 0.5) / 2


def test_observed_quantile_is_numpys_quantile_of_the_observing_companions():
    from dynslam_jax.core.features import observed_quantile

    rng = np.random.default_rng(4)
    d = rng.exponential(2.0, (20, 50)).astype(np.float32)
    obs = rng.random((20, 50)) < 0.7
    obs[:, 0] = False  # nobody observes: 0
    for q in (0.0, 0.3, 0.5, 0.9):
        got = np.asarray(observed_quantile(jnp.asarray(d), jnp.asarray(obs), q))
        want = [np.quantile(d[obs[:, i], i], q) if obs[:, i].any() else 0.0 for i in range(50)]
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(observed_quantile(jnp.asarray(d), jnp.asarray(obs), 0.5),
                               observed_median(jnp.asarray(d), jnp.asarray(obs)), rtol=1e-6)

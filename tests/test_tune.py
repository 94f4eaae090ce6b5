"""The differentiable surrogate: implicit gradients, agreement with the hard classifier, tuning."""

import jax
import jax.numpy as jnp
import numpy as np
from typer.testing import CliRunner

from dynslam_jax._implicit import fixed_point
from dynslam_jax.config import Params
from dynslam_jax.sim import make_scene
from dynslam_jax.tune import (
    Softness, TUNABLE, TrainWindows, agreement, batch_loss, group_windows, hard_labels, paper_start, prepare_windows,
    to_theta, tune, write_params,
)

# a small default-pipeline configuration with every term of the energy switched on
SMALL = Params(window=6, field_weight=1.0, smooth_weight=0.5, delta_per_turn=0.05)


def test_fixed_point_gradient_of_a_known_equation():
    # x = cos(a x): dx/da = -x sin(a x) / (1 + a sin(a x))
    def solve(a, implicit):
        return fixed_point(lambda x, a: jnp.cos(a * x), jnp.zeros(()), a, max_iter=500, damping=0.5, tol=1e-7,
                           implicit=implicit)

    a = jnp.float32(0.8)
    x = solve(a, True)
    np.testing.assert_allclose(x, jnp.cos(a * x), atol=1e-5)
    expected = -x * jnp.sin(a * x) / (1 + a * jnp.sin(a * x))
    np.testing.assert_allclose(jax.grad(solve)(a, True), expected, rtol=1e-3)


def _windows(params=SMALL, family="office", n_scans=30, n_beams=60):
    sc = make_scene(family, 1, n_scans=n_scans, n_beams=n_beams)
    return prepare_windows(sc.log, sc.truth, params), sc


def _pick(w: TrainWindows, idx) -> tuple:
    return tuple(jnp.asarray(a[idx]) for a in w)


def test_cached_association_gives_the_classifiers_features():
    """The tuner's windows (association computed once) give exactly the features the pipeline
    computes for the same windows."""
    from dynslam_jax.core.projective import WindowMatches, match_features, projective_features
    from dynslam_jax.core.windows import gather_windows, window_indices
    from dynslam_jax.poses import prepare_log

    params = SMALL.replace(pose_refinement="scan_to_scan")
    w, sc = _windows(params)
    log = prepare_log(sc.log, params)
    ref, nbr = window_indices(log.n_scans, params.window, params.window_placement)
    b = gather_windows(log, ref, nbr)
    angles = jnp.asarray(log.beam_angles_rad, jnp.float32)
    num = params.numeric()
    for k in (0, 9, 25):
        hard = projective_features(*(jnp.asarray(a[k]) for a in b), angles, num, search_beams=params.search_beams,
                                   align_iterations=0)
        m = WindowMatches(jnp.asarray(w.dist[k]), jnp.asarray(w.observed[k]), jnp.asarray(w.turned[k]),
                          jnp.asarray(w.points[k]))
        cached = match_features(m, jnp.asarray(w.valid[k]), jnp.asarray(w.travelled_m[k]), num)
        np.testing.assert_array_equal(np.asarray(cached.player), np.asarray(hard.player))
        np.testing.assert_allclose(np.asarray(cached.d), np.asarray(hard.d), rtol=1e-3, atol=1e-4)  # float32 fusion order
        np.testing.assert_allclose(np.asarray(cached.propensity), np.asarray(hard.propensity), rtol=1e-3, atol=1e-4)
        np.testing.assert_array_equal(w.truth[k], sc.truth[k])


def test_implicit_gradient_matches_finite_differences_and_unrolling():
    w, _ = _windows()
    batch = _pick(w, np.array([3, 12, 20]))
    params = SMALL.replace(mf_temperature=0.5)
    soft = Softness(threshold=0.5, max_iter=200, damping=0.6)
    names = ("delta0_m", "init_threshold", "field_weight", "smooth_weight", "pair_weight")
    theta = to_theta(params, names)

    loss = jax.jit(lambda th: batch_loss(th, batch, params, soft))
    g = jax.jit(jax.grad(loss))(theta)
    g_unrolled = jax.jit(jax.grad(lambda th: batch_loss(th, batch, params, soft, implicit=False)))(theta)
    for n in names:
        h = 1e-2
        fd = (loss(dict(theta, **{n: theta[n] + h})) - loss(dict(theta, **{n: theta[n] - h}))) / (2 * h)
        assert abs(float(g[n]) - float(fd)) < 0.05 * abs(float(fd)) + 1e-3, (n, g[n], fd)
        assert abs(float(g[n]) - float(g_unrolled[n])) < 0.01 * abs(float(g_unrolled[n])) + 1e-4, n
    assert sum(abs(float(g[n])) > 1e-3 for n in names) >= 3  # the check is not vacuous


def test_surrogate_agrees_with_the_hard_classifier_at_low_temperature():
    w, _ = _windows(n_scans=40)
    for params in (SMALL, SMALL.replace(field_weight=0.0, smooth_weight=0.0)):
        cold = agreement(w, params.replace(mf_temperature=0.05), Softness(max_iter=200))
        assert cold >= 0.97, (params.field_weight, cold)
    # ... and the agreement is about the labels that matter: the moving beams
    hard = hard_labels(w, SMALL)
    assert np.mean(hard[w.truth == 1] == 1) > 0.8


def test_a_few_adam_steps_lower_the_loss(tmp_path):
    w, _ = _windows()
    start = paper_start(SMALL)
    full = _pick(w, np.arange(len(w.dist)))
    names = ("delta0_m", "init_threshold", "field_weight", "smooth_weight")
    loss = jax.jit(lambda th, p: batch_loss(th, full, p, Softness()), static_argnums=1)
    before = float(loss(to_theta(start, names), start))
    res = tune(w, start, names=names, steps=8, batch=len(w.dist), lr=0.1)
    tuned = start.replace(**{n: getattr(res.params, n) for n in names})
    after = float(loss(to_theta(tuned, names), tuned))
    assert after < before
    assert res.losses.shape == (8,) and res.losses[-1] < res.losses[0]
    assert res.params.field_weight > start.field_weight  # the field is switched on from zero
    path = tmp_path / "tuned.json"
    write_params(path, res.params)
    assert Params.from_file(path) == res.params
    assert set(TUNABLE) >= set(res.values)


def test_windows_of_several_sensors_train_in_groups():
    a, _ = _windows(n_beams=60)
    b, _ = _windows(n_beams=90, family="crowd")
    groups = group_windows([a, b, a])
    assert [g.dist.shape[2] for g in groups] == [60, 90] and len(groups[0].dist) == 2 * len(a.dist)
    res = tune(groups, SMALL, names=("delta0_m",), steps=4, batch=8, lr=0.05)
    assert np.isfinite(res.losses).all() and res.params.delta0_m != SMALL.delta0_m


def test_tune_command_writes_a_config_classify_reads(tmp_path):
    runner = CliRunner()
    out = tmp_path / "t.json"
    base = tmp_path / "base.json"
    base.write_text('{"window": 5, "smooth_weight": 0.5}')
    res = runner.invoke(app_(), ["tune", "-o", str(out), "--scenes", "follow", "--steps", "2", "--batch", "4",
                                 "--every", "8", "--config", str(base), "--names", "delta0_m,init_threshold"])
    assert res.exit_code == 0, res.output
    p = Params.from_file(out)
    assert p.window == 5 and p.smooth_weight == 0.5 and p.delta0_m != Params().delta0_m
    assert "projective" in res.output and str(out) in res.output
    res = runner.invoke(app_(), ["tune", "-o", str(out), "--names", "window", "--steps", "1", "--scenes", "follow",
                                 "--every", "8"])
    assert res.exit_code == 1 and "cannot tune" in res.output


def app_():
    from dynslam_jax.cli import app

    return app

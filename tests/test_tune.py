"""The differentiable surrogate: implicit gradients, agreement with the hard features, tuning."""

import jax
import jax.numpy as jnp
import numpy as np
from typer.testing import CliRunner

from dynslam_jax._implicit import fixed_point
from dynslam_jax.config import Params
from dynslam_jax.core.features import point_features
from dynslam_jax.sim import make_scene
from dynslam_jax.tune import (
    Softness, TUNABLE, _values, batch_loss, prepare_windows, soft_features, to_theta, tune, write_params,
)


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


def _small_batch(n_windows=6):
    sc = make_scene("stop_and_go", 1, n_scans=30, n_beams=40)
    w = prepare_windows(sc.log, sc.truth, 5)
    idx = np.linspace(0, len(w.dist) - 1, n_windows).astype(int)
    return tuple(jnp.asarray(a[idx]) for a in w), w


def test_implicit_gradient_matches_finite_differences_and_unrolling():
    batch, _ = _small_batch(3)
    params = Params(window=5, mf_temperature=1.5, gate_radius_m=0.8, delta0_m=0.1, init_threshold=2.0)
    soft = Softness(gate_m=0.1, threshold=0.5, max_iter=150, damping=0.6)
    names = ("gate_radius_m", "delta0_m", "init_threshold", "mf_prior")
    theta = to_theta(params, names)

    loss = jax.jit(lambda th: batch_loss(th, batch, params, soft))
    g = jax.jit(jax.grad(loss))(theta)
    g_unrolled = jax.jit(jax.grad(lambda th: batch_loss(th, batch, params, soft, implicit=False)))(theta)
    for n in names:
        h = 1e-2
        plus = dict(theta, **{n: theta[n] + h})
        minus = dict(theta, **{n: theta[n] - h})
        fd = (loss(plus) - loss(minus)) / (2 * h)
        assert abs(float(g[n]) - float(fd)) < 0.05 * abs(float(fd)) + 1e-3, (n, g[n], fd)
        assert abs(float(g[n]) - float(g_unrolled[n])) < 0.01 * abs(float(g_unrolled[n])) + 1e-4, n
    assert any(abs(float(g[n])) > 1e-3 for n in names)  # the check is not vacuous


def test_soft_features_approach_the_hard_ones():
    _, w = _small_batch()
    sc = make_scene("stop_and_go", 1, n_scans=30, n_beams=40)
    params = Params(window=5)
    soft = Softness(gate_m=1e-4, size=1e-3)
    vals = _values(params, {})
    from dynslam_jax.core.features import endpoints
    from dynslam_jax.core.windows import gather_windows, window_indices

    ref, nbr = window_indices(sc.log.n_scans, 5)
    b = gather_windows(sc.log, ref, nbr)
    angles = jnp.asarray(sc.log.beam_angles_rad, jnp.float32)
    for k in (0, 7, 20):
        q = endpoints(jnp.asarray(b.ranges_ref[k]), angles, jnp.zeros(3))
        p = endpoints(jnp.asarray(b.ranges_nbr[k]), angles, jnp.asarray(b.rel_pose[k]))
        hard = jax.jit(point_features)(q, jnp.asarray(b.valid_ref[k]), p, jnp.asarray(b.valid_nbr[k]),
                              jnp.asarray(b.travelled_m[k]), params.numeric())
        f = jax.jit(soft_features, static_argnums=4)(jnp.asarray(w.dist[k]), jnp.asarray(w.valid[k]), jnp.asarray(w.travelled_m[k]), vals, soft)
        close = np.abs(np.asarray(w.dist[k]) - params.gate_radius_m).min(axis=0) > 1e-3  # not on the gate
        np.testing.assert_array_equal((np.asarray(f.weight) > 0.5)[close], np.asarray(hard.player)[close])
        pl = np.asarray(hard.player) & close
        np.testing.assert_allclose(np.asarray(f.d)[:, pl], np.asarray(hard.d)[:, pl], rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(np.asarray(f.sizes)[pl], np.asarray(hard.sizes)[pl], rtol=2e-2)


def test_a_few_adam_steps_lower_the_loss(tmp_path):
    _, w = _small_batch()
    params = Params.paper(window=5)
    full = tuple(jnp.asarray(a) for a in w)
    loss = jax.jit(lambda th, p: batch_loss(th, full, p, Softness()), static_argnums=1)
    names = ("gate_radius_m", "delta0_m", "delta_per_m", "sigma_min", "init_threshold")
    before = float(loss(to_theta(params, names), params))
    res = tune(w, params, steps=6, batch=len(w.dist), lr=0.1)
    after = float(loss(to_theta(res.params, names), params.replace(**{n: getattr(res.params, n) for n in names})))
    assert after < before
    assert res.losses.shape == (6,) and res.losses[-1] < res.losses[0]
    path = tmp_path / "tuned.json"
    write_params(path, res.params)
    assert Params.from_file(path) == res.params
    assert set(TUNABLE) >= set(res.values)


def test_tune_command_writes_a_config_classify_reads(tmp_path):
    runner = CliRunner()
    out = tmp_path / "t.json"
    base = tmp_path / "base.json"
    base.write_text('{"window": 5}')
    res = runner.invoke(app_(), ["tune", "-o", str(out), "--scenes", "follow", "--steps", "2", "--batch", "4",
                                 "--config", str(base), "--names", "delta0_m,init_threshold"])
    assert res.exit_code == 0, res.output
    p = Params.from_file(out)
    assert p.window == 5 and p.delta0_m != Params().delta0_m
    res = runner.invoke(app_(), ["tune", "-o", str(out), "--names", "window", "--steps", "1", "--scenes", "follow"])
    assert res.exit_code == 1 and "cannot tune" in res.output


def app_():
    from dynslam_jax.cli import app

    return app

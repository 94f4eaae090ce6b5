"""Helpers the notebooks use: the tuner's loss surface and drawing labels on given axes."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from dynslam_jax import Params
from dynslam_jax.errors import ConfigError


def test_loss_surface_equals_batch_loss_point_by_point():
    from dynslam_jax.sim import make_scene
    from dynslam_jax.tune import Softness, batch_loss, loss_surface, prepare_windows, to_theta

    sc = make_scene("office", 1, n_scans=12)
    train = prepare_windows(sc.log, sc.truth, 5)
    params = Params.paper(window=5)
    soft = Softness(max_iter=20)
    a, b = [0.03, 0.08], [0.5, 1.0, 2.0]
    surf = loss_surface(train, params, ("delta0_m", "init_threshold"), a, b, soft)
    assert surf.shape == (2, 3)
    batch = tuple(jnp.asarray(x) for x in train)
    for i, va in enumerate(a):
        for j, vb in enumerate(b):
            theta = to_theta(params.replace(delta0_m=va, init_threshold=vb), ("delta0_m", "init_threshold"))
            assert surf[i, j] == pytest.approx(float(batch_loss(theta, batch, params, soft)), rel=1e-4)
    assert np.ptp(surf) > 0
    with pytest.raises(ConfigError):
        loss_surface(train, params, ("delta0_m", "solver"), a, b, soft)
    with pytest.raises(ConfigError):
        loss_surface(train, params, ("delta0_m", "init_threshold"), [0.0], b, soft)


def test_draw_labels_counts_what_it_draws():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dynslam_jax.sim import demo_scene
    from dynslam_jax.viz import draw_labels

    sc = demo_scene(n_scans=6, seed=1)
    fig, ax = plt.subplots()
    drawn = draw_labels(ax, sc.log, sc.truth, scans=slice(2, 4), title="t")
    plt.close(fig)
    assert drawn == {0: int((sc.truth[2:4] == 0).sum()), 1: int((sc.truth[2:4] == 1).sum())}
    assert drawn[1] > 0

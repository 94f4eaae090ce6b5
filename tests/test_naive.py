"""The naive baseline and the DUFOMap adapter (skipped without dufomap)."""

import numpy as np
import pytest

from dynslam_jax.errors import ConfigError, InputError
from dynslam_jax.metrics import score
from dynslam_jax.naive import naive_labels
from dynslam_jax.peers import DufomapParams, dufomap_available, dufomap_labels
from dynslam_jax.sim import demo_scene


def _loop(log, radius_m, k, min_missing):
    """The rule beam by beam, with plain distances."""
    pts = log.endpoints_world()
    out = np.full(log.valid.shape, -1, np.int8)
    for s in range(log.n_scans):
        comp = list(range(s + 1, s + k + 1)) if s + k < log.n_scans else \
            [c for c in range(log.n_scans - k - 1, log.n_scans) if c != s]
        for b in np.flatnonzero(log.valid[s]):
            missing = 0
            for c in comp:
                other = pts[c][log.valid[c]]
                d = np.sqrt(((other - pts[s, b]) ** 2).sum(axis=1)) if len(other) else np.array([np.inf])
                missing += d.min() > radius_m
            out[s, b] = int(missing > min_missing * k)
    return out


@pytest.fixture(scope="module")
def scene():
    return demo_scene(n_scans=24, n_beams=90, seed=3)


def test_naive_matches_a_plain_loop(scene):
    for radius, k, frac in ((0.2, 5, 0.5), (0.1, 3, 0.0)):
        np.testing.assert_array_equal(naive_labels(scene.log, radius_m=radius, next_scans=k, min_missing=frac),
                                      _loop(scene.log, radius, k, frac))


def test_naive_finds_the_walking_person(scene):
    labels = naive_labels(scene.log)
    assert (labels[~scene.log.valid] == -1).all()
    s = score(scene.truth, labels)
    assert s.da > 0.5 and s.sa > 0.8


def test_naive_rejects_bad_settings(scene):
    with pytest.raises(InputError):
        naive_labels(scene.log, radius_m=0.0)
    with pytest.raises(InputError):
        naive_labels(scene.log, min_missing=1.0)


@pytest.mark.skipif(not dufomap_available(), reason="dufomap not installed (the 'peers' extra)")
def test_dufomap_adapter_on_a_tiny_scene(scene):
    tall = tuple(float(z) for z in np.round(np.arange(-0.5, 0.51, 0.1), 2))
    p = DufomapParams(resolution_m=0.1, d_s_m=0.2, d_p=1, heights_m=tall, one_origin=True, min_removed=0.0)
    labels = dufomap_labels(scene.log, p)
    assert labels.shape == scene.truth.shape and labels.dtype == np.int8
    assert (labels[~scene.log.valid] == -1).all() and set(np.unique(labels)) <= {-1, 0, 1}
    s = score(scene.truth, labels)
    assert s.da > 0.3 and s.sa > 0.9  # it clears the person and keeps most walls
    # one plane per height with unknown inflation clears nothing (why the adapter stacks heights)
    thin = dufomap_labels(scene.log, p._replace(one_origin=False, heights_m=(0.0,)))
    assert (thin != 1).all()


@pytest.mark.skipif(dufomap_available(), reason="dufomap is installed")
def test_dufomap_missing_is_a_clear_error(scene):
    with pytest.raises(ConfigError, match="pip install dufomap"):
        dufomap_labels(scene.log)

"""The pieces the speed work added, each against a plain formula or loop (issue 15)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dynslam_jax.core._materialise import materialise
from dynslam_jax.core.energy import couplings, scan_neighbours
from dynslam_jax.core.projective import local_match, to_companion
from dynslam_jax.solvers.base import first_argmax, first_argmin

VALUES = [-1.0, -0.0, 0.0, 0.5, 1.0, 2.0, np.inf, -np.inf, np.nan]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(VALUES), min_size=16, max_size=16))
def test_first_argmax_and_argmin_are_jnps(values):
    # one length: one compilation for every example (ties, infinities, NaN, signed zeros)
    v = jnp.asarray(np.array(values, np.float32))
    assert int(_argmax(v)) == int(jnp.argmax(v))
    assert int(_argmin(v)) == int(jnp.argmin(v))


_argmax, _argmin = jax.jit(first_argmax), jax.jit(first_argmin)


def test_first_argmax_vmapped_and_jitted():
    rng = np.random.default_rng(0)
    v = jnp.asarray(np.round(rng.normal(size=(50, 30)), 1).astype(np.float32))  # many ties
    np.testing.assert_array_equal(jax.jit(jax.vmap(first_argmax))(v), jnp.argmax(v, axis=1))
    np.testing.assert_array_equal(jax.jit(jax.vmap(first_argmin))(v), jnp.argmin(v, axis=1))


def test_materialise_returns_its_input():
    x = jnp.asarray([[3.0, -0.0, np.nan, 1.0], [np.inf, 2.0, 2.0, -1.0]], jnp.float32)
    got = jax.jit(materialise)(x)
    assert np.array_equal(np.asarray(got).view(np.int32), np.asarray(x).view(np.int32))


def test_scan_neighbours_by_diagonals_equal_the_dense_formula():
    rng = np.random.default_rng(1)
    n, span = 40, 3
    ang = np.linspace(-1.5, 1.5, n)
    r = 2.0 + rng.uniform(0, 0.3, n)
    pts = np.stack([r * np.cos(ang), r * np.sin(ang)], -1).astype(np.float32)
    mask = rng.random(n) < 0.85
    radius, per_range = np.float32(0.1), np.float32(0.05)
    got = np.asarray(scan_neighbours(jnp.asarray(pts), jnp.asarray(mask), radius, per_range, span))
    rng_ = np.sqrt((pts * pts).sum(-1))
    want = np.zeros((n, n), np.float32)
    for i in range(n):
        for j in range(n):
            lim = radius + per_range * min(rng_[i], rng_[j])
            if 1 <= abs(i - j) <= span and mask[i] and mask[j] and ((pts[i] - pts[j]) ** 2).sum() <= lim * lim:
                want[i, j] = 1.0
    np.testing.assert_array_equal(got, want)


def test_symmetric_couplings_are_the_general_ones_bit_for_bit():
    rng = np.random.default_rng(2)
    d = rng.gamma(1.0, 1.0, size=(5, 30)).astype(np.float32)
    P = (1.0 - np.abs(d[:, :, None] - d[:, None, :]).mean(0)).astype(np.float32)
    P = np.minimum(P, P.T)  # symmetric bit for bit
    s = rng.uniform(0.2, 5.0, 30).astype(np.float32)
    mask = rng.random(30) < 0.8
    a = couplings(jnp.asarray(P), jnp.asarray(s), jnp.asarray(mask))
    b = couplings(jnp.asarray(P), jnp.asarray(s), jnp.asarray(mask), symmetric=True)
    assert np.array_equal(np.asarray(a), np.asarray(b))


def test_local_match_vmapped_twice_equals_a_loop_of_single_calls():
    """The custom batching rule (mapped axes folded into rows) gives each row its own result:
    distances, visibility and the kind of the closest element bit for bit. The foot and normal
    agree but where a point and the segment ending at it are at the same distance up to float
    rounding: XLA computes each output in its own loop and contracts multiply-adds differently
    in each, so two programs can break such a tie apart. The code before issue 15 does so too
    (on 300 run_1 pairs, batched against single calls, 227 of 54,000 normals differ there, 61
    here); the real logs' refined poses are bit for bit those of that code
    (tests/test_speed_labels.py)."""
    rng = np.random.default_rng(3)
    m, n, w, t = 60, 50, 3, 4
    angles = jnp.asarray(np.linspace(-np.pi / 2, np.pi / 2, m), jnp.float32)
    ranges = (3.0 + rng.uniform(-0.5, 0.5, (w, t, m))).astype(np.float32)
    valid = rng.random((w, t, m)) < 0.9
    q = np.stack([rng.uniform(0.5, 3.0, (w, n)), rng.uniform(-2.0, 2.0, (w, n))], -1).astype(np.float32)
    q_valid = rng.random((w, n)) < 0.9
    poses = np.concatenate([rng.normal(0, 0.1, (w, t, 2)), rng.normal(0, 0.05, (w, t, 1))], -1).astype(np.float32)
    opts = dict(search_beams=2, edge_max_m=np.float32(0.5), occlusion_margin_m=np.float32(0.3),
                edge_per_range=np.float32(0.1))

    def one(qq, qv, r, v, p):
        return local_match(to_companion(qq, p), qv, r, v, angles, **opts)

    per_window = jax.vmap(one, in_axes=(None, None, 0, 0, 0))
    got = jax.jit(jax.vmap(per_window))(q, q_valid, ranges, valid, poses)
    same = {"foot": 0, "normal": 0}
    for a in range(w):
        for b in range(t):
            want = jax.jit(one)(q[a], q_valid[a], ranges[a, b], valid[a, b], poses[a, b])
            for field in ("dist", "visible", "is_line"):
                np.testing.assert_array_equal(np.asarray(getattr(got, field)[a, b]), np.asarray(getattr(want, field)),
                                              err_msg=field)
            for field in same:
                same[field] += int(np.all(np.asarray(getattr(got, field)[a, b]) == np.asarray(getattr(want, field)),
                                          axis=-1).sum())
    for field, k in same.items():
        assert k >= 0.9 * w * t * n, (field, k)  # 95 % here; jagged random surfaces make many such ties

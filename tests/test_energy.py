"""Energy, flip gains and the two foundation solvers against from-scratch formulas."""

from __future__ import annotations

import itertools

import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dynslam_jax import solve
from dynslam_jax.core.energy import couplings, energy, flip_gains


def energy_from_scratch(P, s, mask, x):
    """The paper's Eq. 12 with two groups, straight from its definition."""
    n = len(s)
    e = 0.0
    for i in range(n):
        for j in range(n):
            if i != j and mask[i] and mask[j] and x[i] != x[j]:
                e += s[j] * P[i, j] / s[i]
    return e


@st.composite
def problems(draw, max_n=10):
    n = draw(st.integers(1, max_n))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    d = rng.gamma(1.0, 1.0, size=(draw(st.integers(2, 6)), n))  # displacements (t, n)
    P = 1.0 - np.abs(d[:, :, None] - d[:, None, :]).mean(axis=0)
    if draw(st.booleans()):  # also non-symmetric propensities: J is symmetrised anyway
        P = P + rng.normal(0, 0.3, size=(n, n))
    s = rng.uniform(0.2, 5.0, size=n)
    mask = rng.random(n) < draw(st.floats(0.3, 1.0))
    x = (rng.random(n) < 0.5).astype(np.int8)
    return P.astype(np.float32), s.astype(np.float32), mask, x


@settings(max_examples=60, deadline=None)
@given(problems())
def test_flip_gain_equals_energy_difference(prob):
    P, s, mask, x = prob
    J = couplings(jnp.asarray(P), jnp.asarray(s), jnp.asarray(mask))
    gains = np.asarray(flip_gains(J, jnp.asarray(x)))
    e0 = energy_from_scratch(P, s, mask, x)
    assert np.isclose(float(energy(J, jnp.asarray(x))), e0, rtol=1e-4, atol=1e-3)
    for i in range(len(x)):
        y = x.copy()
        y[i] = 1 - y[i]
        expected = energy_from_scratch(P, s, mask, y) - e0
        # a masked player's flip changes nothing
        assert np.isclose(gains[i] if mask[i] else 0.0, expected, rtol=1e-4, atol=1e-3)
        if not mask[i]:
            assert expected == 0.0


@settings(max_examples=40, deadline=None)
@given(problems())
def test_sequential_icm_never_raises_energy_and_ends_in_a_local_minimum(prob):
    P, s, mask, x = prob
    res = solve(P, s, method="icm", mask=mask, init=x, max_iter=50)
    labels = np.asarray(res.labels)
    e_start = energy_from_scratch(P, s, mask, x)
    e_end = energy_from_scratch(P, s, mask, labels)
    assert e_end <= e_start + 1e-3 * (1 + abs(e_start))
    assert np.isclose(float(res.energy), e_end, rtol=1e-4, atol=1e-3)
    assert int(res.status) == 0
    # no single flip lowers E by more than the tolerance
    for i in np.flatnonzero(mask):
        y = labels.copy()
        y[i] = 1 - y[i]
        assert energy_from_scratch(P, s, mask, y) >= e_end - 1e-3 * (1 + abs(e_end))
    assert np.all(labels[~mask] == 0)


def brute_force_minimum(P, s, mask):
    players = np.flatnonzero(mask)
    best = np.inf
    for bits in itertools.product((0, 1), repeat=len(players)):
        x = np.zeros(len(s), np.int8)
        x[players] = bits
        best = min(best, energy_from_scratch(P, s, mask, x))
    return 0.0 if best == np.inf else best


@settings(max_examples=25, deadline=None)
@given(problems(max_n=9))
def test_exact_matches_brute_force(prob):
    P, s, mask, _ = prob
    res = solve(P, s, method="exact", mask=mask)
    assert np.isclose(float(res.energy), brute_force_minimum(P, s, mask), rtol=1e-4, atol=1e-3)
    assert np.isclose(float(res.energy), energy_from_scratch(P, s, mask, np.asarray(res.labels)), rtol=1e-4, atol=1e-3)


def test_static_group_is_the_one_of_larger_mean_size():
    # two clear groups; the second has the larger sizes and must come out as group 0
    d = np.array([[0.1, 0.1, 0.1, 5.0, 5.0], [0.2, 0.1, 0.15, 9.0, 1.0], [0.1, 0.2, 0.1, 14.0, 3.0]])
    P = (1.0 - np.abs(d[:, :, None] - d[:, None, :]).mean(axis=0)).astype(np.float32)
    s = np.array([1.0, 1.0, 1.0, 20.0, 20.0], np.float32)
    res = solve(P, s, method="exact")
    assert list(np.asarray(res.labels)) == [1, 1, 1, 0, 0]


def test_batched_solve_equals_loop():
    rng = np.random.default_rng(0)
    W, n = 6, 12
    d = rng.gamma(1.0, 1.0, size=(W, 5, n))
    P = (1.0 - np.abs(d[:, :, :, None] - d[:, :, None, :]).mean(axis=1)).astype(np.float32)
    s = rng.uniform(0.5, 3.0, size=(W, n)).astype(np.float32)
    init = (d.mean(axis=1) > 1.0).astype(np.int8)
    for method in ("icm", "exact"):
        batch = solve(P, s, method=method, init=init)
        for w in range(W):
            one = solve(P[w], s[w], method=method, init=init[w])
            np.testing.assert_array_equal(np.asarray(batch.labels[w]), np.asarray(one.labels))
            np.testing.assert_allclose(float(batch.energy[w]), float(one.energy), rtol=1e-5)

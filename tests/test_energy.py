"""The one energy: its terms, flip gains and the foundation solvers against from-scratch formulas."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dynslam_jax import Params, solve
from dynslam_jax.core.energy import (
    coupling_scale, couplings, energy, energy_terms, flip_gains, radius_neighbours, scan_neighbours,
)
from dynslam_jax.core.features import WindowFeatures

from .reference import brute_force, energy_np, paper_couplings, paper_energy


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
    h = rng.normal(0.0, 2.0, n) if draw(st.booleans()) else None
    return P.astype(np.float32), s.astype(np.float32), mask, x, h


@settings(max_examples=60, deadline=None)
@given(problems())
def test_energy_and_flip_gains_equal_the_definition(prob):
    P, s, mask, x, h = prob
    J = couplings(jnp.asarray(P), jnp.asarray(s), jnp.asarray(mask))
    np.testing.assert_allclose(np.asarray(J), paper_couplings(P, s, mask), rtol=1e-4, atol=1e-4)
    hh = None if h is None else np.where(mask, h, 0.0).astype(np.float32)
    hj = None if hh is None else jnp.asarray(hh)
    e0 = paper_energy(P, s, mask, x) + (0.0 if hh is None else float(hh[x == 1].sum()))
    assert np.isclose(float(energy(J, jnp.asarray(x), hj)), e0, rtol=1e-4, atol=1e-3)
    gains = np.asarray(flip_gains(J, jnp.asarray(x), hj))
    for i in range(len(x)):
        y = x.copy()
        y[i] = 1 - y[i]
        expected = energy_np(np.asarray(J), y, hh) - energy_np(np.asarray(J), x, hh)
        assert np.isclose(gains[i] if mask[i] else 0.0, expected, rtol=1e-4, atol=1e-3)  # a non-player changes nothing


def _features(points, mean_d, observed=None, player=None):
    n = len(mean_d)
    player = np.ones(n, bool) if player is None else player
    d = np.tile(np.asarray(mean_d, np.float32), (4, 1))
    P = 1.0 - np.abs(d[:, :, None] - d[:, None, :]).mean(axis=0)
    return WindowFeatures(player=jnp.asarray(player), d=jnp.asarray(d), mean_d=jnp.asarray(mean_d, jnp.float32),
                          sizes=jnp.ones(n, jnp.float32), propensity=jnp.asarray(P, jnp.float32),
                          observed=None if observed is None else jnp.asarray(observed),
                          points=jnp.asarray(points, jnp.float32))


def test_energy_terms_build_field_and_coherence_as_documented():
    # a wall of 6 beams 4 m away, 0.07 m apart, and a far point 1 m beyond the last one
    pts = np.array([[4.0, 0.07 * k] for k in range(6)] + [[5.0, 0.4]], np.float32)
    mean_d = np.array([0.2, 0.3, 0.25, 0.2, 0.3, 0.25, 4.0], np.float32)
    observed = np.ones((4, 7), bool)
    observed[:2, 6] = False  # the far point is seen by half of the companions
    f = _features(pts, mean_d, observed)
    num = Params(field_weight=2.0, field_cap=3.0, init_threshold=1.0, smooth_weight=0.5, smooth_radius_m=0.1,
                 smooth_per_range=0.0, pair_weight=1.5).numeric()
    t = energy_terms(f, num, ordered=True, span=2)
    Jp = np.asarray(couplings(f.propensity, f.sizes, f.player))
    Z = float(coupling_scale(jnp.asarray(Jp), f.player))
    assert Z == pytest.approx(float(np.median(np.abs(Jp).sum(1))), rel=1e-6)
    conf = observed.mean(axis=0)
    np.testing.assert_allclose(np.asarray(t.h), 2.0 * Z * conf * np.clip(1.0 - mean_d, -3.0, 3.0), rtol=1e-5)
    A = np.zeros((7, 7))
    for i in range(6):
        for j in range(i + 1, min(i + 3, 6)):
            if np.linalg.norm(pts[i] - pts[j]) <= 0.1:  # neighbours within 0.1 m, at most 2 beams apart
                A[i, j] = A[j, i] = 1.0
    assert A[0, 1] == 1 and A[0, 2] == 0 and A[5, 6] == 0
    np.testing.assert_allclose(np.asarray(t.J), 1.5 * Jp + 0.5 * Z * A, rtol=1e-5, atol=1e-5)


def test_coherence_of_unordered_points_is_by_distance():
    pts = jnp.asarray([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [1.0, 0.0, 0.0], [1.02, 0.01, 0.0]])
    A = np.asarray(radius_neighbours(pts, jnp.asarray([True, True, True, False]), 0.1, 0.0))
    assert A.tolist() == [[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]]
    B = np.asarray(scan_neighbours(pts[:, :2], jnp.ones(4, bool), 0.1, 0.0, 1))
    assert B[2, 3] == 1 and B[0, 1] == 1 and B[1, 2] == 0


def test_the_field_decides_what_the_pairwise_term_cannot():
    """Without a field, E(x) = E(1 - x): which group is static is the orientation rule's choice;
    with one, the minimum itself says which players are dynamic."""
    d = np.array([[0.1] * 4 + [5.0] * 2] * 3, np.float32)
    P = 1.0 - np.abs(d[:, :, None] - d[:, None, :]).mean(axis=0)
    s = np.ones(6, np.float32)
    x = np.array([0, 0, 0, 0, 1, 1], np.int8)
    J = couplings(jnp.asarray(P), jnp.asarray(s), jnp.ones(6, bool))
    assert float(energy(J, jnp.asarray(x))) == pytest.approx(float(energy(J, jnp.asarray(1 - x))))
    h = np.array([1.0, 1.0, 1.0, 1.0, -8.0, -8.0], np.float32)  # the far movers' own evidence
    e, e_swapped = float(energy(J, jnp.asarray(x), jnp.asarray(h))), float(energy(J, jnp.asarray(1 - x), jnp.asarray(h)))
    assert e_swapped - e == pytest.approx(4 + 16)
    res = solve(P, s, method="exact", field=h)
    assert np.asarray(res.labels).tolist() == x.tolist()
    # the orientation rule (larger mean size static) would call the movers static here; the field wins
    s_big_movers = np.array([1, 1, 1, 1, 50, 50], np.float32)
    assert np.asarray(solve(P, s_big_movers, method="exact").labels).tolist() == (1 - x).tolist()
    assert np.asarray(solve(P, s_big_movers, method="exact", field=h).labels).tolist() == x.tolist()


@settings(max_examples=40, deadline=None)
@given(problems())
def test_sequential_icm_never_raises_energy_and_ends_in_a_local_minimum(prob):
    P, s, mask, x, h = prob
    res = solve(P, s, method="icm", mask=mask, init=x, max_iter=50, field=h)
    J = paper_couplings(P, s, mask)
    hh = None if h is None else np.where(mask, h, 0.0)
    labels = np.asarray(res.labels)
    e_start, e_end = energy_np(J, x * mask, hh), energy_np(J, labels, hh)
    assert e_end <= e_start + 1e-3 * (1 + abs(e_start))
    assert np.isclose(float(res.energy), e_end, rtol=1e-4, atol=1e-3)
    assert int(res.status) == 0
    for i in np.flatnonzero(mask):  # no single flip lowers E by more than the tolerance
        y = labels.copy()
        y[i] = 1 - y[i]
        assert energy_np(J, y, hh) >= e_end - 1e-3 * (1 + abs(e_end))
    assert np.all(labels[~mask] == 0)


@settings(max_examples=25, deadline=None)
@given(problems(max_n=9))
def test_exact_matches_brute_force(prob):
    P, s, mask, _, h = prob
    res = solve(P, s, method="exact", mask=mask, field=h)
    J = paper_couplings(P, s, mask)
    hh = None if h is None else np.where(mask, h, 0.0)
    assert np.isclose(float(res.energy), brute_force(J, mask, hh), rtol=1e-4, atol=1e-3)
    assert np.isclose(float(res.energy), energy_np(J, np.asarray(res.labels), hh), rtol=1e-4, atol=1e-3)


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
    h = rng.normal(0, 1, size=(W, n)).astype(np.float32)
    init = (d.mean(axis=1) > 1.0).astype(np.int8)
    for method in ("icm", "exact", "seeded"):
        batch = solve(P, s, method=method, init=init, field=h)
        for w in range(W):
            one = solve(P[w], s[w], method=method, init=init[w], field=h[w])
            np.testing.assert_array_equal(np.asarray(batch.labels[w]), np.asarray(one.labels))
            np.testing.assert_allclose(float(batch.energy[w]), float(one.energy), rtol=1e-5)


def test_finish_orients_the_groups_only_where_the_swap_leaves_the_energy_unchanged():
    """The orientation rule may swap the groups only if E stays the same: a swap that lowers E
    would hand back a labelling the minimiser never descended to (the hypothesis test above
    once found ICM's local minimum swapped into one a single flip improves)."""
    from dynslam_jax.solvers.base import finish

    J = jnp.zeros((2, 2), jnp.float32)
    mask = jnp.ones(2, bool)
    sizes = jnp.asarray([5.0, 1.0], jnp.float32)  # group 1 has the larger mean size: swap wanted
    x = jnp.asarray([1, 0], jnp.int8)
    kept = finish(J, mask, sizes, x, 0, 0, jnp.asarray([1.0, -3.0], jnp.float32))  # the swap lowers E by 4
    np.testing.assert_array_equal(np.asarray(kept.labels), [1, 0])
    swapped = finish(J, mask, sizes, x, 0, 0, jnp.zeros(2, jnp.float32))  # E unchanged: oriented
    np.testing.assert_array_equal(np.asarray(swapped.labels), [0, 1])

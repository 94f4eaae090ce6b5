"""Every minimiser and baseline x a set of problems; exact vs brute force; batch vs loop."""

from __future__ import annotations

from functools import lru_cache, partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dynslam_jax import SOLVERS, ConfigError, Params, solve
from dynslam_jax.core.energy import couplings
from dynslam_jax.core.features import point_features
from dynslam_jax.solvers import BASELINES, INFEASIBLE, REGISTRY, solve_couplings
from dynslam_jax.solvers.seeded import seeded_expansion, seeds

from .reference import brute_force as _brute_force
from .reference import energy_np, icm_reference, orient

N = 12  # every test problem is padded to this size: one compilation per method
T = 4
SIGMA_MIN = 1e-3
METHODS = SOLVERS + BASELINES
DESCENT = ("icm", "icm_random", "icm_parallel")  # start from x0 and only ever lower E


# ------------------------------------------------------------------------------ problems


def from_d(d: np.ndarray, mask: np.ndarray, init_threshold: float = 1.0):
    """(J, mask, x0, sizes, d) of displacements d (T, N), the features' formulas in numpy."""
    d = np.where(mask[None], d, 0.0).astype(np.float64)
    P = 1.0 - np.mean(np.abs(d[:, :, None] - d[:, None, :]), axis=0)
    sigma = d.std(axis=0)
    s = np.where(mask, 1.0 / np.maximum(sigma, SIGMA_MIN), 0.0)
    pair = mask[:, None] & mask[None, :] & ~np.eye(len(mask), dtype=bool)
    safe = np.where(mask, s, 1.0)
    w = np.where(pair, P * safe[None, :] / safe[:, None], 0.0)
    x0 = (mask & (d.mean(0) > init_threshold)).astype(np.int8)
    return (w + w.T).astype(np.float32), mask, x0, s.astype(np.float32), d.astype(np.float32)


def problem_set():
    rng = np.random.default_rng(0)
    a = np.arange(1, T + 1)[:, None]
    stat = lambda k: 0.3 + 0.1 * rng.random((T, k))  # noqa: E731
    full = np.ones(N, bool)
    probs = {}
    probs["all_static"] = from_d(stat(N), full)
    probs["one_cluster"] = from_d(np.c_[stat(N - 3), 2.0 * a + 0.05 * rng.random((T, 3))], full)
    probs["two_clusters"] = from_d(
        np.c_[stat(N - 6), 1.5 * a + 0.05 * rng.random((T, 3)), 4.0 * a + 0.05 * rng.random((T, 3))], full)
    probs["empty"] = from_d(stat(N), np.zeros(N, bool))
    probs["single"] = from_d(stat(N), np.arange(N) == 4)
    probs["ties"] = from_d(np.full((T, N), 0.5), full)  # every player alike: all couplings equal
    return probs


PROBLEMS = problem_set()
NAMES = tuple(PROBLEMS)


def stack(probs):
    return tuple(np.stack([p[k] for p in probs]) for k in range(5))


def brute_force(J, mask, nonempty):
    return _brute_force(J, mask, None, nonempty)


@lru_cache(maxsize=None)
def batched(method: str, nonempty: bool):
    return jax.jit(jax.vmap(partial(solve_couplings, method=method,
                                    max_iter=REGISTRY[method].default_max_iter, nonempty=nonempty)))


@lru_cache(maxsize=None)
def single(method: str, nonempty: bool):
    return jax.jit(partial(solve_couplings, method=method, max_iter=REGISTRY[method].default_max_iter,
                           nonempty=nonempty))


def run_all(method, nonempty, probs=None):
    J, mask, x0, s, d = stack([PROBLEMS[k] for k in NAMES]) if probs is None else probs
    keys = jax.random.split(jax.random.PRNGKey(1), J.shape[0])
    res = batched(method, nonempty)(J, mask, x0, s, keys, d=d)
    return jax.tree_util.tree_map(np.asarray, res)


# --------------------------------------------------------------------------------- tests


def test_registry_lists_solvers_and_baselines_apart():
    assert set(SOLVERS) == {"icm", "icm_random", "icm_parallel", "mean_field", "relaxation", "seeded", "exact"}
    assert set(BASELINES) == {"kmeans", "threshold", "seeded_unpolished"}
    for name in SOLVERS:
        assert Params(solver=name).solver == name
    for name in BASELINES:  # the baselines are one flag away: what the energy adds over them
        assert Params(solver=name).solver == name
    with pytest.raises(ConfigError):
        Params(solver="nope")
    with pytest.raises(ConfigError):
        Params.from_dict({"nonempty": "yes"})
    assert Params.from_dict({"nonempty": True}).nonempty is True


def test_every_declared_method_has_its_code_and_nothing_else_is_registered():
    from dynslam_jax.solvers import METHODS

    assert list(REGISTRY) == list(METHODS)  # api imports every method's module
    for name, method in METHODS.items():
        entry = REGISTRY[name]
        assert (entry.kind, entry.max_n, entry.default_max_iter, entry.needs_d, entry.doc) == (
            method.kind, method.max_n, method.default_max_iter, method.needs_d, method.doc)
    assert SOLVERS + BASELINES == tuple(n for n in METHODS if METHODS[n].kind == "solver") + tuple(
        n for n in METHODS if METHODS[n].kind == "baseline")


def test_what_a_method_reads_decides_what_is_inert():
    # the method's declared needs, not its name: a start, sweeps, the energy
    assert "init" not in Params(solver="icm").inert() and "init" in Params(solver="seeded").inert()
    assert "max_sweeps" not in Params(solver="icm_random").inert() and "max_sweeps" in Params(solver="exact").inert()
    assert "pair_weight" in Params(solver="kmeans").inert() and "pair_weight" not in Params(solver="seeded_unpolished").inert()
    assert "init_threshold" not in Params(solver="threshold").inert()


@pytest.mark.parametrize("nonempty", [False, True])
def test_exact_matches_brute_force_on_the_problem_set(nonempty):
    res = run_all("exact", nonempty)
    for k, name in enumerate(NAMES):
        J, mask = PROBLEMS[name][0], PROBLEMS[name][1]
        want = brute_force(J, mask, nonempty)
        assert energy_np(J, res.labels[k]) == pytest.approx(want, rel=1e-5, abs=1e-3), name
        assert res.energy[k] == pytest.approx(want, rel=1e-5, abs=1e-3), name


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), nonempty=st.booleans())
def test_exact_matches_brute_force_on_random_couplings(seed, nonempty):
    rng = np.random.default_rng(seed)
    n_players = int(rng.integers(0, 10))
    mask = np.zeros(N, bool)
    mask[rng.choice(N, n_players, replace=False)] = True
    P = rng.normal(0.0, 1.0, (N, N))
    s = rng.uniform(0.1, 10.0, N)
    J = np.asarray(couplings(jnp.asarray(P, jnp.float32), jnp.asarray(s, jnp.float32), jnp.asarray(mask)))
    res = solve(P, s, method="exact", mask=mask, nonempty=nonempty)
    want = brute_force(J, mask, nonempty)
    assert float(res.energy) == pytest.approx(want, rel=1e-5, abs=1e-4)
    if nonempty and n_players >= 2:
        ones = int(np.asarray(res.labels)[mask].sum())
        assert 0 < ones < n_players


@pytest.mark.parametrize("nonempty", [False, True])
@pytest.mark.parametrize("method", METHODS)
def test_every_method_on_the_problem_set(method, nonempty):
    res = run_all(method, nonempty)
    assert np.all(np.isfinite(res.energy))
    for k, name in enumerate(NAMES):
        J, mask, x0 = PROBLEMS[name][:3]
        lab = res.labels[k]
        assert set(np.unique(lab)) <= {0, 1} and np.all(lab[~mask] == 0), name
        assert res.energy[k] == pytest.approx(energy_np(J, lab), rel=1e-5, abs=1e-3)
        n = int(mask.sum())
        if nonempty:
            ones = int(lab[mask].sum())
            assert (0 < ones < n) if n >= 2 else res.status[k] == INFEASIBLE, name
        if method in SOLVERS:  # the easy problems are solved exactly by every minimiser
            assert res.energy[k] == pytest.approx(brute_force(J, mask, nonempty), rel=1e-5, abs=1e-3), name
        if method in DESCENT and not nonempty:
            e0 = energy_np(J, x0)
            assert res.energy[k] <= e0 + 1e-3 + 1e-6 * abs(e0), name
    if method in SOLVERS and not nonempty:
        # the one moving cluster is found (dynamic = group 1, the smaller mean size)
        lab = res.labels[NAMES.index("one_cluster")]
        assert lab.tolist() == [0] * (N - 3) + [1] * 3


@pytest.mark.parametrize("method", METHODS)
def test_vmapped_batch_equals_per_window_loop(method):
    probs = stack([PROBLEMS[k] for k in NAMES])
    keys = jax.random.split(jax.random.PRNGKey(3), len(NAMES))
    for nonempty in (False, True):
        res = batched(method, nonempty)(*probs[:4], keys, d=probs[4])
        for k in range(len(NAMES)):
            one = single(method, nonempty)(*(a[k] for a in probs[:4]), keys[k], d=probs[4][k])
            np.testing.assert_array_equal(np.asarray(res.labels[k]), np.asarray(one.labels))
            np.testing.assert_allclose(float(res.energy[k]), float(one.energy), rtol=1e-6, atol=1e-4)
            assert int(res.iterations[k]) == int(one.iterations)
            assert int(res.status[k]) == int(one.status)


def random_problems(seed, batch=len(NAMES)):  # the problem set's batch: no recompiling
    """Random windows of displacements: statics, a few movers, random masks and starts."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(batch):
        d = 0.2 + 0.8 * rng.random((T, N))
        movers = rng.random(N) < 0.3
        d[:, movers] += rng.uniform(0.5, 3.0, movers.sum()) * np.arange(1, T + 1)[:, None]
        mask = rng.random(N) < 0.9
        J, mask, _, s, d = from_d(d, mask)
        x0 = (mask & (rng.random(N) < 0.5)).astype(np.int8)
        out.append((J, mask, x0, s, d))
    return stack(out)


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_descent_methods_never_end_above_the_start(seed):
    probs = random_problems(seed)
    e0 = [energy_np(J, x) for J, x in zip(probs[0], probs[2])]
    for method in DESCENT:
        res = run_all(method, False, probs)
        assert np.all(res.energy <= np.asarray(e0) + 1e-3 + 1e-6 * np.abs(e0)), method


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_minimisers_reach_single_flip_minima_and_exact_is_lowest(seed):
    probs = random_problems(seed)
    J = probs[0]
    e_exact = run_all("exact", False, probs).energy
    for method in SOLVERS:
        res = run_all(method, False, probs)
        assert np.all(res.energy >= e_exact - 1e-3 - 1e-5 * np.abs(e_exact)), method
        for k in range(J.shape[0]):  # no single flip of a player lowers E (all but exact polish)
            x = res.labels[k]
            sigma = 2.0 * x - 1.0
            gains = sigma * (J[k].astype(np.float64) @ sigma)
            tol = 1e-6 * np.abs(J[k]).sum(1) + 1e-3
            assert np.all(gains[probs[1][k]] >= -tol[probs[1][k]]), method


def test_icm_equals_the_plain_loop():
    probs = random_problems(7)
    res = run_all("icm", False, probs)
    for k in range(len(NAMES)):
        J, mask, x0, s = (a[k] for a in probs[:4])
        np.testing.assert_array_equal(res.labels[k], orient(icm_reference(J, mask, x0), mask, s))


def seeded_reference(J, mask, d):
    """The seeded expansion as a plain loop (numpy)."""
    static0 = mask & np.all(d <= 1.0, axis=0)
    dynamic0 = mask & np.all(d > 1.0, axis=0) & ~static0
    x = dynamic0.astype(np.int8)
    placed = static0 | dynamic0
    mass = np.abs(J).sum(1)
    mass = np.where(mass > 0, mass, 1.0)
    while np.any(mask & ~placed):
        cost0 = J @ (placed & (x == 1))
        cost1 = J @ (placed & (x == 0))
        conf = np.where(mask & ~placed, np.abs(cost0 - cost1) / mass, -1.0)
        i = int(np.argmax(conf))
        x[i] = int(cost1[i] < cost0[i])
        placed[i] = True
    return x


def test_seeded_expansion_equals_the_plain_loop():
    probs = random_problems(11)
    def expand(J, mask, d):
        return seeded_expansion(J, mask, *seeds(mask, d))

    xs, counts = jax.jit(jax.vmap(expand))(*(jnp.asarray(probs[k]) for k in (0, 1, 4)))
    for k in range(len(NAMES)):
        J, mask, _, s, d = (a[k] for a in probs)
        x, count = xs[k], counts[k]
        np.testing.assert_array_equal(np.asarray(x), seeded_reference(J.astype(np.float64), mask, d))
        seeded0 = mask & (np.all(d <= 1.0, 0) | np.all(d > 1.0, 0))
        assert int(count) == int((mask & ~seeded0).sum())


def test_kmeans_equals_the_plain_loop():
    probs = random_problems(5)
    res = run_all("kmeans", False, probs)
    for k in range(len(NAMES)):
        _, mask, _, s, d = (a[k] for a in probs)
        f = d.T.astype(np.float64)
        mean = f.mean(1)
        c = np.stack([f[np.argmin(np.where(mask, mean, np.inf))], f[np.argmax(np.where(mask, mean, -np.inf))]])
        x = mask & (((f - c[1]) ** 2).sum(1) < ((f - c[0]) ** 2).sum(1))
        for _ in range(50):
            c = np.stack([f[mask & ~x].mean(0) if np.any(mask & ~x) else c[0],
                          f[x].mean(0) if np.any(x) else c[1]])
            new = mask & (((f - c[1]) ** 2).sum(1) < ((f - c[0]) ** 2).sum(1))
            if np.array_equal(new, x):
                break
            x = new
        np.testing.assert_array_equal(res.labels[k], orient(x.astype(np.int8), mask, s))


def degenerate_problems():
    """Windows of identical points (zero displacement, zero spread) and of zero-spread movers."""
    num = Params.paper(gate_radius_m=1.0, delta0_m=0.05, delta_per_m=0.0, sigma_min=SIGMA_MIN, init_threshold=1.0).numeric()
    q = np.zeros((N, 2), np.float32)
    out = []
    for shift in (0.0, 0.3):  # all points at one place; then half of them jump by 0.3 m
        p = np.repeat(q[None], T, axis=0)
        p[:, N // 2:] += shift
        f = point_features(jnp.asarray(q), jnp.ones(N, bool), jnp.asarray(p), jnp.ones((T, N), bool),
                           jnp.zeros(T, jnp.float32), num)
        J = couplings(f.propensity, f.sizes, f.player)
        x0 = (f.player & (f.mean_d > 1.0)).astype(jnp.int8)
        out.append(tuple(np.asarray(a) for a in (J, f.player, x0, f.sizes, f.d)))
    return stack((out * len(NAMES))[: len(NAMES)])  # the problem set's batch: no recompiling


@pytest.mark.parametrize("method", METHODS)
def test_no_nan_on_degenerate_windows(method):
    probs = degenerate_problems()
    assert np.all(np.isfinite(probs[0]))
    for nonempty in (False, True):
        res = run_all(method, nonempty, probs)
        assert np.all(np.isfinite(res.energy)), method
        assert set(np.unique(res.labels)) <= {0, 1}


def test_solve_api_checks_and_batches():
    J, mask, x0, s, d = stack([PROBLEMS[k] for k in NAMES])
    P = np.ones((len(NAMES), N, N), np.float32)
    with pytest.raises(ConfigError):
        solve(P, s, method="kmeans")  # needs the displacements
    with pytest.raises(ConfigError):
        solve(P, s, method="nope")
    res = solve(P, s, method="seeded", mask=mask, d=d, nonempty=True)
    assert res.labels.shape == (len(NAMES), N) and res.energy.shape == (len(NAMES),)


def test_pipeline_takes_the_solver_and_the_constraint():
    from dynslam_jax import classify_log
    from dynslam_jax.sim import demo_scene

    assert Params().solver == "seeded" and Params().nonempty is False
    log = demo_scene(n_scans=12, n_beams=30).log  # (the pose refinement's shapes: those of other tests)
    res = classify_log(log, Params(window=5, nonempty=True, chunk_windows=16, map_labels=False))
    assert res.labels.shape == (12, 30) and np.all(np.isfinite(res.energy))
    assert np.all((res.status == INFEASIBLE) == (res.n_players < 2))


# ------------------------------------------------------------------------------ each method's own dynamics


def _two_clusters_with_a_field():
    """Two tight clusters of 4 (J = 4 inside, 0.5 across); the field wants cluster A dynamic
    (h = -3) and B static (+3). From all static every single flip raises E (+11), so single-flip
    descent is stuck at E = 0 while the minimum, A dynamic, has E = -4."""
    n = 8
    J = np.zeros((n, n), np.float32)
    for grp in (range(0, 4), range(4, 8)):
        for i in grp:
            for j in grp:
                if i != j:
                    J[i, j] = 4.0
    J[:4, 4:] = J[4:, :4] = 0.5
    h = np.array([-3.0] * 4 + [3.0] * 4, np.float32)
    return jnp.asarray(J), jnp.ones(n, bool), jnp.zeros(n, jnp.int8), jnp.asarray(h)


def test_single_flips_are_stuck_on_the_two_cluster_problem():
    from dynslam_jax.solvers.icm import _descend

    J, mask, x0, h = _two_clusters_with_a_field()
    x, _, status = _descend(J, mask, x0, None, 10, False, False, field=h)
    assert np.asarray(x).tolist() == [0] * 8 and int(status) == 0
    assert _brute_force(np.asarray(J), np.ones(8, bool), np.asarray(h)) == pytest.approx(-4.0)


def test_mean_field_annealing_itself_escapes_the_single_flip_minimum():
    """The annealed marginals, rounded and before any polish, are the minimum (without the
    annealing loop they would be the start)."""
    from dynslam_jax.solvers.mean_field import anneal

    J, mask, x0, h = _two_clusters_with_a_field()
    q = np.asarray(anneal(J, mask, x0, 100, h))
    assert ((q > 0.5).astype(int)).tolist() == [1, 1, 1, 1, 0, 0, 0, 0]
    assert np.all(np.abs(q - 0.5) > 0.4)  # annealed to near 0 / 1


def test_the_annealed_relaxation_itself_escapes_the_single_flip_minimum():
    from dynslam_jax.solvers.relaxation import relax

    J, mask, x0, h = _two_clusters_with_a_field()
    z = np.asarray(relax(J, mask, x0, 200, h))
    assert ((z > 0).astype(int)).tolist() == [1, 1, 1, 1, 0, 0, 0, 0]


def test_parallel_flips_themselves_descend():
    """From a start with half the players wrong, the parallel steps alone reach the minimum in a
    few steps (each step flips several players at once; a single-flip order needs more)."""
    from dynslam_jax.solvers.parallel import parallel_descent

    J, mask, _, h = _two_clusters_with_a_field()
    x1 = jnp.asarray([1, 0, 1, 0, 1, 0, 1, 0], jnp.int8)
    x, steps, done = parallel_descent(J, mask, x1, 1000, False, h)
    assert np.asarray(x).tolist() == [1, 1, 1, 1, 0, 0, 0, 0] and bool(done)
    assert 1 <= int(steps) < 4


@pytest.mark.parametrize("method", SOLVERS)
def test_every_solver_takes_exactly_the_documented_arguments(method):
    """solve(P, s) alone, with init, with mask, with a field: every minimiser, no displacements."""
    rng = np.random.default_rng(4)
    n = 10
    d = rng.gamma(1.0, 1.0, size=(4, n))
    P = (1.0 - np.abs(d[:, :, None] - d[:, None, :]).mean(axis=0)).astype(np.float32)
    s = rng.uniform(0.5, 3.0, n).astype(np.float32)
    mask = rng.random(n) < 0.8
    init = (d.mean(axis=0) > 1.0).astype(np.int8)
    for kw in ({}, {"init": init}, {"mask": mask}, {"mask": mask, "init": init, "field": rng.normal(0, 1, n)}):
        res = solve(P, s, method=method, **kw)
        lab = np.asarray(res.labels)
        assert lab.shape == (n,) and set(np.unique(lab)) <= {0, 1}
        J = np.asarray(couplings(jnp.asarray(P), jnp.asarray(s), jnp.asarray(kw.get("mask", np.ones(n, bool)))))
        h = None if "field" not in kw else np.where(kw["mask"], kw["field"], 0.0)
        assert float(res.energy) == pytest.approx(energy_np(J, lab, h), rel=1e-4, abs=1e-3)

"""The enumerated landscape against brute force, on random couplings and real/synthetic windows."""

from __future__ import annotations

import itertools

import jax.numpy as jnp
import numpy as np
import pytest

from dynslam_jax import Params, solve
from dynslam_jax import landscape as L
from dynslam_jax.core.energy import couplings, energy
from dynslam_jax.errors import ConfigError, InputError


def random_J(n, seed):
    rng = np.random.default_rng(seed)
    P = 1.0 - rng.uniform(0, 2.0, (n, n))
    P = (P + P.T) / 2
    s = rng.uniform(0.5, 3.0, n)
    return P, s, L.couplings_np(P, s)


def brute_energies(J):
    n = J.shape[0]
    out = []
    for code in range(1 << n):
        x = [(code >> i) & 1 for i in range(n)]
        out.append(sum(J[i, j] for i in range(n) for j in range(i + 1, n) if x[i] != x[j]))
    return np.array(out)


def test_couplings_and_energy_match_the_package():
    P, s, J = random_J(7, 0)
    Jj = np.asarray(couplings(jnp.asarray(P, jnp.float32), jnp.asarray(s, jnp.float32), jnp.ones(7, bool)))
    np.testing.assert_allclose(J, Jj, rtol=1e-5)
    x = np.array([0, 1, 1, 0, 1, 0, 0], np.int8)
    assert L.energy_np(J, x) == pytest.approx(float(energy(jnp.asarray(J, jnp.float32), jnp.asarray(x))), rel=1e-5)


@pytest.mark.parametrize("n,seed", [(1, 0), (5, 1), (8, 2)])
def test_enumerate_energies_is_brute_force(n, seed):
    _, _, J = random_J(n, seed)
    E = L.enumerate_energies(J)
    np.testing.assert_allclose(E, brute_energies(J), rtol=1e-12, atol=1e-12)
    full = (1 << n) - 1
    np.testing.assert_allclose(E, E[np.arange(1 << n) ^ full])  # swapping the groups
    assert E[0] == 0.0


def test_codes_and_hamming():
    x = np.array([[1, 0, 1, 1], [0, 0, 0, 0]], np.int8)
    c = L.labels_to_code(x)
    assert list(c) == [13, 0]
    np.testing.assert_array_equal(L.code_to_labels(c, 4), x)
    assert list(L.hamming(c, 0, 4, up_to_swap=False)) == [3, 0]
    assert list(L.hamming(c, 0, 4)) == [1, 0]  # 1101 is one flip from 1111, the same partition as 0000
    for a, b in itertools.product(range(16), repeat=2):
        h = sum(((a >> i) & 1) != ((b >> i) & 1) for i in range(4))
        assert L.hamming(a, b, 4, up_to_swap=False) == h


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_minima_and_basins_by_brute_force(seed):
    n = 8
    _, _, J = random_J(n, seed)
    E = brute_energies(J)
    tol = 1e-9 * np.abs(E).max()
    mins = L.local_minima(L.enumerate_energies(J), n)
    basin = L.descent_basins(L.enumerate_energies(J), n)
    for c in range(1 << n):
        nbrs = [c ^ (1 << i) for i in range(n)]
        assert mins[c] == all(E[m] >= E[c] - tol for m in nbrs)
        cur = c  # walk steepest descent by hand
        while True:
            best = min(nbrs_of := [cur ^ (1 << i) for i in range(n)], key=lambda m: (E[m], nbrs_of.index(m)))
            if E[best] < E[cur] - tol:
                cur = best
            else:
                break
        assert basin[c] == cur
        assert mins[basin[c]]
    ls = L.landscape(J)
    assert ls.basin_size.sum() == 1 << n
    assert ls.ground_energy == pytest.approx(E.min())
    assert np.all(np.diff(ls.minima_energy) >= 0) and np.all(ls.minima >> (n - 1) == 0)
    assert ls.minima[0] == ls.ground


def test_trivial_wins_when_every_coupling_is_positive():
    P = np.full((6, 6), 0.7)
    ls = L.landscape(L.couplings_np(P, np.ones(6)))
    assert ls.trivial_wins and ls.ground == 0 and ls.ground_energy == 0.0
    assert list(ls.minima) == [0] and ls.basin_size[0] == 64
    _, _, J = random_J(6, 0)  # many negative couplings: a split is lower
    assert not L.landscape(J).trivial_wins


def test_small_window_of_a_synthetic_scene_and_exact_solver_agree():
    from dynslam_jax.sim import make_scene

    sc = make_scene("office", 1, n_scans=30)
    w = L.small_window(sc.log, 10, Params.paper(), n_players=10, truth=sc.truth, seed=2)
    assert w.P.shape == (10, 10) and w.d.shape == (20, 10) and w.J.shape == (10, 10)
    assert np.all(w.sizes > 0) and np.all(np.isin(w.truth, [0, 1]))
    assert np.array_equal(w.truth, sc.truth[10, w.beams])
    assert np.array_equal(w.x0, (w.mean_d > 1.0).astype(np.int8))
    ls = L.landscape(w.J)
    r = solve(w.P, w.sizes, method="exact")
    assert float(r.energy) == pytest.approx(ls.ground_energy, rel=1e-4, abs=1e-3)
    stacked = L.stack_windows([w, L.small_window(sc.log, 12, Params.paper(), n_players=10, seed=1)])
    assert stacked.P.shape == (2, 10, 10) and list(stacked.scan) == [10, 12]


def test_solver_trajectory_reruns_with_bounds():
    from dynslam_jax.sim import make_scene

    sc = make_scene("crowd", 1, n_scans=30)
    ws = L.stack_windows([L.small_window(sc.log, k, Params.paper(), n_players=12, truth=sc.truth, seed=k)
                          for k in (5, 15)])
    e, it, st = L.solver_trajectory(ws, "icm", [1, 2, 10])
    assert e.shape == (3, 2)
    assert np.all(np.diff(e, axis=0) <= 1e-3 * np.abs(e).max())  # ICM never rises
    final = solve(ws.P, ws.sizes, method="icm", init=ws.x0, max_iter=10, d=ws.d)
    np.testing.assert_array_equal(e[-1], np.asarray(final.energy))
    assert np.all(it[0] <= 1)
    with pytest.raises(ConfigError):
        L.solver_trajectory(ws, "icm", [0])


def test_small_window_errors(tmp_path, monkeypatch):
    from dynslam_jax.sim import make_scene

    sc = make_scene("office", 1, n_scans=30)
    with pytest.raises(ConfigError):
        L.small_window(sc.log, 10, Params.paper(), n_players=21)
    with pytest.raises(InputError):
        L.small_window(sc.log, 99, Params.paper())
    with pytest.raises(InputError):
        L.small_window(sc.log, 10, Params.paper(gate_radius_m=1e-6), n_players=5)
    (tmp_path / "x.log").write_text("")
    monkeypatch.setenv("DYNSLAM_DATA", str(tmp_path))
    assert L.find_data("x.log") == tmp_path / "x.log"
    with pytest.raises(InputError):
        L.find_data("missing.log")


def test_find_data_searches_shared_data_above(tmp_path, monkeypatch):
    monkeypatch.delenv("DYNSLAM_DATA", raising=False)
    (tmp_path / "shared" / "data").mkdir(parents=True)
    (tmp_path / "shared" / "data" / "y.log").write_text("")
    deep = tmp_path / "wt" / "repo" / "notebooks"
    deep.mkdir(parents=True)
    assert L.find_data("y.log", deep) == tmp_path / "shared" / "data" / "y.log"

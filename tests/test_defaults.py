"""The shipped defaults: produced by experiments/make_defaults.py, and earning their keep."""

import json
from pathlib import Path

import pytest

from dynslam_jax import Params, classify
from dynslam_jax.metrics import score
from dynslam_jax.sim import make_scene
from dynslam_jax.tune import DEFAULT_TUNED

ROOT = Path(__file__).resolve().parent.parent


def test_the_defaults_are_the_output_of_make_defaults():
    shipped = json.loads((ROOT / "experiments" / "results" / "defaults.json").read_text())
    assert set(shipped) == set(DEFAULT_TUNED)
    d = Params()
    for name, value in shipped.items():
        assert getattr(d, name) == pytest.approx(value, rel=1e-6, abs=1e-9), name


def test_the_map_defaults_are_the_output_of_make_map_defaults():
    from dynslam_jax.tune import MAP_TUNED

    shipped = json.loads((ROOT / "experiments" / "results" / "map_defaults.json").read_text())
    assert set(shipped) == set(MAP_TUNED)
    d = Params()
    for name, value in shipped.items():
        assert getattr(d, name) == pytest.approx(value, rel=1e-6, abs=1e-9), name


def test_the_cloud_preset_is_the_choice_of_compare_3d():
    """Params.clouds() holds what experiments/compare_3d.py chose on its training seeds."""
    shipped = json.loads((ROOT / "experiments" / "results" / "clouds_preset.json").read_text())
    d = Params.clouds()
    assert shipped
    for name, value in shipped.items():
        assert getattr(d, name) == (pytest.approx(value, rel=1e-6, abs=1e-9) if isinstance(value, float) else value), name


def test_dynslam_tune_runs_make_defaults_by_default():
    """`dynslam tune --start paper` with its default options is the run make_defaults ships."""
    import inspect
    import sys

    sys.path.insert(0, str(ROOT / "experiments"))
    try:
        import make_defaults
    finally:
        sys.path.pop(0)
    from dynslam_jax.cli import tune

    opts = {n: p.default.default for n, p in inspect.signature(tune).parameters.items()}
    assert opts["steps"] == make_defaults.STEPS and opts["batch"] == make_defaults.BATCH
    assert opts["lr"] == make_defaults.LR and opts["every"] == make_defaults.EVERY
    assert [int(s) for s in opts["seeds"].split(",")] == list(make_defaults.TRAIN)
    assert opts["scenes"] == ""  # the default list, which is make_defaults' training families
    from dynslam_jax.sim import SCENES
    from dynslam_jax.tune import TRAIN_SCENES

    assert set(TRAIN_SCENES) <= set(SCENES) and "furnished" not in TRAIN_SCENES


@pytest.mark.parametrize("family,seed,n_scans", [("turning", 21, 80), ("crowd", 21, 60)])
def test_the_energy_beats_its_own_start_with_the_defaults(family, seed, n_scans):
    """Seeds the defaults were not chosen on: minimising the energy must do clearly better than
    the threshold start it begins from (replacing the solver by the start fails this test)."""
    sc = make_scene(family, seed, n_scans=n_scans)
    defaults = score(sc.truth, classify(sc.log))
    start = score(sc.truth, classify(sc.log, solver="threshold"))
    assert defaults.aa >= 0.99, defaults
    assert defaults.aa >= start.aa + 0.004, (defaults.aa, start.aa)

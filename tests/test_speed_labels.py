"""The speed work of issue 15 changed no label: the labels of the code before it, recorded.

``tests/data/speed_labels.json`` holds, for robotdata1, run_1 and robotdata5, a hash of the
labels of three configurations -- the issue's TARGET (scan-to-scan poses, normalised pairs,
field 3, coherence 1), ``Params.paper()`` and TARGET with other numbers (delta0 5 cm, field 1,
coherence 0.5, contrast 2, threshold 1.5, propensity cap 3: the same compiled program, other
values) -- and a hash of TARGET's refined poses (float64, bit for bit), computed by the
code of commit 3cd91dc, and recorded anew twice since: when the scan-to-scan alignment's normal
equations became explicit sums (the defaults' labels of 39 / 55 / 9 beams of the three logs moved by the
rounding; the paper configuration's hashes did not change), and when a foot clamped to a segment's
end became that endpoint exactly (``core/projective``; the defaults' labels of 22 / 24 / 5 beams moved,
the map labels' of 376 / 85 / 22, the paper configuration's none). Every parameter of each
configuration is stored, so the test keeps testing the same configurations when the defaults move. ``speed_labels_scene.npz`` holds the
labels themselves for a generated scene. A change that is meant to change labels records
anew: ``python tests/test_speed_labels.py --record``.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "data" / "speed_labels.json"
SCENE = HERE / "data" / "speed_labels_scene.npz"
LOGS = ("robotdata1", "run_1", "robotdata5")


def digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


def _configs(ref: dict):
    from dynslam_jax import Params

    return {name: Params.from_dict(fields, source=f"{REFERENCE.name}:{name}") for name, fields in ref["params"].items()}


def _scene_log():
    from dynslam_jax.sim import demo_scene

    return demo_scene(n_scans=120, seed=7).log


@pytest.fixture(scope="module")
def reference():
    return json.loads(REFERENCE.read_text())


@pytest.mark.parametrize("name", LOGS)
def test_real_log_labels_and_poses_unchanged(name, reference):
    from tests.conftest import DATA, missing_data
    from dynslam_jax import classify_log, read_log
    from dynslam_jax.poses import prepare_log

    reason = missing_data((f"{name}.log",))
    if reason:
        pytest.skip(reason)
    log = read_log(DATA / f"{name}.log")
    configs = _configs(reference)
    assert digest(prepare_log(log, configs["target"]).laser_poses) == reference["refined_poses"][name]
    for cname, params in configs.items():
        got = digest(classify_log(log, params.replace(map_labels=False)).labels)
        assert got == reference["labels"][f"{name}/{cname}"], f"{name}, {cname}: the labels changed"


def test_generated_scene_labels_unchanged(reference):
    from dynslam_jax import classify_log
    from dynslam_jax.poses import prepare_log

    want = np.load(SCENE)
    log = _scene_log()
    configs = _configs(reference)
    np.testing.assert_array_equal(prepare_log(log, configs["target"]).laser_poses, want["poses"])
    for cname, params in configs.items():
        got = classify_log(log, params.replace(map_labels=False)).labels
        assert got.shape == want[cname].shape
        changed = int((got != want[cname]).sum())
        assert changed == 0, f"{cname}: {changed} labels of the generated scene changed"


def record() -> None:
    """Write the reference files from the code as it is now (all parameters of each
    configuration kept from the current reference)."""
    sys.path.insert(0, str(HERE.parent))
    from tests.conftest import DATA
    from dynslam_jax import classify_log, read_log
    from dynslam_jax.poses import prepare_log

    ref = json.loads(REFERENCE.read_text())
    configs = _configs(ref)
    ref["labels"], ref["refined_poses"] = {}, {}
    for name in LOGS:
        log = read_log(DATA / f"{name}.log")
        ref["refined_poses"][name] = digest(prepare_log(log, configs["target"]).laser_poses)
        for cname, params in configs.items():
            ref["labels"][f"{name}/{cname}"] = digest(classify_log(log, params.replace(map_labels=False)).labels)
    import subprocess

    ref["recorded_at"] = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                        cwd=HERE).stdout.strip()
    REFERENCE.write_text(json.dumps(ref, indent=1, sort_keys=True) + "\n")
    log = _scene_log()
    np.savez_compressed(SCENE, poses=prepare_log(log, configs["target"]).laser_poses,
                        **{cname: classify_log(log, p).labels for cname, p in configs.items()})


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/test_speed_labels.py --record")
    record()

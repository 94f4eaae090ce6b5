"""The speed work of issue 15 changed no label: the labels of the code before it, recorded.

``tests/data/speed_labels.json`` holds three configurations -- the issue's TARGET (scan-to-scan
poses, normalised pairs, field 3, coherence 1), ``Params.paper()`` and TARGET with other numbers
(delta0 5 cm, field 1, coherence 0.5, contrast 2, threshold 1.5, propensity cap 3: the same
compiled program, other values), every parameter of each stored, so the test keeps testing the
same configurations when the defaults move -- and the machine they were recorded on.
``speed_labels_real.npz`` holds their labels on robotdata1, run_1 and robotdata5 and TARGET's
refined poses (float64); ``speed_labels_scene.npz`` the same for a generated scene. First
recorded by the code of commit 3cd91dc, and anew since when the scan-to-scan alignment's normal
equations became explicit sums (the defaults' labels of 39 / 55 / 9 beams of the three logs moved
by the rounding; the paper configuration's did not change), when a foot clamped to a segment's end
became that endpoint exactly (``core/projective``; the defaults' labels of 22 / 24 / 5 beams moved,
the paper configuration's none), and on another machine (XLA compiles for the host's CPU, so its
rounding follows the CPU's instruction set: from a Xeon to an AMD EPYC, every label of the three
logs and the scene stayed, the refined poses' last bits moved, the scene's by up to 5e-7 m).

On the machine of the recording (:func:`dynslam_jax.executables.host_fingerprint`: the CPU's
kind and features) every label and pose must be equal bit for bit. On another machine the
programs are other binaries, so only rounding is allowed: at most :data:`ROUNDING_SHARE` of the
returns labelled otherwise, poses within :data:`POSE_TOL` (the stream's pairs aligned alone and
in a batch of 32, a change of rounding alone, end up to 2 mm and 0.2 mrad apart). A change that
is meant to change labels records anew: ``python tests/test_speed_labels.py --record``.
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
REAL = HERE / "data" / "speed_labels_real.npz"
SCENE = HERE / "data" / "speed_labels_scene.npz"
LOGS = ("robotdata1", "run_1", "robotdata5")
#: On a machine other than the recording's: the share of returns whose label may differ, and how
#: far the refined poses may (metres, radians)
ROUNDING_SHARE = 1e-3
POSE_TOL = (5e-3, 5e-3)


def digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


def _recorded_here(reference: dict) -> bool:
    from dynslam_jax.executables import host_fingerprint

    return reference.get("recorded_on") == host_fingerprint()


def check_same(got_labels: dict, got_poses: np.ndarray, want, prefix: str, exact: bool) -> None:
    """The labels (config -> (n_scans, n_beams) int8) and refined poses of one log against the
    recorded ``want`` (arrays ``<prefix>poses`` and ``<prefix><config>``): equal bit for bit where
    ``exact``, else within the rounding of another machine (module docstring)."""
    poses = want[f"{prefix}poses"]
    if exact:
        np.testing.assert_array_equal(got_poses, poses)
    else:
        err = np.abs(got_poses - poses)
        err[:, 2] = np.abs((got_poses[:, 2] - poses[:, 2] + np.pi) % (2 * np.pi) - np.pi)
        assert err[:, :2].max() <= POSE_TOL[0] and err[:, 2].max() <= POSE_TOL[1], f"{prefix}poses: {err.max(0)}"
    for cname, got in got_labels.items():
        ref = want[f"{prefix}{cname}"]
        assert got.shape == ref.shape
        changed = int((got != ref).sum())
        allowed = 0 if exact else int(ROUNDING_SHARE * (ref >= 0).sum())
        assert changed <= allowed, f"{prefix}{cname}: {changed} labels changed ({allowed} allowed)"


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
    labels = {c: classify_log(log, p.replace(map_labels=False)).labels for c, p in configs.items()}
    check_same(labels, prepare_log(log, configs["target"]).laser_poses, np.load(REAL), f"{name}/",
               _recorded_here(reference))


def test_generated_scene_labels_unchanged(reference):
    from dynslam_jax import classify_log
    from dynslam_jax.poses import prepare_log

    log = _scene_log()
    configs = _configs(reference)
    labels = {c: classify_log(log, p.replace(map_labels=False)).labels for c, p in configs.items()}
    check_same(labels, prepare_log(log, configs["target"]).laser_poses, np.load(SCENE), "",
               _recorded_here(reference))


def test_a_few_labels_or_a_pose_moved_are_told_apart_from_rounding():
    want = {"poses": np.zeros((4, 3)), "a": np.zeros((4, 1000), np.int8)}
    got = want["a"].copy()
    got[0, :3] = 1
    check_same({"a": got}, want["poses"] + 1e-4, want, "", exact=False)  # 3 of 4,000 returns: rounding
    with pytest.raises(AssertionError):
        check_same({"a": got}, want["poses"], want, "", exact=True)
    got[1, :10] = 1
    with pytest.raises(AssertionError, match="13 labels changed"):
        check_same({"a": got}, want["poses"], want, "", exact=False)
    with pytest.raises(AssertionError, match="poses"):
        check_same({}, want["poses"] + 0.01, want, "", exact=False)


def record() -> None:
    """Write the reference files from the code as it is now, on this machine (all parameters of
    each configuration kept from the current reference)."""
    sys.path.insert(0, str(HERE.parent))
    from tests.conftest import DATA
    from dynslam_jax import classify_log, read_log
    from dynslam_jax.executables import host_fingerprint
    from dynslam_jax.poses import prepare_log

    ref = json.loads(REFERENCE.read_text())
    for old in ("labels", "refined_poses"):  # (hashes, before the arrays)
        ref.pop(old, None)
    configs = _configs(ref)
    real = {}
    for name in LOGS:
        log = read_log(DATA / f"{name}.log")
        real[f"{name}/poses"] = prepare_log(log, configs["target"]).laser_poses
        for cname, params in configs.items():
            real[f"{name}/{cname}"] = classify_log(log, params.replace(map_labels=False)).labels
    import subprocess

    ref["recorded_at"] = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                        cwd=HERE).stdout.strip()
    ref["recorded_on"] = host_fingerprint()
    ref["digests"] = {k: digest(v) for k, v in sorted(real.items())}
    REFERENCE.write_text(json.dumps(ref, indent=1, sort_keys=True) + "\n")
    np.savez_compressed(REAL, **real)
    log = _scene_log()
    np.savez_compressed(SCENE, poses=prepare_log(log, configs["target"]).laser_poses,
                        **{cname: classify_log(log, p).labels for cname, p in configs.items()})


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/test_speed_labels.py --record")
    record()

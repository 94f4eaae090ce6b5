"""Mapping: SE(2), ICP, occupancy grid, backends, map files, trajectory I/O and errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from dynslam_jax import Params
from dynslam_jax.cli import app
from dynslam_jax.errors import LogFormatError
from dynslam_jax.io import write_labels, write_text_log
from dynslam_jax.io.tum import read_tum, write_tum
from dynslam_jax.mapping import (
    beam_use, build_map, icp_2d, kiss_icp_odometry, occupancy_grid, scan_normals, se2, trajectory_errors,
)
from dynslam_jax.mapping.writers import FREE_PIXEL, OCCUPIED_PIXEL
from dynslam_jax.pipeline import classify_log
from dynslam_jax.sim import demo_scene, make_scene

runner = CliRunner()


def _ate(est: np.ndarray, truth: np.ndarray) -> float:
    return trajectory_errors(np.arange(len(truth)), truth, np.arange(len(est)), est).ate_m["rmse"]


# ------------------------------------------------------------------------------ SE(2)


def test_se2_compose_inverse_and_matrices_agree():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    ab = se2.compose(a, b)
    np.testing.assert_allclose(se2.to_matrix(ab), se2.to_matrix(a) @ se2.to_matrix(b), atol=1e-12)
    np.testing.assert_allclose(se2.compose(a, se2.inverse(a)), np.zeros((50, 3)), atol=1e-12)
    np.testing.assert_allclose(se2.from_matrix(se2.to_matrix(ab)), ab, atol=1e-12)
    np.testing.assert_allclose(se2.compose(a, se2.between(a, b)), se2.compose(b, np.zeros(3)), atol=1e-12)
    pts = rng.normal(size=(7, 2))
    homog = (se2.to_matrix(a[0]) @ np.c_[pts, np.ones(7)].T).T[:, :2]
    np.testing.assert_allclose(se2.transform_points(a[0], pts), homog, atol=1e-12)


# ------------------------------------------------------------------------------ ICP


# Point-to-point pairs slide along walls: from a start some centimetres off it can stop one
# beam spacing (0.5 degrees here) from the answer, where every point sits on its neighbour's
# place; point-to-line (the mapper's default) has no such minimum.
@pytest.mark.parametrize("metric, tol_m, tol_rad", [("point-to-line", 2e-3, 1e-3), ("point-to-point", 0.03, 0.01)])
def test_icp_recovers_a_random_se2_transform(metric, tol_m, tol_rad):
    scene = demo_scene(n_scans=1, n_beams=360, seed=3, range_noise_m=0.0)
    log = scene.log
    keep = scene.truth[0] == 0
    r = log.ranges_m[0].astype(np.float64)
    target = np.stack([r * np.cos(log.beam_angles_rad), r * np.sin(log.beam_angles_rad)], axis=1)
    target = np.where(keep[:, None], target, np.nan)
    normals = scan_normals(target)
    ok = np.isfinite(target[:, 0])
    target, normals = target[ok], normals[ok]
    rng = np.random.default_rng(42)
    for _ in range(5):
        true = np.array([*rng.uniform(-0.25, 0.25, 2), rng.uniform(-0.12, 0.12)])
        source = se2.transform_points(se2.inverse(true), target)  # the target seen from pose `true`
        res = icp_2d(source, target, np.zeros(3), target_normals=normals, metric=metric,
                     max_correspondence_m=1.0, kernel_m=0.2, max_iterations=60)
        np.testing.assert_allclose(res.pose[:2], true[:2], atol=tol_m)
        assert abs(se2.wrap_angle(res.pose[2] - true[2])) < tol_rad
        assert res.n_pairs > 0.9 * len(source)


def test_scan_normals_of_a_straight_wall_are_perpendicular():
    x = np.linspace(-1, 1, 21)
    pts = np.stack([x, np.full_like(x, 2.0)], axis=1)
    pts[10] = np.nan  # a missing beam: its neighbours still get one-sided normals
    n = scan_normals(pts)
    assert np.isnan(n[10]).all()
    good = np.isfinite(n[:, 0])
    np.testing.assert_allclose(np.abs(n[good, 1]), 1.0, atol=1e-12)


# ------------------------------------------------------------------------------ grid


def _grid_by_loop(poses, ranges, angles, use, params, lo, shape):
    """The grid one beam and one sample at a time (the reference for the vectorised caster)."""
    H, W = shape
    res = params.grid_resolution_m
    hits, misses = np.zeros(H * W, int), np.zeros(H * W, int)

    def cell(x, y):
        i = min(max(int(math.floor((y - lo[1]) / res)), 0), H - 1)
        j = min(max(int(math.floor((x - lo[0]) / res)), 0), W - 1)
        return i * W + j

    for k in range(len(poses)):
        for b in range(len(angles)):
            a = poses[k, 2] + angles[b]
            dx, dy = math.cos(a), math.sin(a)
            end = None
            if use.hit[k, b]:
                end = cell(poses[k, 0] + ranges[k, b] * dx, poses[k, 1] + ranges[k, b] * dy)
                hits[end] += 1
            if use.free[k, b]:
                seen = set()
                n = int(math.ceil(use.free_range_m[k, b] / (0.5 * res)))
                for s in range(n):
                    t = s * 0.5 * res
                    c = cell(poses[k, 0] + t * dx, poses[k, 1] + t * dy)
                    if c != end and c not in seen:
                        seen.add(c)
                        misses[c] += 1
    return hits.reshape(H, W), misses.reshape(H, W)


def test_vectorised_grid_matches_a_loop():
    scene = demo_scene(n_scans=4, n_beams=30, seed=1)
    log = scene.log
    params = Params(grid_resolution_m=0.1, map_max_range_m=8.0)
    use = beam_use(log.ranges_m, log.valid, scene.truth == 0, params)
    assert use.hit.any() and (use.free & ~use.hit).any()  # dynamic and far beams are exercised
    grid = occupancy_grid(log.laser_poses, log.ranges_m, log.beam_angles_rad, use, params, chunk_samples=500)
    hits, misses = _grid_by_loop(log.laser_poses, log.ranges_m.astype(np.float64), log.beam_angles_rad, use,
                                 params, grid.origin_xy_m, grid.log_odds.shape)
    np.testing.assert_array_equal(grid.hits, hits)
    np.testing.assert_array_equal(grid.misses, misses)
    np.testing.assert_allclose(grid.log_odds, hits * params.grid_hit_log_odds - misses * params.grid_miss_log_odds,
                               rtol=1e-6)


# ------------------------------------------------------------------------------ mapper and files


def _read_pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    fields, pos = [], 0
    while len(fields) < 4:  # magic, width, height, maxval; '#' starts a comment
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end].decode())
        pos = end
    assert fields[0] == "P5" and fields[3] == "255"
    w, h = int(fields[1]), int(fields[2])
    pixels = np.frombuffer(data[pos + 1:], np.uint8)
    assert pixels.size == w * h
    return pixels.reshape(h, w)


def _read_yaml(path: Path) -> dict[str, str]:
    out = {}
    for line in path.read_text().splitlines():
        key, _, value = line.partition(":")
        out[key.strip()] = value.strip()
    return out


@pytest.fixture(scope="module")
def moving_scene():
    scene = demo_scene(n_scans=100, odom_noise=0.05, seed=2)
    labels = classify_log(scene.log, Params(map_labels=False)).labels
    return scene, labels


def test_filtered_icp_beats_the_odometry_on_the_demo_scene(moving_scene):
    scene, labels = moving_scene
    assert (labels == 1).any()
    odom = _ate(scene.log.laser_poses, scene.true_poses)
    filtered = _ate(build_map(scene.log, labels).odometry.poses, scene.true_poses)
    every = _ate(build_map(scene.log, filtered=False).odometry.poses, scene.true_poses)
    assert filtered <= every
    assert filtered <= 0.5 * odom


def test_filtering_the_movers_out_is_what_keeps_icp_on_track_in_a_crowd():
    """Walkers close to the robot pull unfiltered ICP off (ATE ~0.1 m in 40 scans); with the
    true static beams it stays within about a centimetre. The truth is the filter, so this
    tests the mapper's use of the labels, not the classifier: a mapper that ignored them
    would give the unfiltered trajectory."""
    scene = make_scene("crowd", 1, n_scans=40)
    filtered = _ate(build_map(scene.log, scene.truth).odometry.poses, scene.true_poses)
    every = _ate(build_map(scene.log, filtered=False).odometry.poses, scene.true_poses)
    assert every > 0.05  # the movers do break unfiltered ICP here (measured 0.105 m)
    assert filtered < 0.2 * every and filtered < 0.02  # measured 0.0077 m


def test_map_command_writes_files_map_server_can_load(moving_scene, tmp_path):
    scene, labels = moving_scene
    log_path, labels_path, out = tmp_path / "scene.log", tmp_path / "scene.labels.npz", tmp_path / "out"
    write_text_log(scene.log, log_path)
    write_labels(labels_path, labels, scene.log.stamps, Params().to_json())
    result = runner.invoke(app, ["map", str(log_path), "-o", str(out), "--labels", str(labels_path)])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["trajectory.tum", "map.pgm", "map.yaml", "map.png", "map_labels.png"])
    img = _read_pgm(out / "map.pgm")
    meta = _read_yaml(out / "map.yaml")
    assert meta["image"] == "map.pgm" and meta["negate"] == "0"
    assert float(meta["occupied_thresh"]) == 0.65 and float(meta["free_thresh"]) == 0.196
    res = float(meta["resolution"])
    assert res == Params().grid_resolution_m
    ox, oy, oyaw = (float(v) for v in meta["origin"].strip("[]").split(","))
    # The room spans x in [-2, 14], y in [-4, 4]; the laser starts at x = 0 looking along +x and
    # sees x >= 0 only; the grid adds 1 m around what it saw.
    assert ox == pytest.approx(-1.0, abs=res) and -5.0 - 3 * res <= oy <= -5.0 and oyaw == 0.0
    h, w = img.shape
    assert abs(ox + w * res - 15.0) <= 3 * res and abs(oy + h * res - 5.0) <= 3 * res

    def pixel(x, y):  # map_server: row 0 is the top of the image
        return img[h - 1 - int((y - oy) / res), int((x - ox) / res)]

    assert pixel(13.98, 0.5) == OCCUPIED_PIXEL  # the far wall
    assert pixel(4.3, 1.52) == OCCUPIED_PIXEL  # the face of the first pillar the robot sees
    assert pixel(6.0, 0.0) == FREE_PIXEL  # the corridor the robot drove
    assert (img == OCCUPIED_PIXEL).sum() < 0.1 * img.size
    stamps, poses = read_tum(out / "trajectory.tum")
    assert len(stamps) == scene.log.n_scans
    np.testing.assert_allclose(stamps, scene.log.stamps, atol=1e-6)
    assert (out / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_map_command_rejects_labels_of_another_shape(moving_scene, tmp_path):
    scene, labels = moving_scene
    log_path, labels_path, out = tmp_path / "scene.log", tmp_path / "bad.labels.npz", tmp_path / "out"
    write_text_log(scene.log, log_path)
    write_labels(labels_path, labels[:50], scene.log.stamps[:50], Params().to_json())
    result = runner.invoke(app, ["map", str(log_path), "-o", str(out), "--labels", str(labels_path)])
    assert result.exit_code == 1
    assert "labels have shape (50, 180)" in result.output
    assert not out.exists()


def test_kiss_icp_backend_returns_one_pose_per_scan():
    scene = demo_scene(n_scans=25, odom_noise=0.05, seed=4)
    res = kiss_icp_odometry(scene.log, scene.truth == 0, Params())
    assert res.poses.shape == (25, 3) and np.isfinite(res.poses).all()
    np.testing.assert_allclose(res.poses[0], scene.log.laser_poses[0])
    assert res.registered[1:].all() and (res.n_points[1:] > 100).all()
    # KISS-ICP's point-to-point pairs on a sparse 2D scan lag the motion along walls (see the
    # README's table); it must still follow the 1.4 m path.
    assert np.abs(res.poses[:, :2] - scene.true_poses[:, :2]).max() < 0.2
    assert res.poses[-1, 0] > 1.2


def test_kiss_icp_backend_corrects_a_drifting_odometry():
    """A corridor with ten times the simulator's usual odometry drift: the wheel odometry is
    off by ~0.1 m (ATE) after 40 scans; KISS-ICP must do clearly better than passing it on."""
    scene = make_scene("corridor", 1, n_scans=40, drift=10.0)
    odom = _ate(scene.log.laser_poses, scene.true_poses)
    kiss = _ate(kiss_icp_odometry(scene.log, scene.log.valid, Params()).poses, scene.true_poses)
    assert odom > 0.05  # measured 0.106 m
    assert kiss < 0.5 * odom  # measured 0.035 m


# ------------------------------------------------------------------------------ trajectories


def test_tum_round_trip_and_errors(tmp_path):
    rng = np.random.default_rng(1)
    stamps = np.cumsum(rng.uniform(0.1, 0.2, 20))
    poses = np.c_[rng.normal(size=(20, 2)), rng.uniform(-3.1, 3.1, 20)]
    write_tum(tmp_path / "t.tum", stamps, poses)
    s, p = read_tum(tmp_path / "t.tum")
    np.testing.assert_allclose(s, stamps, atol=1e-8)
    np.testing.assert_allclose(p[:, :2], poses[:, :2], atol=1e-8)
    np.testing.assert_allclose(se2.wrap_angle(p[:, 2] - poses[:, 2]), 0, atol=1e-8)
    (tmp_path / "bad.tum").write_text("0 1 2 3 0 0 0 1\n1 1 2 3 0 0 1\n")
    with pytest.raises(LogFormatError, match=r"bad.tum:2: a TUM trajectory row has 8 entries"):
        read_tum(tmp_path / "bad.tum")


def test_eval_traj_matches_a_hand_computation(tmp_path):
    truth = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    # Offsets +0.1, -0.1, -0.1, +0.1 across the path: the best rigid alignment is the identity
    # (centroids agree, no rotation helps), so every aligned error is 0.1 m. Consecutive
    # relative motions are (1, -0.2), (1, 0), (1, 0.2) against (1, 0): RPE 0.2, 0, 0.2 m.
    est = truth + np.array([[0, 0.1, 0], [0, -0.1, 0], [0, -0.1, 0], [0, 0.1, 0]])
    moved = se2.compose(np.array([5.0, -2.0, 0.7]), est)  # any rigid motion: same ATE and RPE
    write_tum(tmp_path / "truth.tum", np.arange(4.0), truth)
    write_tum(tmp_path / "est.tum", np.r_[np.arange(4.0) + 0.004, 9.0], np.r_[moved, [[0.0, 0, 0]]])
    res = trajectory_errors(*read_tum(tmp_path / "truth.tum"), *read_tum(tmp_path / "est.tum"))
    assert res.n_pairs == 4
    assert res.ate_m["rmse"] == pytest.approx(0.1, abs=1e-7)
    assert res.ate_m["std"] == pytest.approx(0.0, abs=1e-7)
    assert res.rpe_m["rmse"] == pytest.approx(math.sqrt(0.08 / 3), abs=1e-7)
    assert res.rpe_m["mean"] == pytest.approx(0.4 / 3, abs=1e-7)
    assert res.rpe_m["max"] == pytest.approx(0.2, abs=1e-7)
    assert res.rpe_deg["max"] == pytest.approx(0.0, abs=1e-6)
    out = runner.invoke(app, ["eval-traj", str(tmp_path / "truth.tum"), str(tmp_path / "est.tum")])
    assert out.exit_code == 0, out.output
    ate_row = next(line for line in out.output.splitlines() if line.startswith("ATE m"))
    assert ate_row.split()[2] == "0.1000"


def test_errors_agree_with_evo(tmp_path):
    evo_sync = pytest.importorskip("evo.core.sync")
    from evo.core import metrics
    from evo.tools import file_interface

    rng = np.random.default_rng(7)
    steps = np.c_[rng.uniform(0.05, 0.2, 60), rng.normal(0, 0.02, 60), rng.normal(0, 0.05, 60)]
    truth = np.zeros((60, 3))
    for k in range(1, 60):
        truth[k] = se2.compose(truth[k - 1], steps[k])
    noisy = se2.compose(truth, rng.normal(0, [0.05, 0.05, 0.02], (60, 3)))
    est = se2.compose(np.array([1.0, 2.0, -0.5]), noisy)
    write_tum(tmp_path / "truth.tum", np.arange(60) * 0.1, truth)
    write_tum(tmp_path / "est.tum", np.arange(60) * 0.1 + 0.002, est)
    ours = trajectory_errors(*read_tum(tmp_path / "truth.tum"), *read_tum(tmp_path / "est.tum"))

    ref = file_interface.read_tum_trajectory_file(str(tmp_path / "truth.tum"))
    e = file_interface.read_tum_trajectory_file(str(tmp_path / "est.tum"))
    ref, e = evo_sync.associate_trajectories(ref, e)
    rpe_t = metrics.RPE(metrics.PoseRelation.translation_part, 1, metrics.Unit.frames, all_pairs=False)
    rpe_t.process_data((ref, e))
    rpe_r = metrics.RPE(metrics.PoseRelation.rotation_angle_deg, 1, metrics.Unit.frames, all_pairs=False)
    rpe_r.process_data((ref, e))
    e.align(ref, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, e))
    for mine, theirs in ((ours.ate_m, ape), (ours.rpe_m, rpe_t), (ours.rpe_deg, rpe_r)):
        stats = theirs.get_all_statistics()
        for name in ("rmse", "mean", "median", "std", "min", "max", "sse"):
            assert mine[name] == pytest.approx(float(stats[name]), rel=1e-6, abs=1e-6), name  # evo: arccos of the trace


def test_map_command_maps_the_permanent_beams_by_default(moving_scene, tmp_path, monkeypatch):
    """``dynslam map`` hands build_map the map labels (from a labels file, or from classify_log),
    and the window labels only with --keep static."""
    import types

    import dynslam_jax.mapping as mapping
    import dynslam_jax.pipeline as pipeline

    scene, labels = moving_scene
    map_labels = labels.copy()
    map_labels[:, :20] = np.where(labels[:, :20] >= 0, 1, -1)  # beams only the map labels drop
    log_path, labels_path = tmp_path / "scene.log", tmp_path / "scene.labels.npz"
    write_text_log(scene.log, log_path)
    write_labels(labels_path, labels, scene.log.stamps, Params().to_json(), map_labels=map_labels)
    seen, real_build = [], mapping.build_map

    def spy(log, lab, **kw):
        seen.append(np.array(lab))
        return real_build(log, lab, **kw)

    monkeypatch.setattr(mapping, "build_map", spy)
    monkeypatch.setattr(pipeline, "classify_log", lambda log, params, **kw: types.SimpleNamespace(
        labels=labels, map_labels=map_labels if params.map_labels else None))
    for k, extra in enumerate(([], ["--keep", "static"], ["--labels", str(labels_path)],
                               ["--labels", str(labels_path), "--keep", "static"])):
        result = runner.invoke(app, ["map", str(log_path), "-o", str(tmp_path / f"out{k}"), "-q", *extra])
        assert result.exit_code == 0, result.output
        assert ("permanent beams" in result.output) == ("static" not in extra)
    np.testing.assert_array_equal(seen[0], map_labels)
    np.testing.assert_array_equal(seen[1], labels)
    np.testing.assert_array_equal(seen[2], map_labels)
    np.testing.assert_array_equal(seen[3], labels)

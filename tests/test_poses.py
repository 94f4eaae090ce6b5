"""Poses from the scans: scan-to-scan refinement, the time-offset estimate, prepare_log."""

import dataclasses

import numpy as np
import pytest

from dynslam_jax import Params, classify_log
from dynslam_jax.core.windows import relative_poses
from dynslam_jax.metrics import score
from dynslam_jax.poses import apply_time_offset, estimate_time_offset, prepare_log, refine_poses
from dynslam_jax.sim import make_scene


@pytest.fixture(scope="module")
def turning():
    return make_scene("turning_static", 3, n_scans=100)


def _heading_errors(poses, true, gap=5):
    ref = np.arange(len(poses) - gap)
    a = relative_poses(poses, ref, (ref + gap)[:, None])[:, 0, 2]
    b = relative_poses(true, ref, (ref + gap)[:, None])[:, 0, 2]
    return np.abs(np.angle(np.exp(1j * (a - b))))


def test_scan_to_scan_refinement_removes_the_turning_faults(turning):
    odo = _heading_errors(turning.log.laser_poses, turning.true_poses)
    ref = refine_poses(turning.log, Params())
    new = _heading_errors(ref.poses, turning.true_poses)
    assert ref.aligned.mean() > 0.95
    # the odometry's worst tenth (the turns) is cut at least in half
    assert np.quantile(new, 0.9) < 0.5 * np.quantile(odo, 0.9)
    assert np.median(new) < np.median(odo)


def test_refinement_does_not_invent_motion_where_the_odometry_is_right():
    sc = make_scene("corridor", 2, n_scans=40, drift=0.0)
    log = dataclasses.replace(sc.log, laser_poses=sc.true_poses)  # perfect poses
    ref = refine_poses(log, Params())
    err = _heading_errors(ref.poses, sc.true_poses)
    steps = ref.increments - ref.odometry_increments
    assert np.max(np.abs(steps[:, :2])) < 0.03 and np.max(err) < np.radians(0.5)


def test_scan_to_scan_poses_keep_the_walls_static_while_turning(turning):
    odo = score(turning.truth, classify_log(turning.log, Params(pose_refinement="odometry", map_labels=False)).labels).sa
    s2s = score(turning.truth, classify_log(turning.log, Params(pose_refinement="scan_to_scan", map_labels=False)).labels).sa
    assert s2s > odo + 0.01 and s2s > 0.98


def test_time_offset_is_found_where_the_rotation_rate_changes():
    sc = make_scene("turning_static", 3, n_scans=100, stamp_jitter_s=0.0)  # 40 ms offset, no jitter
    found = estimate_time_offset(sc.log, Params())
    assert found.found and abs(found.offset_s - 0.04) < 0.015 and found.cost < found.cost_at_zero
    straight = estimate_time_offset(make_scene("corridor", 1, n_scans=60).log, Params())
    assert not straight.found and straight.offset_s == 0.0


def test_applying_a_time_offset_reads_the_pose_track_earlier(turning):
    log = turning.log
    assert apply_time_offset(log, 0.0) is log
    shifted = apply_time_offset(log, 0.05)
    k = 50
    dt = log.stamps[k] - log.stamps[k - 1]
    w = (np.unwrap(log.laser_poses[:, 2])[k] - np.unwrap(log.laser_poses[:, 2])[k - 1]) / dt
    assert shifted.laser_poses[k, 2] == pytest.approx(np.unwrap(log.laser_poses[:, 2])[k] - 0.05 * w, abs=1e-9)
    p = prepare_log(log, Params(laser_time_offset_s=0.05, pose_refinement="odometry"))
    np.testing.assert_allclose(p.laser_poses, shifted.laser_poses)
    assert prepare_log(log, Params(pose_refinement="odometry")) is log


@pytest.mark.parametrize("family", ["office", "crowd"])
def test_a_pairs_alignment_does_not_depend_on_the_calls_chunk_beyond_its_rounding(family):
    """A pair aligned alone (the stream) and in a call of 32 (the batch) rounds differently;
    the alignment must not turn that into millimetres. It did while a foot clamped to a
    segment's end was computed afresh: the rounding then chose vertex or line, i.e. the
    alignment's inliers (61 and 76 of these 79 pairs apart by more than 0.1 mm, up to 15 mm)."""
    from dynslam_jax.poses import align_consecutive

    log = make_scene(family, 1, n_scans=80).log
    alone, _ = align_consecutive(log, Params(), chunk=1)
    batch, _ = align_consecutive(log, Params(), chunk=32)
    apart = np.abs(alone - batch).max(axis=1)
    assert np.mean(apart > 1e-4) <= 0.05  # a genuine switch of a match now and then
    assert apart.max() < 2e-3

"""Label-free evidence: pseudo-labels from a whole log against the truth, and the symptoms."""

import numpy as np
import pytest

from dynslam_jax.evidence import evidence_scores, isolated_share, pseudo_labels, turn_bias
from dynslam_jax.sim import make_scene


@pytest.fixture(scope="module")
def crowd():
    sc = make_scene("crowd", 1, n_scans=120)
    return sc, pseudo_labels(sc.log, sc.true_poses)


def test_pseudo_labels_agree_with_the_truth_where_they_speak(crowd):
    sc, ev = crowd
    near = ev.near & (sc.truth >= 0)
    pd, ps = (ev.labels == 1) & near, (ev.labels == 0) & near
    assert (sc.truth[pd] == 1).mean() > 0.95 and (sc.truth[ps] == 0).mean() > 0.99
    assert pd[near & (sc.truth == 1)].mean() > 0.5  # most moving beams get a pseudo-label
    assert np.all(ev.labels[~ev.near] == -1)


def test_a_static_scene_has_almost_no_pseudo_dynamic_beams():
    sc = make_scene("corridor", 1, n_scans=120)
    ev = pseudo_labels(sc.log, sc.true_poses)
    assert (ev.labels == 1).sum() < 0.005 * ev.near.sum()
    assert (ev.labels == 0).sum() > 0.3 * ev.near.sum()


def test_evidence_scores_of_the_truth_and_of_nothing(crowd):
    sc, ev = crowd
    good = evidence_scores(sc.log, sc.truth, ev)
    assert good.pseudo_aa > 0.95 and good.dynamic_confirmed > 0.5
    none = evidence_scores(sc.log, np.where(sc.log.valid, 0, -1).astype(np.int8), ev)
    assert none.pseudo_da == 0.0 and none.pseudo_sa == 1.0 and np.isnan(none.dynamic_confirmed)


def test_turn_bias_and_isolated_share_on_made_up_labels():
    sc = make_scene("turning_static", 1, n_scans=60)
    log = sc.log
    lab = np.where(log.valid, 0, -1).astype(np.int8)
    rate = np.abs(np.gradient(np.unwrap(log.laser_poses[:, 2]), log.stamps))
    fast = np.argsort(rate)[-6:]
    lab[:, ::10] = np.where(log.valid[:, ::10], 1, -1)  # the same share of every scan dynamic
    assert turn_bias(log, lab) == pytest.approx(1.0, abs=0.15)
    lab[fast, 1::10] = np.where(log.valid[fast, 1::10], 1, -1)  # twice as many in the fast scans
    assert turn_bias(log, lab) > 1.5
    iso = np.zeros((1, 10), np.int8)
    iso[0, [1, 4, 5, 8]] = 1  # two isolated, one pair
    assert isolated_share(iso) == pytest.approx(0.5)


def test_window_evidence_is_what_the_start_thresholds():
    """The diagnostic's per-beam evidence is the classifier's own: above init_threshold exactly
    where the threshold start labels a player dynamic."""
    from dynslam_jax import Params, classify_log
    from dynslam_jax.pipeline import window_evidence

    sc = make_scene("stop_and_go", 2, n_scans=50)
    params = Params()
    we = window_evidence(sc.log, params)
    start = classify_log(sc.log, params.replace(solver="threshold", map_labels=False)).labels
    assert we.player.any() and np.isfinite(we.evidence).all()
    expected = np.where(sc.log.valid, (we.player & (we.evidence > params.init_threshold)).astype(np.int8), -1)
    np.testing.assert_array_equal(start, expected)
    assert (we.evidence[~we.player] == 0).all()
    assert we.evidence[sc.truth == 1].mean() > 3 * we.evidence[sc.truth == 0].mean()


def test_moving_share_and_the_turn_bias_of_the_catches(crowd):
    sc, ev = crowd
    pd = (ev.labels == 1) & ev.near
    s = evidence_scores(sc.log, sc.truth, ev, moved=sc.truth == 1)
    assert s.moving_share == pytest.approx(float((sc.truth[pd] == 1).mean()))
    assert np.isnan(evidence_scores(sc.log, sc.truth, ev).moving_share)
    all_dyn = np.where(sc.log.valid, 1, -1).astype(np.int8)
    assert evidence_scores(sc.log, all_dyn, ev).turn_bias_recall == pytest.approx(1.0)


def test_depth_jumps_mark_edges_thin_objects_and_holes():
    from dynslam_jax.evidence import depth_jumps

    sc = make_scene("corridor", 1, n_scans=3)
    log = sc.log
    r = np.full((1, 9), 5.0, np.float32)
    r[0, 3] = 2.0  # a thin object: both neighbours 3 m behind it
    r[0, 6] = 5.2  # within 0.1 + 0.05 * 5 = 0.35 m of its neighbours: one surface
    valid = np.ones((1, 9), bool)
    valid[0, 8] = False  # no return: its neighbour is at a jump
    fake = log.__class__(ranges_m=r, valid=valid, beam_angles_rad=np.linspace(-0.1, 0.1, 9),
                         laser_poses=np.zeros((1, 3)), stamps=np.zeros(1), source="<made up>")
    np.testing.assert_array_equal(depth_jumps(fake)[0], [0, 0, 1, 1, 1, 0, 0, 1, 0])

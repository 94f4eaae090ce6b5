"""Online labelling (issue 18): the stream's labels are the batch labels, scan for scan; causal
windows; when each scan comes out; no recompilation; the replay, the online mapper, the
MCAP written as labels come, and the Foxglove live view."""

from __future__ import annotations

import json
import time

import jax
import numpy as np
import pytest
from typer.testing import CliRunner

from dynslam_jax import InputError, Params, Stream, classify_log, write_text_log
from dynslam_jax.cli import app
from dynslam_jax.config import Params as _P
from dynslam_jax.core.windows import PLACEMENTS, window_indices
from dynslam_jax.log import LaserLog
from dynslam_jax.online import stream_log
from dynslam_jax.online.replay import lateness, replay
from dynslam_jax.online.stream import _Prepared, _TimeOffset
from dynslam_jax.pipeline import classify_windows
from dynslam_jax.poses import _align_batch, apply_time_offset, prepare_log

runner = CliRunner()
# cheap to compile: the timing, shape and command tests share its programs
FAST = dict(window=5, solver="threshold", association="nearest")


def _streamed(log, params, seed=0, exact=True):
    out = list(stream_log(log, params, seed=seed, exact=exact))
    assert [o.index for o in out] == list(range(log.n_scans))
    return (np.stack([o.labels for o in out]), np.stack([o.pose for o in out]),
            np.array([o.energy for o in out]), np.array([(o.iterations, o.status, o.n_players) for o in out]))


def _assert_same_as_batch(log, params, seed=0):
    batch = classify_log(log, params.replace(map_labels=False), seed=seed)  # the stream has no map labels
    labels, poses, energy, counts = _streamed(log, params, seed)
    np.testing.assert_array_equal(labels, batch.labels)
    # icm_random's iterations depend on the window's key (its labels rarely do)
    np.testing.assert_array_equal(counts, np.column_stack([batch.iterations, batch.status, batch.n_players]))
    # the poses the windows were built from: prepare_log's, bit for bit
    np.testing.assert_array_equal(poses, prepare_log(log, params).laser_poses)
    # a window alone rounds some float32 sums differently from a chunk of 128 (docs/streaming.md)
    np.testing.assert_allclose(energy, batch.energy, rtol=1e-4, atol=1e-6)
    return batch


# --------------------------------------------------------------------------- windows


@pytest.mark.parametrize("n, t", [(21, 20), (30, 20), (12, 3), (2, 1)])
def test_past_windows_look_back_and_the_first_scans_get_the_first_block(n, t):
    ref, nbr = window_indices(n, t, "past")
    np.testing.assert_array_equal(ref, np.arange(n))
    for k in range(n):
        want = np.arange(k - t, k) if k >= t else np.setdiff1d(np.arange(t + 1), [k])
        np.testing.assert_array_equal(nbr[k], want)
    assert _P.__dataclass_fields__["window_placement"].metadata["choices"] == PLACEMENTS


# --------------------------------------------------------------------------- batch equality


# Slices of 150 scans where the robot turns (4.4 rad in robotdata1's, 2.5 rad in run_1's): every
# batch run is two chunks of 128 windows and one alignment chunk of 256 pairs, so the tests share
# their compiled programs. run_1's stamps are sequence numbers: an offset of -2.5 reads each pose
# 2.5 scans later (the stream waits for it).
@pytest.mark.parametrize("name, params", [
    ("robotdata1.log", Params(pose_refinement="scan_to_scan")),
    ("run_1.log", Params(window_placement="past", laser_time_offset_s=-2.5)),
    ("run_1.log", Params.paper(pose_refinement="scan_to_scan", laser_time_offset_s=0.4)),
], ids=["r1-scan_to_scan", "run1-past-offset", "run1-paper-s2s-offset"])
def test_stream_labels_equal_the_batch_labels_on_real_logs(real_logs, name, params):
    start = {"robotdata1.log": 500, "run_1.log": 350}[name]
    batch = _assert_same_as_batch(real_logs[name].slice(start, start + 150), params)
    assert (batch.labels == 1).any() and (batch.labels == 0).any()


def test_the_fast_stream_aligns_one_pair_and_keeps_the_batch_labels_on_almost_every_beam(real_logs):
    """exact=False (the default) aligns each new pair alone (not padded to the batch's chunk):
    other bits, increments within 2 mm of the batch's, labels equal on >= 99.99 % of the beams
    (on the whole of robotdata1, run_1 and robotdata5: 4 of 457,058 beams differ, docs/streaming.md)."""
    params = Params(pose_refinement="scan_to_scan")
    log = real_logs["robotdata1.log"].slice(500, 650)
    assert Stream(params, beam_angles_rad=log.beam_angles_rad).exact is False  # the default: latency
    batch = classify_log(log, params.replace(map_labels=False))
    labels, poses, _, _ = _streamed(log, params, exact=False)
    ref = prepare_log(log, params).laser_poses
    assert not np.array_equal(poses, ref)  # one pair a call rounds differently
    assert np.abs(np.diff(poses, axis=0) - np.diff(ref, axis=0)).max() < 0.002
    assert np.mean(labels == batch.labels) >= 0.9999


@pytest.mark.parametrize("family, params", [
    ("crowd", Params(**{**FAST, "solver": "icm_random"})),  # a randomised solver: the window keys matter
    ("office", Params()),
    ("turning", Params.paper()),
])
def test_stream_labels_equal_the_batch_labels_on_generated_scenes(family, params):
    from dynslam_jax.sim import make_scene

    _assert_same_as_batch(make_scene(family, 11, n_scans=150).log, params, seed=3)


def test_window_keys_are_the_batch_keys():
    # the batch path splits PRNGKey(seed) into n keys; the stream folds the window index in
    key = jax.random.PRNGKey(7)
    split = np.asarray(jax.random.split(key, 300))
    folded = np.stack([np.asarray(jax.random.fold_in(key, i)) for i in (0, 1, 2, 150, 299)])
    np.testing.assert_array_equal(folded, split[[0, 1, 2, 150, 299]])


def test_time_offset_one_scan_at_a_time_is_apply_time_offset():
    # headings that wrap around +-pi many times, irregular stamps, offsets of either sign
    rng = np.random.default_rng(4)
    n = 300
    stamps = np.cumsum(rng.uniform(0.05, 0.3, n))
    theta = np.angle(np.exp(1j * np.cumsum(rng.normal(0.0, 1.2, n))))
    poses = np.column_stack([np.cumsum(rng.normal(0, 0.1, n)), np.cumsum(rng.normal(0, 0.1, n)), theta])
    log = LaserLog(np.ones((n, 3), np.float32), np.ones((n, 3), bool), np.array([-1.0, 0.0, 1.0]), poses, stamps)
    for offset in (0.13, -0.37, 1.9):
        track = _TimeOffset(offset)
        got = []
        for k in range(n):
            got += [s.pose for s in track.push(_Prepared(k, stamps[k], None, None, poses[k], poses[k]))]
        got += [s.pose for s in track.flush()]
        np.testing.assert_array_equal(np.stack(got), apply_time_offset(log, offset).laser_poses)
        assert len(track.track) < 40  # the track kept is what the offset spans, not the log


# --------------------------------------------------------------------------- timing, shapes


@pytest.mark.parametrize("placement, back", [("centered", 2), ("past", 5), ("forward", 0)])
def test_a_scan_comes_out_when_its_window_is_complete(scene, placement, back):
    t = FAST["window"]
    log = scene.log.slice(0, 30)
    s = Stream(Params(**FAST, window_placement=placement), beam_angles_rad=log.beam_angles_rad)
    assert s.latency_scans == t - back
    came = {}
    for m in range(log.n_scans):
        for o in s.push(log.ranges_m[m], log.laser_poses[m], log.stamps[m], log.valid[m]):
            came[o.index] = m
    tail = [o.index for o in s.flush()]
    for k in range(log.n_scans):
        due = max(k - back, 0) + t
        if due < log.n_scans:
            assert came[k] == due, (k, came.get(k), due)
        else:
            assert k in tail
    assert s.flush() == []


def test_no_recompilation_as_the_stream_grows(scene):
    log = scene.log
    params = Params(**FAST, pose_refinement="scan_to_scan")
    s = Stream(params, beam_angles_rad=log.beam_angles_rad)
    s.compile()
    sizes = classify_windows._cache_size(), _align_batch._cache_size()
    n_out = 0
    for k in range(log.n_scans):
        n_out += len(s.push(log.ranges_m[k], log.laser_poses[k], log.stamps[k], log.valid[k]))
    n_out += len(s.flush())
    assert n_out == log.n_scans
    assert (classify_windows._cache_size(), _align_batch._cache_size()) == sizes


def test_bad_input_is_one_clear_error(scene):
    log = scene.log
    s = Stream(Params(window=20), beam_angles_rad=log.beam_angles_rad, source="robot")
    with pytest.raises(InputError, match=r"robot: scan 0: ranges have shape \(3,\); expected \(180,\)"):
        s.push(np.ones(3), log.laser_poses[0], 0.0)
    with pytest.raises(InputError, match="laser pose"):
        s.push(log.ranges_m[0], [0.0, np.nan, 0.0], 0.0)
    s.push(log.ranges_m[0], log.laser_poses[0], 1.0)
    with pytest.raises(InputError, match="stamp 1.0 does not come after the previous one"):
        s.push(log.ranges_m[1], log.laser_poses[1], 1.0)
    with pytest.raises(InputError, match="robot: the log has 1 scan"):
        s.flush()


# --------------------------------------------------------------------------- replay


class _SlowStream:
    """A stand-in stream whose push 'takes' ``cost`` seconds of a fake clock."""

    latency_scans = 0

    def __init__(self, clock, cost):
        self.clock, self.cost, self.k = clock, cost, 0

    def push(self, ranges, pose, stamp, valid):
        self.clock.t += self.cost
        self.k += 1
        from dynslam_jax.online import LabelledScan

        return [LabelledScan(self.k - 1, stamp, np.zeros(len(ranges), np.int8), ranges, valid, pose, pose, 0.0,
                             0, 0, 0)]

    def flush(self):
        return []


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t

    def sleep(self, s):
        self.t += s


@pytest.mark.parametrize("cost, kept_up", [(0.05, True), (0.25, False)])
def test_replay_paces_the_scans_and_tells_whether_it_kept_up(scene, cost, kept_up):
    log = scene.log.slice(0, 20)  # a scan every 0.2 s
    clock = _Clock()
    stats = replay(log, _SlowStream(clock, cost), rate=1.0, clock=clock, sleep=clock.sleep)
    assert stats.kept_up() is kept_up
    np.testing.assert_allclose(stats.push_s, cost)
    np.testing.assert_allclose(stats.period_s, 0.2)
    if kept_up:  # every scan pushed at its due time, labels out after the push
        np.testing.assert_allclose(stats.late_s, 0.0, atol=1e-9)
        np.testing.assert_allclose(stats.latency_s, cost)
    else:  # 50 ms later at every scan
        np.testing.assert_allclose(stats.late_s, 0.05 * np.arange(20), atol=1e-9)
    # at rate 0 the same verdict comes from the recorded intervals
    np.testing.assert_allclose(lateness(stats.push_s, np.full(19, 0.2)), stats.late_s, atol=1e-9)


# --------------------------------------------------------------------------- mapper


def test_online_mapper_is_the_batch_mapper(scene):
    from dynslam_jax.mapping import build_map
    from dynslam_jax.online.mapper import OnlineMapper

    log, labels = scene.log, scene.truth
    batch = build_map(log, labels)
    m = OnlineMapper(log.beam_angles_rad)
    poses = np.stack([m.add(log.ranges_m[k], log.valid[k], labels[k], log.laser_poses[k]) for k in range(log.n_scans)])
    np.testing.assert_array_equal(poses, batch.odometry.poses)
    g, G = m.grid.grid(), batch.grid
    off = np.rint((G.origin_xy_m - g.origin_xy_m) / G.resolution_m).astype(int)
    h, w = G.hits.shape
    assert g.hits.sum() == G.hits.sum() and g.misses.sum() == G.misses.sum()
    np.testing.assert_array_equal(g.hits[off[1]:off[1] + h, off[0]:off[0] + w], G.hits)
    np.testing.assert_array_equal(g.misses[off[1]:off[1] + h, off[0]:off[0] + w], G.misses)


# --------------------------------------------------------------------------- the command


def _read_mcap(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as fh:
        r = make_reader(fh, decoder_factories=[DecoderFactory()])
        out = {}
        for schema, channel, _msg, decoded in r.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((schema.name, decoded))
        meta = {m.name: dict(m.metadata) for m in r.iter_metadata()}
    return out, meta


def test_stream_command_writes_the_labels_the_map_and_the_latency(scene, tmp_path):
    log = scene.log
    src = tmp_path / "scene.log"
    write_text_log(log, src)
    out = tmp_path / "scene.stream.mcap"
    sets = [a for k, v in FAST.items() for a in ("--set", f"{k}={v}")]
    res = runner.invoke(app, ["stream", str(src), "-o", str(out), "--rate", "0", *sets, "--map", "--map-every", "15",
                              "--exact"])
    assert res.exit_code == 0, res.output
    assert "p99" in res.output and "kept up with the laser" in res.output
    assert "each scan is labelled 3 scans after it arrives" in res.output  # t - t // 2 for t = 5
    # progress as it goes, on standard error: the last line counts every scan
    ticks = [line for line in res.stderr.splitlines() if " scans labelled, " in line]
    assert ticks and ticks[-1].startswith(f"scene.log: {log.n_scans}/{log.n_scans} scans labelled")
    assert "latency" in ticks[-1] and " scans labelled" not in res.stdout
    topics, meta = _read_mcap(out)
    params = Params(**FAST)
    assert json.loads(meta["dynslam"]["params"])["solver"] == "threshold"
    from dynslam_jax import read_log

    labels = classify_log(read_log(src), params).labels
    static = np.array([m.ranges for _, m in topics["/scan/static"]])
    dynamic = np.array([m.ranges for _, m in topics["/scan/dynamic"]])
    assert {s for s, _ in topics["/scan/static"]} == {"sensor_msgs/msg/LaserScan"}
    np.testing.assert_array_equal(np.isfinite(static), labels == 0)
    np.testing.assert_array_equal(np.isfinite(dynamic), labels == 1)
    assert len(topics["/tf"]) == log.n_scans == len(topics["/scan"])
    grids = topics["/map"]
    assert len(grids) == 3 and grids[0][0] == "nav_msgs/msg/OccupancyGrid"  # scans 15, 30, and the end
    last = grids[-1][1]
    cells = np.array(last.data, np.int8).reshape(last.info.height, last.info.width)
    assert (cells == 100).any() and (cells == 0).any() and (cells == -1).any()


def test_stream_command_bad_input_leaves_nothing(scene, tmp_path):
    out = tmp_path / "x.mcap"
    short = tmp_path / "short.log"
    write_text_log(scene.log.slice(0, 10), short)
    for args, message in (([str(tmp_path / "missing.log")], "no such file"),
                          ([str(short)], "a window of 20 scans needs at least 21 scans"),
                          ([str(short), "--set", "windw=3"], "unknown parameter"),
                          ([str(short), "--rate", "-1"], "--rate -1")):
        res = runner.invoke(app, ["stream", *args, "-o", str(out), "--rate", "0"] if "--rate" not in args
                            else ["stream", *args, "-o", str(out)])
        assert res.exit_code == 1 and "error:" in res.output and message in res.output, res.output
        assert list(tmp_path.glob("*.mcap*")) == []
    res = runner.invoke(app, ["stream", str(short), "-o", str(tmp_path / "x.npz")])
    assert res.exit_code == 1 and "expected a name ending in .mcap" in res.output


# --------------------------------------------------------------------------- live view


def test_live_view_serves_labelled_scans_to_a_foxglove_client(scene):
    pytest.importorskip("foxglove")
    ws = pytest.importorskip("websockets.sync.client")
    import foxglove.messages as fm

    from dynslam_jax.online.live import TOPICS, LiveView

    log = scene.log.slice(0, 12)
    out = list(stream_log(log, Params(**FAST)))
    live = LiveView(log.beam_angles_rad, host="127.0.0.1", port=0)
    try:
        # foxglove-sdk 0.30 speaks the protocol's successor, foxglove.sdk.v1 (it refuses a client that
        # offers only foxglove.websocket.v1, HTTP 400); the messages below are the same in both
        with ws.connect(live.url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"], open_timeout=10) as conn:
            assert conn.subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1")
            channels = {}
            deadline = time.monotonic() + 10
            while len(channels) < len(TOPICS) and time.monotonic() < deadline:
                msg = conn.recv(timeout=10)
                if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                    channels.update({c["topic"]: c for c in json.loads(msg)["channels"]})
            assert {t: c["schemaName"] for t, c in channels.items()} == TOPICS
            assert {c["encoding"] for c in channels.values()} == {"protobuf"}
            subs = {i: t for i, t in enumerate(("/scan/static", "/scan/dynamic", "/pose"), start=1)}
            conn.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": i, "channelId": channels[t]["id"]} for i, t in subs.items()]}))
            assert live.wait_for_client(10, subscriptions=3)
            for s in out[:3]:
                live.scan(s, s.pose)
            got = []
            while len(got) < 9:
                msg = conn.recv(timeout=10)
                if isinstance(msg, bytes) and msg[0] == 0x01:  # message data
                    got.append((subs[int.from_bytes(msg[1:5], "little")], int.from_bytes(msg[5:13], "little"),
                                msg[13:]))
    finally:
        live.close()
    s = out[0]
    r = s.ranges_m.astype(np.float64)
    expect = fm.LaserScan(timestamp=fm.Timestamp(sec=int(s.stamp), nsec=int(round((s.stamp % 1) * 1e9))),
                          frame_id="laser", start_angle=float(log.beam_angles_rad[0]),
                          end_angle=float(log.beam_angles_rad[-1]), ranges=np.where(s.labels == 0, r, np.nan).tolist())
    first_static = next(p for t, _, p in got if t == "/scan/static")
    assert first_static == expect.encode()
    assert {t for t, _, _ in got} == set(subs.values())
    assert sorted({ns for _, ns, _ in got}) == [round(o.stamp * 1e9) for o in out[:3]]

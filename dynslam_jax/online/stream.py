"""Label scans as they arrive: :class:`Stream` gives each scan the labels ``classify_log`` would.

A scan is labelled once the scans of its window have arrived: with ``window_placement``
'centered' that is ``t - t // 2`` scans later (10 with t = 20), with 'past' at once, with
'forward' ``t`` scans later (:attr:`Stream.latency_scans`). :meth:`Stream.flush` labels the tail
with the windows ``window_indices`` shifts to fit the log's end.

The labels equal the batch labels scan for scan because every step is the batch path's, applied
to one scan at a time:

* the time offset (``laser_time_offset_s``) reads the pose track at stamp - offset with the
  same ``np.unwrap`` and ``np.interp`` arithmetic, from the part of the track that brackets it
  (a negative offset waits for the pose that comes after);
* ``pose_refinement='scan_to_scan'`` aligns each new consecutive pair by
  :func:`dynslam_jax.poses.align_consecutive` on the two scans and chains the accepted
  increments as ``refine_poses`` does. With ``exact`` the call is padded to
  :data:`dynslam_jax.poses.MIN_CHUNK` pairs, the batch's own chunk (XLA's CPU code for a chunk
  of 32 or more gives each pair the same bits: measured on run_1's first 256 pairs, 32, 64, 128
  and 256 give the same bits, 1 to 16 pairs round differently); by default one pair (a
  seventh of the padded call's time), whose rounding moves a few increments by up to 2 mm
  and so a few beams' labels (4 of 457,058 on three real logs): the one exception to "the
  batch labels" (measured in docs/streaming.md, tested on a real log);
* each window is gathered as ``gather_windows`` gathers it (the same float64 relative poses
  and path lengths) and labelled by ``pipeline.classify_windows`` with the same static
  options, numeric parameters and key. The batch path's keys are
  ``jax.random.split(PRNGKey(seed), n_windows)``; with JAX's partitionable threefry (the
  default) row ``i`` of that is ``fold_in(PRNGKey(seed), i)``, which needs no ``n``.

A window goes through ``classify_windows`` alone (a batch of one window: one compiled shape
whatever the stream's length). XLA rounds some float32 sums of a one-window batch differently
from the batch path's chunks of 128, so window energies agree to float32 rounding, not bit for
bit; the labels are tested equal on every beam of the real logs and generated scenes.

Memory is the last ``t + 1`` scans (plus, with a time offset, the scans it spans); nothing
grows with the stream. No files, clocks or printing here.
"""

from __future__ import annotations

import collections
import math
from typing import Iterator, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..config import Params
from ..core.windows import WindowBatch, path_length, relative_poses, window_back
from ..errors import InputError
from ..log import LaserLog
from .. import classifier, pipeline, poses, se2

__all__ = ["Stream", "LabelledScan", "stream_log"]

_KEY_BLOCK = 1024  # window keys made per call


@jax.jit
def _fold_in_many(key, indices):
    """(m, 2) ``fold_in(key, i)`` for each of ``indices`` (m,) uint32."""
    return jax.vmap(lambda i: jax.random.fold_in(key, i))(indices)


class LabelledScan(NamedTuple):
    """One scan and its labels, as :meth:`Stream.push` and :meth:`Stream.flush` return it."""

    index: int  # position in the stream, from 0
    stamp: float  # the stamp it was pushed with
    labels: np.ndarray  # (n_beams,) int8: 0 static, 1 dynamic, -1 no return
    ranges_m: np.ndarray  # (n_beams,) float32 as pushed
    valid: np.ndarray  # (n_beams,) bool
    laser_pose: np.ndarray  # (3,) float64 laser pose as pushed (the odometry)
    pose: np.ndarray  # (3,) float64 laser pose the classifier used (time offset, refinement applied)
    energy: float  # energy reached in the scan's window
    iterations: int  # solver iterations
    status: int  # solver status (0 converged)
    n_players: int  # players in the window


class _Prepared(NamedTuple):
    index: int
    stamp: float
    ranges_m: np.ndarray
    valid: np.ndarray
    laser_pose: np.ndarray  # (3,) as pushed
    pose: np.ndarray  # (3,) after the time offset (before refinement)


class _TimeOffset:
    """``poses.apply_time_offset`` one scan at a time: the pose track read at stamp - offset.

    Keeps the track entries that can still bracket a later read (``np.interp`` uses only the
    two entries around the time it reads), and the running correction of ``np.unwrap``.
    """

    def __init__(self, offset_s: float):
        self.offset_s = offset_s
        self.track: collections.deque = collections.deque()  # (stamp, x, y, unwrapped theta)
        self.pending: collections.deque = collections.deque()  # scans waiting for their pose
        self.last_raw_theta: float | None = None
        self.correction = 0.0  # np.unwrap's cumulative sum of phase corrections, in order

    def _unwrap(self, theta: float) -> float:
        """``np.unwrap(track)[k]`` from the previous raw heading (numpy's formula, one step)."""
        if self.last_raw_theta is None:
            self.last_raw_theta = theta
            return theta
        dd = np.float64(theta) - np.float64(self.last_raw_theta)
        period = 2 * np.pi
        high = period / 2
        ddmod = np.mod(dd - (-high), period) + (-high)
        if ddmod == -high and dd > 0:
            ddmod = np.float64(high)
        correct = ddmod - dd
        if abs(dd) < high:
            correct = np.float64(0.0)
        self.correction = np.float64(self.correction) + correct
        self.last_raw_theta = theta
        return float(np.float64(theta) + self.correction)

    def push(self, scan: _Prepared) -> list[_Prepared]:
        if self.offset_s == 0.0:  # apply_time_offset leaves the poses as they are (no unwrap)
            return [scan]
        x, y, th = (float(v) for v in scan.pose)
        self.track.append((scan.stamp, x, y, self._unwrap(th)))
        self.pending.append(scan)
        return self._resolve(final=False)

    def flush(self) -> list[_Prepared]:
        return [] if self.offset_s == 0.0 else self._resolve(final=True)

    def _resolve(self, final: bool) -> list[_Prepared]:
        latest = self.track[-1][0]
        out = []
        while self.pending and (final or self.pending[0].stamp - self.offset_s <= latest):
            scan = self.pending.popleft()
            t = np.array([scan.stamp - self.offset_s])
            tr = np.array(self.track, np.float64)
            pose = np.array([np.interp(t, tr[:, 0], tr[:, i])[0] for i in (1, 2, 3)])
            out.append(scan._replace(pose=pose))
        # drop entries no later read can need: the next read is at the oldest pending scan's
        # time, or after the latest stamp
        nxt = (self.pending[0].stamp if self.pending else latest) - self.offset_s
        while len(self.track) >= 2 and self.track[1][0] <= nxt:
            self.track.popleft()
        return out


class Stream:
    """Online labelling with the batch path's windows, poses and compiled functions.

    Args:
      params: the parameters (default ``Params()``); the same as for ``classify_log``.
      beam_angles_rad: (n_beams,) beam directions in the laser frame (every scan has them).
      seed: the seed of the per-window PRNG keys (``classify_log``'s ``seed``).
      source: a name for messages.
      exact: True: with scan-to-scan poses (``pose_refinement``'s default), align each new pair
        in a call padded to the batch's chunk (:data:`dynslam_jax.poses.MIN_CHUNK` pairs), so
        that poses and labels are the batch's bit for bit, at about 6-9 ms more a scan on 2 cores;
        False (the default): one pair a call, for latency: the same arithmetic rounded differently,
        increments within 2 mm of the batch's and labels equal on 99.999 % of the beams
        of three real logs, not all (measured in docs/streaming.md).

    ``push(ranges, laser_pose, stamp)`` returns the scans that became ready, oldest first;
    ``flush()`` labels the rest when the log has ended. After ``flush`` the stream is closed.

    Raises (from the constructor):
      ConfigError: the solver cannot take this many beams, or projective association gets
        unevenly spaced beams.
    """

    def __init__(self, params: Params | None = None, *, beam_angles_rad: np.ndarray, seed: int = 0,
                 source: str = "<stream>", exact: bool = False):
        self.params = params = params or Params()
        self.exact = bool(exact)
        angles = np.asarray(beam_angles_rad, np.float64)
        if angles.ndim != 1 or len(angles) == 0:
            raise InputError(f"{source}: beam angles have shape {angles.shape}; expected (n_beams,)")
        self.source = source
        self.beam_angles_rad = angles
        empty = LaserLog(np.zeros((0, len(angles)), np.float32), np.zeros((0, len(angles)), bool), angles,
                         np.zeros((0, 3)), np.zeros(0), source)
        pipeline.check_log(empty, params)  # the batch path's checks of solver and beams
        self.n_beams = len(angles)
        self.window = t = params.window
        self.back = window_back(t, params.window_placement)
        self._angles32 = np.asarray(angles, np.float32)
        self._num = params.numeric()
        self._static = classifier.static_options(params)
        self._key = jax.random.PRNGKey(seed)
        self._keys, self._keys_block = None, -1
        self._offset = _TimeOffset(float(params.laser_time_offset_s))
        self._refine = params.pose_refinement == "scan_to_scan"
        # the last t + 1 scans with their final poses and path lengths (a ring)
        r = t + 1
        self._ranges = np.zeros((r, self.n_beams), np.float32)
        self._valid = np.zeros((r, self.n_beams), bool)
        self._poses = np.zeros((r, 3))
        self._odom = np.zeros((r, 3))
        self._cum = np.zeros(r)
        self._stamps = np.zeros(r)
        self._prev: _Prepared | None = None  # the previous scan after the time offset
        self._n_prepared = 0  # scans in the ring so far (the last is index _n_prepared - 1)
        self._n_pushed = 0
        self._next = 0  # next scan to label
        self._last_stamp = -math.inf
        self._closed = False

    # ---------------------------------------------------------------- public

    @property
    def latency_scans(self) -> int:
        """Scans that must arrive after a scan before it is labelled: ``t - back`` ('centered':
        ``t - t // 2``, 'past': 0, 'forward': ``t``); the first scans wait until ``t + 1``
        scans have arrived, and a negative ``laser_time_offset_s`` adds the scans it spans."""
        return self.window - self.back

    @property
    def pushed(self) -> int:
        return self._n_pushed

    @property
    def labelled(self) -> int:
        return self._next

    def compile(self) -> float:
        """Compile the programs a scan needs (the window's; the alignment's with
        'scan_to_scan') on an empty window now, so that the first scans do not wait for the
        compiler. Returns the seconds it took."""
        import time

        t0 = time.perf_counter()
        t, b = self.window, self.n_beams
        empty = WindowBatch(np.zeros((1, b), np.float32), np.zeros((1, b), bool), np.zeros((1, t, b), np.float32),
                            np.zeros((1, t, b), bool), np.zeros((1, t, 3), np.float32), np.zeros((1, t), np.float32))
        jax.block_until_ready(pipeline.classify_windows(empty, self._angles32, self._num, self._window_key(0),
                                                        **self._static))
        if self._refine:
            blank = _Prepared(0, 0.0, np.zeros(b, np.float32), np.zeros(b, bool), np.zeros(3), np.zeros(3))
            self._align(blank, blank)
        return time.perf_counter() - t0

    def push(self, ranges_m, laser_pose, stamp: float, valid=None) -> list[LabelledScan]:
        """Add one scan; return the scans that became ready (possibly none), oldest first.

        Args:
          ranges_m: (n_beams,) ranges, metres.
          laser_pose: (3,) laser pose (x_m, y_m, theta_rad) in the odometry frame.
          stamp: time stamp, greater than the previous one.
          valid: (n_beams,) bool, where the beam returned; default: finite ranges strictly
            between ``min_range_m`` and ``max_range_m`` (the readers' rule).

        Raises:
          InputError: wrong shapes, a stamp that does not increase, a non-finite pose, or a
            closed stream.
        """
        if self._closed:
            raise InputError(f"{self.source}: the stream was flushed; start a new one")
        where = f"{self.source}: scan {self._n_pushed}"
        r = np.asarray(ranges_m, np.float32)
        if r.shape != (self.n_beams,):
            raise InputError(f"{where}: ranges have shape {r.shape}; expected ({self.n_beams},)")
        if valid is None:
            p = self.params
            v = np.isfinite(r) & (r > p.min_range_m) & (r < p.max_range_m)
        else:
            v = np.asarray(valid, bool)
            if v.shape != (self.n_beams,):
                raise InputError(f"{where}: valid has shape {v.shape}; expected ({self.n_beams},)")
        pose = np.asarray(laser_pose, np.float64)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise InputError(f"{where}: laser pose {pose.tolist()}; expected 3 finite numbers (x_m, y_m, theta_rad)")
        stamp = float(stamp)
        if not math.isfinite(stamp) or stamp <= self._last_stamp:
            raise InputError(f"{where}: stamp {stamp!r} does not come after the previous one "
                             f"({self._last_stamp!r}); expected increasing stamps")
        self._last_stamp = stamp
        scan = _Prepared(self._n_pushed, stamp, r.copy(), v.copy(), pose, pose.copy())
        self._n_pushed += 1
        out = []
        for s in self._offset.push(scan):  # each added scan may complete a window: label it
            self._add(s)  # before the next one overwrites the oldest scan of the ring
            out += self._emit(final=False)
        return out

    def flush(self) -> list[LabelledScan]:
        """Label every scan not labelled yet, with the windows the batch path uses at the log's
        end, and close the stream.

        Raises:
          InputError: fewer than ``window + 1`` scans were pushed (as ``classify_log``).
        """
        if self._closed:
            return []
        pipeline.check_length(self._n_pushed, self.window, self.source)
        out = []
        for s in self._offset.flush():
            self._add(s)
            out += self._emit(final=False)
        out += self._emit(final=True)
        self._closed = True
        return out

    # ---------------------------------------------------------------- steps

    def _add(self, scan: _Prepared) -> None:
        """Refine the scan's pose (scan_to_scan) and put it in the ring."""
        k = scan.index
        slot, r = k % (self.window + 1), self.window + 1
        if k == 0:
            pose, cum = scan.pose, 0.0
        else:
            prev_slot = (k - 1) % r
            prev_pose = self._poses[prev_slot]
            pose = self._refined(scan, prev_pose) if self._refine else scan.pose
            step = path_length(np.stack([prev_pose, pose]))[1]
            cum = self._cum[prev_slot] + step
        self._ranges[slot], self._valid[slot] = scan.ranges_m, scan.valid
        self._poses[slot], self._cum[slot], self._stamps[slot] = pose, cum, scan.stamp
        self._odom[slot] = scan.laser_pose
        self._prev = scan
        self._n_prepared = k + 1

    def _refined(self, scan: _Prepared, prev_final: np.ndarray) -> np.ndarray:
        """The final pose of ``scan``: the previous final pose composed with the aligned (or,
        where the alignment fails, the odometry) increment, as ``refine_poses`` does."""
        aligned, odo = self._align(self._prev, scan)
        corr = aligned - odo
        corr[:, 2] = np.angle(np.exp(1j * corr[:, 2]))
        ok = (np.all(np.isfinite(aligned), axis=1) & (np.hypot(corr[:, 0], corr[:, 1]) <= poses.MAX_CORRECTION_M)
              & (np.abs(corr[:, 2]) <= poses.MAX_CORRECTION_RAD))
        inc = np.where(ok[:, None], aligned, odo)[0]
        return se2.compose(prev_final, inc, wrap=False)

    def _align(self, prev: _Prepared, scan: _Prepared) -> tuple[np.ndarray, np.ndarray]:
        """(1, 3) aligned and odometry increments of ``scan`` in ``prev``'s frame: the batch's
        ``align_consecutive`` on the two scans, in a call of one pair, or with ``exact`` padded
        to ``poses.MIN_CHUNK`` pairs (the pair gets the bits it gets in the batch)."""
        pair = LaserLog(np.stack([prev.ranges_m, scan.ranges_m]), np.stack([prev.valid, scan.valid]),
                        self.beam_angles_rad, np.stack([prev.pose, scan.pose]), np.array([prev.stamp, scan.stamp]),
                        self.source)
        return poses.align_consecutive(pair, self.params, chunk=poses.MIN_CHUNK if self.exact else 1)

    def _emit(self, final: bool) -> list[LabelledScan]:
        t, out = self.window, []
        last = self._n_prepared - 1
        while self._next < self._n_prepared:
            k = self._next
            if final:
                start = int(np.clip(k - self.back, 0, self._n_pushed - 1 - t))
            else:
                start = max(k - self.back, 0)
                if start + t > last:
                    break
            out.append(self._label(k, start))
            self._next += 1
        return out

    def _label(self, k: int, start: int) -> LabelledScan:
        """Labels of scan ``k`` from the window of block ``start .. start + t``."""
        r = self.window + 1
        block = np.arange(start, start + r)
        nbr = block[block != k]
        slots_nbr, slot = nbr % r, k % r
        # the batch path's float64 arithmetic on the same absolute poses and path lengths
        local = np.concatenate([[slot], slots_nbr])
        rel = relative_poses(self._poses[local], np.array([0]), np.arange(1, r)[None, :])
        travelled = np.abs(self._cum[slots_nbr] - self._cum[slot])[None, :]
        batch = WindowBatch(
            ranges_ref=self._ranges[slot][None], valid_ref=self._valid[slot][None],
            ranges_nbr=self._ranges[slots_nbr][None], valid_nbr=self._valid[slots_nbr][None],
            rel_pose=rel.astype(np.float32), travelled_m=travelled.astype(np.float32),
        )
        labels, energy, iterations, status, players = jax.device_get(pipeline.classify_windows(
            batch, self._angles32, self._num, self._window_key(k), **self._static))
        return LabelledScan(k, float(self._stamps[slot]), labels[0], self._ranges[slot].copy(),
                            self._valid[slot].copy(), self._odom[slot].copy(), self._poses[slot].copy(),
                            float(energy[0]), int(iterations[0]), int(status[0]), int(players[0]))

    def _window_key(self, k: int) -> np.ndarray:
        """(1, 2) the PRNG key of window ``k``: ``fold_in(PRNGKey(seed), k)``, i.e. row ``k`` of the
        batch path's ``split(PRNGKey(seed), n)``; made :data:`_KEY_BLOCK` at a time (one call)."""
        block, row = divmod(k, _KEY_BLOCK)
        if self._keys_block != block:
            first = block * _KEY_BLOCK
            self._keys = np.asarray(_fold_in_many(self._key, jnp.arange(first, first + _KEY_BLOCK, dtype=jnp.uint32)))
            self._keys_block = block
        return self._keys[row:row + 1]


def stream_log(log: LaserLog, params: Params | None = None, *, seed: int = 0, exact: bool = False
               ) -> Iterator[LabelledScan]:
    """Push every scan of ``log`` through a :class:`Stream` (``exact`` as there), then flush;
    yield the labelled scans in order (as they become ready)."""
    s = Stream(params, beam_angles_rad=log.beam_angles_rad, seed=seed, source=log.source, exact=exact)
    for k in range(log.n_scans):
        yield from s.push(log.ranges_m[k], log.laser_poses[k], log.stamps[k], log.valid[k])
    yield from s.flush()

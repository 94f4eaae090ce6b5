"""Replay a log through a :class:`~dynslam_jax.online.Stream` at its recorded rate, the way a
laser would deliver it, and measure what a robot would see: the time each arrival costs, the
time from a scan's arrival to its labels, and whether the work kept up with the laser.

The outputs (``McapOutput``, ``LiveView``, anything with ``scan(labelled, pose)``,
``grid(grid, stamp)``) get each labelled scan as soon as it is produced; with a mapper
(:class:`~dynslam_jax.online.mapper.OnlineMapper`) the scans are shown at the mapper's pose and
the grid goes out every ``map_every`` labelled scans and at the end. No printing here.
"""

from __future__ import annotations

import time
from typing import Callable, NamedTuple, Sequence

import numpy as np

from ..log import LaserLog
from .mapper import OnlineMapper
from .stream import LabelledScan, Stream

__all__ = ["ReplayStats", "replay", "lateness"]


class ReplayStats(NamedTuple):
    """What :func:`replay` measured (seconds)."""

    push_s: np.ndarray  # (n_scans,) time in Stream.push for each arriving scan (the labelling it set off)
    step_s: np.ndarray  # (n_scans,) all the work an arrival set off: push, mapper, outputs
    latency_s: np.ndarray  # (n_scans,) from a scan's arrival to its labels being sent out
    late_s: np.ndarray  # (n_scans,) how long after its due time each scan was pushed (0 on time)
    flush_s: float  # flush() and the outputs of the tail
    period_s: float  # the laser's median interval between scans at the replay rate (rate 0: recorded)
    rate: float  # the replay rate (0: as fast as possible)
    wall_s: float  # the whole replay
    dynamic: int  # beams labelled dynamic
    returns: int  # beams with a return

    def kept_up(self) -> bool:
        """Never a whole laser period behind. At rate 0 this is judged on the recorded
        intervals (:func:`lateness` of the measured step times): would it keep up live."""
        return bool(np.max(self.behind_s(), initial=0.0) < self.period_s)

    def behind_s(self) -> np.ndarray:
        """(n_scans,) lateness of each arrival: measured when paced, simulated at rate 0."""
        if self.rate > 0:
            return self.late_s
        return lateness(self.step_s, np.full(max(len(self.step_s) - 1, 0), self.period_s))


def lateness(step_s: np.ndarray, interval_s: np.ndarray) -> np.ndarray:
    """(n,) how far behind its due time each scan would be started, if scan k's work takes
    ``step_s[k]`` and scan k + 1 is due ``interval_s[k]`` after scan k (a queue of one server)."""
    late = np.zeros(len(step_s))
    for k in range(1, len(step_s)):
        late[k] = max(0.0, late[k - 1] + step_s[k - 1] - interval_s[k - 1])
    return late


def replay(log: LaserLog, stream: Stream, outputs: Sequence = (), *, rate: float = 1.0,
           mapper: OnlineMapper | None = None, map_every: int = 10, stop: Callable[[], None] | None = None,
           progress: Callable[[int, int, float], None] | None = None,
           clock: Callable[[], float] = time.perf_counter, sleep: Callable[[float], None] = time.sleep
           ) -> ReplayStats:
    """Push the scans of ``log`` into ``stream`` at ``rate`` times the recorded rate (0: as
    fast as possible), send every labelled scan to ``outputs``, then flush.

    ``stop()`` is called between scans (it may raise, e.g. on Ctrl-C); ``progress(labelled,
    n_scans, latency_s)`` after each labelled scan, with its latency from arrival to labels. ``clock`` and ``sleep``
    are the time source (tests pass a fake one).
    """
    n = log.n_scans
    push_s, step_s = np.zeros(n), np.zeros(n)
    latency_s, late_s, arrival = np.zeros(n), np.zeros(n), np.zeros(n)
    dt = np.diff(log.stamps)
    period = float(np.median(dt)) / rate if (rate > 0 and len(dt)) else (float(np.median(dt)) if len(dt) else np.inf)
    counts = [0, 0, 0]  # dynamic beams, returns, labelled scans

    def send(done: list[LabelledScan]) -> None:
        for s in done:
            pose = mapper.add(s.ranges_m, s.valid, s.labels, s.laser_pose) if mapper is not None else s.pose
            for out in outputs:
                out.scan(s, pose)
            counts[0] += int((s.labels == 1).sum())
            counts[1] += int((s.labels >= 0).sum())
            counts[2] += 1
            if mapper is not None and counts[2] % map_every == 0:
                send_grid(s.stamp)
            latency_s[s.index] = clock() - arrival[s.index]
            if progress is not None:
                progress(counts[2], n, float(latency_s[s.index]))

    def send_grid(stamp: float) -> None:
        g = mapper.grid.grid()
        for out in outputs:
            out.grid(g, stamp)

    t0 = clock()
    for k in range(n):
        if stop is not None:
            stop()
        if rate > 0:
            due = t0 + (log.stamps[k] - log.stamps[0]) / rate
            now = clock()
            if now < due:
                sleep(due - now)
            arrival[k] = due
            late_s[k] = max(0.0, clock() - due)
        else:
            arrival[k] = clock()
        a = clock()
        done = stream.push(log.ranges_m[k], log.laser_poses[k], log.stamps[k], log.valid[k])
        b = clock()
        send(done)
        push_s[k], step_s[k] = b - a, clock() - a
    a = clock()
    tail = stream.flush()
    send(tail)
    if mapper is not None and counts[2] % map_every:
        send_grid(log.stamps[-1])
    flush_s = clock() - a
    return ReplayStats(push_s, step_s, latency_s, late_s, flush_s, period, rate, clock() - t0, counts[0], counts[1])

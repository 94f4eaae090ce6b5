"""Robot trajectories in time: drive along waypoints, turn smoothly or stop and turn in place.

A :class:`Trajectory` is the true pose sampled on a fine time grid (10 ms by default), read at
any time by linear interpolation; :func:`simulate` casts the laser from it and integrates the
odometry on its grid. :func:`drive` builds one from waypoints: straight legs at a cruise speed
with a limited acceleration, and at each corner either an arc (the robot keeps moving and
turns at a chosen rate, radius = speed / rate) or a stop, a pause and a rotation in place with
a trapezoidal turn-rate profile. Units: metres, radians, seconds.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np
from ..errors import ConfigError

__all__ = ["Trajectory", "drive"]


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """True laser poses on a time grid.

    Attributes:
      t: (M,) strictly increasing times, seconds, from 0.
      poses: (M, 3) x_m, y_m, theta_rad (theta continuous: not wrapped).
    """

    t: np.ndarray
    poses: np.ndarray

    def at(self, times: np.ndarray) -> np.ndarray:
        """(N, 3) poses at ``times`` (N,), linearly interpolated; held outside the grid."""
        times = np.asarray(times, np.float64)
        return np.stack([np.interp(times, self.t, self.poses[:, j]) for j in range(3)], axis=-1)

    def turn_rate(self, times: np.ndarray) -> np.ndarray:
        """(N,) turn rate, rad/s, at ``times`` (from the grid's finite differences)."""
        rate = np.diff(self.poses[:, 2]) / np.diff(self.t)
        mid = 0.5 * (self.t[1:] + self.t[:-1])
        return np.interp(np.asarray(times, np.float64), mid, rate, left=0.0, right=0.0)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])


# A phase is (duration_s, fn(tau) -> (x, y, theta) arrays) for local times tau in [0, duration].
_Phase = tuple[float, Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]]


def _straight(p0: np.ndarray, heading: float, length: float, v0: float, v1: float, vmax: float, accel: float) -> _Phase:
    """A straight leg from speed v0 to v1 (cruise vmax, acceleration accel where it fits)."""
    vp = min(vmax, math.sqrt(max(accel * length + 0.5 * (v0 * v0 + v1 * v1), 0.0)))
    if vp < max(v0, v1):  # too short to reach v0 -> v1 at accel: one uniform ramp between them
        vp = max(v0, v1)
        a_up = (vp * vp - v0 * v0) / (2 * length) if vp > v0 else 0.0
        a_dn = (vp * vp - v1 * v1) / (2 * length) if vp > v1 else 0.0
    else:
        a_up = a_dn = accel
    t_up = (vp - v0) / a_up if a_up > 0 else 0.0
    t_dn = (vp - v1) / a_dn if a_dn > 0 else 0.0
    d_up = 0.5 * (v0 + vp) * t_up
    d_dn = 0.5 * (vp + v1) * t_dn
    d_cruise = max(length - d_up - d_dn, 0.0)
    t_cruise = d_cruise / vp if vp > 0 else 0.0
    duration = t_up + t_cruise + t_dn
    u = np.array([math.cos(heading), math.sin(heading)])

    def fn(tau):
        s = np.where(
            tau < t_up, v0 * tau + 0.5 * a_up * tau**2,
            np.where(tau < t_up + t_cruise, d_up + vp * (tau - t_up),
                     d_up + d_cruise + vp * (tau - t_up - t_cruise) - 0.5 * a_dn * (tau - t_up - t_cruise) ** 2))
        s = np.minimum(s, length)
        return p0[0] + s * u[0], p0[1] + s * u[1], np.full(tau.shape, heading)

    return duration, fn


def _arc(p0: np.ndarray, heading: float, turn: float, radius: float, speed: float) -> _Phase:
    """A circular arc turning by ``turn`` (signed) at ``speed`` from p0 and heading."""
    sign = math.copysign(1.0, turn)
    centre = p0 + radius * np.array([-math.sin(heading), math.cos(heading)]) * sign
    rate = sign * speed / radius
    a0 = heading - sign * math.pi / 2  # direction centre -> robot

    def fn(tau):
        a = a0 + rate * tau
        return centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), heading + rate * tau

    return abs(turn) / (speed / radius), fn


def _rotate(p: np.ndarray, heading: float, turn: float, rate: float, accel: float) -> _Phase:
    """A rotation in place by ``turn`` (signed): trapezoidal turn rate, peak ``rate``."""
    big = abs(turn)
    wp = min(rate, math.sqrt(big * accel))
    t_up = wp / accel
    t_cruise = max(big - wp * t_up, 0.0) / wp
    duration = 2 * t_up + t_cruise
    sign = math.copysign(1.0, turn)

    def fn(tau):
        tau = np.minimum(tau, duration)
        th = np.where(tau < t_up, 0.5 * accel * tau**2,
                      np.where(tau < t_up + t_cruise, 0.5 * wp * t_up + wp * (tau - t_up),
                               big - 0.5 * accel * (duration - tau) ** 2))
        return np.full(tau.shape, p[0]), np.full(tau.shape, p[1]), heading + sign * th

    return duration, fn


def _still(p: np.ndarray, heading: float, duration: float) -> _Phase:
    def fn(tau):
        return np.full(tau.shape, p[0]), np.full(tau.shape, p[1]), np.full(tau.shape, heading)

    return duration, fn


def drive(
    waypoints: np.ndarray,
    *,
    speed_mps: float,
    in_place: np.ndarray,
    turn_rates_rad_s: np.ndarray,
    duration_s: float,
    accel_mps2: float = 0.8,
    turn_accel_rad_s2: float = 3.0,
    pause_s: float = 0.3,
    dt_s: float = 0.01,
) -> Trajectory:
    """The trajectory along ``waypoints`` (P, 2), sampled every ``dt_s`` up to ``duration_s``.

    The robot starts still at the first waypoint facing the second, cruises at ``speed_mps``
    and stops at the last (then stands). At waypoint i (0 < i < P-1) it turns by the corner's
    angle at peak rate ``turn_rates_rad_s[i]`` (P,): if ``in_place[i]`` (P,) bool, it stops,
    pauses ``pause_s``, rotates in place (angular acceleration ``turn_accel_rad_s2``) and
    pauses again; otherwise it follows an arc of radius speed / rate. A corner sharper than
    150 deg, or whose arc does not fit in the legs beside it, is turned in place. Collinear
    waypoints are passed straight through.
    """
    pts = np.asarray(waypoints, np.float64)
    keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]
    pts, in_place, rates = pts[keep], np.asarray(in_place, bool)[keep], np.asarray(turn_rates_rad_s, float)[keep]
    if len(pts) < 2:
        raise ConfigError("drive: expected at least two distinct waypoints")
    legs = np.diff(pts, axis=0)
    length = np.linalg.norm(legs, axis=1)
    head = np.arctan2(legs[:, 1], legs[:, 0])
    turns = np.angle(np.exp(1j * np.diff(head)))  # (P-2,) signed corner angles
    turns = np.where(np.abs(turns) > math.pi - 1e-9, math.pi, turns)
    # Per corner: the arc's tangent length (0 for a stop and turn in place, or no turn).
    kind, radius, cut = [], [], np.zeros(len(pts))
    for c in range(1, len(pts) - 1):
        th = turns[c - 1]
        if abs(th) < 1e-6:
            kind.append("straight"), radius.append(0.0)
            continue
        r = speed_mps / rates[c]
        tangent = r * math.tan(abs(th) / 2) if abs(th) < math.radians(150) else math.inf
        if in_place[c] or tangent > 0.45 * min(length[c - 1], length[c]):
            kind.append("rotate"), radius.append(0.0)
        else:
            kind.append("arc"), radius.append(r)
            cut[c] = tangent
    phases: list[_Phase] = []
    heading = float(head[0])
    for i in range(len(legs)):
        start_kind = kind[i - 1] if i > 0 else "stop"
        end_kind = kind[i] if i < len(legs) - 1 else "stop"
        u = legs[i] / length[i]
        p0 = pts[i] + cut[i] * u
        seg = length[i] - cut[i] - cut[i + 1]
        v0 = 0.0 if start_kind in ("stop", "rotate") else speed_mps
        v1 = 0.0 if end_kind in ("stop", "rotate") else speed_mps
        if seg > 1e-9:
            phases.append(_straight(p0, heading, seg, v0, v1, speed_mps, accel_mps2))
        if i == len(legs) - 1:
            break
        th = float(turns[i])
        corner = pts[i + 1]
        if end_kind == "arc":
            phases.append(_arc(corner - cut[i + 1] * u, heading, th, radius[i], speed_mps))
        elif end_kind == "rotate":
            phases.append(_still(corner, heading, pause_s))
            phases.append(_rotate(corner, heading, th, float(rates[i + 1]), turn_accel_rad_s2))
            phases.append(_still(corner, heading + th, pause_s))
        heading += th
    t = np.arange(int(math.ceil(duration_s / dt_s)) + 1) * dt_s
    poses = np.empty((len(t), 3))
    start = 0.0
    last = (pts[-1, 0], pts[-1, 1], heading)
    done = np.zeros(len(t), bool)
    for duration, fn in phases:
        sel = (t >= start) & (t < start + duration) & ~done
        if sel.any():
            x, y, th = fn(t[sel] - start)
            poses[sel, 0], poses[sel, 1], poses[sel, 2] = x, y, th
            done |= sel
        start += duration
        if start > t[-1]:
            break
    poses[~done] = last  # after the last waypoint: standing still
    return Trajectory(t, poses)

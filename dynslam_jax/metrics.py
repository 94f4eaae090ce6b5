"""Per-beam accuracy of dynamic-beam labels, as the dynamic-point-removal literature reports it.

Following the KTH DynamicMap benchmark: a beam is *kept* only if it is labelled static (0);
labelled dynamic (1) or no return (-1), it is removed. Only beams with a return in the truth
count.

* SA (static accuracy) = static beams kept / static beams;
* DA (dynamic accuracy) = dynamic beams removed / dynamic beams (the recall of 'dynamic');
* AA = sqrt(SA * DA);
* precision = dynamic beams removed / beams removed; F1 = 2 P R / (P + R).

A ratio whose denominator is zero (no dynamic beam in the truth, nothing removed) is NaN, not a
made-up 0 or 1.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .errors import InputError

__all__ = ["Scores", "score", "format_scores"]


class Scores(NamedTuple):
    sa: float  # static beams kept / static beams
    da: float  # dynamic beams removed / dynamic beams
    aa: float  # sqrt(SA * DA)
    precision: float  # dynamic beams removed / beams removed
    recall: float  # = DA
    f1: float
    n_static: int  # beams static in the truth
    n_dynamic: int  # beams dynamic in the truth
    static_kept: int
    dynamic_removed: int
    static_removed: int  # false positives of 'dynamic'

    def to_dict(self) -> dict:
        """Plain dict, NaN as None (for JSON)."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in self._asdict().items()}


def _ratio(num: int, den: int) -> float:
    return num / den if den > 0 else math.nan


def score(truth: np.ndarray, pred: np.ndarray) -> Scores:
    """Scores of predicted labels ``pred`` against ``truth``, both (n_scans, n_beams) in {-1, 0, 1}.

    Raises:
      InputError: if the shapes differ.
    """
    truth, pred = np.asarray(truth), np.asarray(pred)
    if truth.shape != pred.shape:
        raise InputError(f"truth has shape {truth.shape} but the prediction {pred.shape}; expected the same")
    static, dynamic = truth == 0, truth == 1
    removed = pred != 0
    n_static, n_dynamic = int(static.sum()), int(dynamic.sum())
    kept = int((static & ~removed).sum())
    dyn_removed = int((dynamic & removed).sum())
    fp = int((static & removed).sum())
    sa, da = _ratio(kept, n_static), _ratio(dyn_removed, n_dynamic)
    precision = _ratio(dyn_removed, dyn_removed + fp)
    f1 = 2 * precision * da / (precision + da) if precision + da > 0 else math.nan
    return Scores(
        sa=sa, da=da, aa=math.sqrt(sa * da), precision=precision, recall=da, f1=f1,
        n_static=n_static, n_dynamic=n_dynamic, static_kept=kept, dynamic_removed=dyn_removed, static_removed=fp,
    )


def format_scores(s: Scores) -> str:
    """A small readable table of ``s``."""

    def pct(v: float) -> str:
        return "   n/a" if math.isnan(v) else f"{100 * v:6.2f}"

    rows = [
        ("SA  static kept", pct(s.sa), f"{s.static_kept} of {s.n_static}"),
        ("DA  dynamic removed", pct(s.da), f"{s.dynamic_removed} of {s.n_dynamic}"),
        ("AA  sqrt(SA*DA)", pct(s.aa), ""),
        ("precision (dynamic)", pct(s.precision), f"{s.dynamic_removed} of {s.dynamic_removed + s.static_removed} removed"),
        ("recall (dynamic)", pct(s.recall), ""),
        ("F1 (dynamic)", pct(s.f1), ""),
    ]
    lines = [f"{'score':<22}{'%':>7}  beams", "-" * 48]
    lines += [f"{name:<22}{value:>7}  {note}".rstrip() for name, value, note in rows]
    return "\n".join(lines)

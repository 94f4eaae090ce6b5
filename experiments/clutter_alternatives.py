"""Three changes aimed at robotdata5's clutter, measured and not kept (docs/accuracy.md: the unseen clutter).

    PYTHONPATH=. python experiments/clutter_alternatives.py

Robotdata5's dynamic labels sit at depth jumps (thin furniture legs, mixed pixels); the ``furnished``
families reproduce them. Each alternative below replaces one piece of the default pipeline for the run
(by patching it in this script only; none is an option of the library) and is scored, with the defaults'
values otherwise, on training seeds 1-2 of four families (AA; SA without movers) and on the real logs
(pseudo-AA, confirmed share; ``experiments/real_logs.py`` explains both):

* ``jump prior``: the field gets a static-leaning term 0.05 Z on every player at a depth jump (no
  neighbouring beam on its surface, or a nearer neighbour across a jump);
* ``quantile 0.3``: the evidence is the 30th percentile of the displacements over the observing
  companions instead of the median (a beam must be displaced in 70 % of its window to count);
* ``monotone``: the evidence is the median of each displacement's lower envelope towards the window's
  ends (a mover's displacement does not shrink as the time gap grows; a flickering leg's does).

Prints the table and writes it to experiments/results/clutter_alternatives.md.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import dynslam_jax.classifier as classifier
import dynslam_jax.pipeline as pipeline
from dynslam_jax import Params, classify_log, read_log
from dynslam_jax.core import energy as energy_mod
from dynslam_jax.core.features import observed_median, observed_quantile
from dynslam_jax.evidence import evidence_scores, icp_poses, pseudo_labels
from dynslam_jax.metrics import score
from dynslam_jax.sim import make_scene
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("DYNSLAM_DATA", ROOT.parent / "shared" / "data"))
FAMILIES = ("furnished_static", "furnished", "crowd", "stop_and_go")
SEEDS = (1, 2)
ORIGINAL_TERMS, ORIGINAL_EVIDENCE = energy_mod.energy_terms, classifier.player_evidence


def jump_prior(weight: float):
    def terms(feats, num, *, ordered, span, evidence=None, pair_normalise=False):
        t = ORIGINAL_TERMS(feats, num, ordered=ordered, span=span, evidence=evidence, pair_normalise=pair_normalise)
        if not ordered:
            return t
        mask, pts = feats.player, feats.points
        r = jnp.sqrt(jnp.sum(pts * pts, axis=-1))
        right = energy_mod.scan_neighbour_bands(pts, mask, num.smooth_radius_m, num.smooth_per_range, 1)[0] > 0
        left = jnp.concatenate([jnp.zeros((1,), bool), right[:-1]])
        m_l = jnp.concatenate([jnp.zeros((1,), bool), mask[:-1]])
        m_r = jnp.concatenate([mask[1:], jnp.zeros((1,), bool)])
        r_l, r_r = jnp.concatenate([r[:1], r[:-1]]), jnp.concatenate([r[1:], r[-1:]])
        behind = (m_l & ~left & (r_l < r)) | (m_r & ~right & (r_r < r))
        jump = (behind | (~left & ~right)) & mask
        return t._replace(h=t.h + weight * t.scale * jump.astype(t.h.dtype))
    return terms


def quantile_evidence(q: float):
    def evidence(feats, kind):
        return observed_quantile(feats.d, feats.observed, q)
    return evidence


def monotone_evidence(feats, kind):
    # centred windows: the first half of the companions precede the reference, the second follow it
    d, obs = feats.d, feats.observed
    h = d.shape[0] // 2
    big = jnp.where(obs, d, jnp.inf)
    env = jnp.concatenate([jax.lax.cummin(big[:h], axis=0), jax.lax.cummin(big[h:][::-1], axis=0)[::-1]])
    return observed_median(jnp.where(obs, jnp.where(jnp.isfinite(env), env, d), 0.0), obs)


ALTERNATIVES = [("defaults", None, None), ("jump prior", jump_prior(0.05), None),
                ("quantile 0.3", None, quantile_evidence(0.3)), ("monotone", None, monotone_evidence)]


def main() -> None:
    t0 = time.perf_counter()
    scenes = [(f, make_scene(f, s)) for f in FAMILIES for s in SEEDS]
    logs = []
    for path in sorted(DATA.glob("*.log")):
        log = read_log(path)
        logs.append((path.stem, log, pseudo_labels(log, icp_poses(log))))
    head = ["alternative"] + [f"{f} ({'SA' if f.endswith('_static') else 'AA'})" for f in FAMILIES]
    head += [f"{name}: pseudo-AA / confirmed" for name, _, _ in logs]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, terms, evidence in ALTERNATIVES:
        energy_mod.energy_terms = classifier.energy_terms = terms or ORIGINAL_TERMS
        classifier.player_evidence = pipeline.player_evidence = evidence or ORIGINAL_EVIDENCE
        jax.clear_caches()  # the compiled programs hold the functions they were traced with
        per = {f: [] for f in FAMILIES}
        for fam, sc in scenes:
            r = score(sc.truth, classify_log(sc.log, Params()).labels)
            per[fam].append(r.sa if fam.endswith("_static") else r.aa)
        cells = [f"{np.mean(per[f]):.4f}" for f in FAMILIES]
        for _, log, ev in logs:
            s = evidence_scores(log, classify_log(log, Params()).labels, ev)
            cells.append(f"{s.pseudo_aa:.3f} / {s.dynamic_confirmed:.3f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    energy_mod.energy_terms = classifier.energy_terms = ORIGINAL_TERMS
    classifier.player_evidence = pipeline.player_evidence = ORIGINAL_EVIDENCE
    text = "\n".join(lines) + f"\n\nSeeds {', '.join(map(str, SEEDS))} (training); total {time.perf_counter() - t0:.0f} s."
    print(text)
    out = ROOT / "experiments" / "results" / "clutter_alternatives.md"
    out.write_text("# clutter_alternatives\n\n`PYTHONPATH=. python experiments/clutter_alternatives.py`\n\n" + text + "\n\n" + provenance() + "\n")


if __name__ == "__main__":
    main()

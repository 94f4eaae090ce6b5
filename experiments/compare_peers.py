"""Per-beam accuracy of dynslam-jax against DUFOMap and a naive baseline, with odometry only.

    PYTHONPATH=. python experiments/compare_peers.py           # held-back seeds 11, 12, 13
    PYTHONPATH=. python experiments/compare_peers.py --quick   # seed 11 only, a tiny DUFOMap grid

Scenes: every family of dynslam_jax.sim.SCENES at its default parameters, seeds 11, 12 and 13
(never 1-3, on which the defaults and the best single threshold were chosen). Every method sees the log only: ranges and the
drifting odometry poses (``log.laser_poses``), never the true poses. Scores
(dynslam_jax.metrics.score) pool the beams of a family's seeds.

Methods:

* dynslam-jax with its defaults (``Params()``, the map pass off: every row scores the window labels,
  which it leaves unchanged; map labels are ``compare_map_labels.py``'s) and the paper-faithful configuration
  (``Params.paper()``); a cumulative chain of options from the paper's configuration to the
  defaults, one change a row; the defaults with in-window scan alignment (align_iterations=2).
* DUFOMap (``pip install dufomap``, the ``peers`` extra; skipped with a message if missing), fed
  the same poses, each 2D scan repeated at several heights (dynslam_jax.peers). Its settings
  are chosen by a small grid maximising AA on ONE training scene (office, seed 1), then fixed.
* naive: a beam is dynamic if its endpoint has no neighbour within 0.2 m in most of the next
  5 scans (dynslam_jax.naive).

Time: wall seconds per scene (120 scans x 180 beams), after one warm-up run on the tuning scene
(so jit compilation is excluded), on this machine (2 shared cores; DUFOMap on 1 thread).

Real logs (../shared/data, no labels): share of valid beams labelled dynamic by the paper's
configuration and by the defaults, and a picture of a stretch of robotdata1 with a walking
person, labelled by both.

Writes experiments/results/compare_peers.md, experiments/figures/compare_peers.png and
experiments/figures/real_before_after.png.
"""

from __future__ import annotations

import argparse
import os
import itertools
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from dynslam_jax import Params, classify_log, read_log
from dynslam_jax.metrics import score
from dynslam_jax.naive import naive_labels
from dynslam_jax.peers import DufomapParams, dufomap_available, dufomap_removed_share
from dynslam_jax.sim import SCENES, make_scene
from dynslam_jax.tune import TRAIN_SCENES
from dynslam_jax.viz import plot_labels
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("DYNSLAM_DATA", ROOT.parent / "shared" / "data"))
RESULTS = ROOT / "experiments" / "results" / "compare_peers.md"
FIGURE = ROOT / "experiments" / "figures" / "compare_peers.png"
REAL_FIGURE = ROOT / "experiments" / "figures" / "real_before_after.png"
HELD_BACK = (11, 12, 13)
TUNE_SCENE = ("office", 1)  # a training seed: DUFOMap's settings are chosen here only


def static_family(truth_parts) -> bool:
    """A family without movers (scored by SA)."""
    return not any((t == 1).any() for t in truth_parts)


def headline(sc) -> float:
    """AA, or SA where there is nothing dynamic to find."""
    return sc.sa if math.isnan(sc.aa) else sc.aa


TRAIN = (1, 2, 3)  # the seeds the defaults and the best single threshold were chosen on
THRESHOLDS = tuple(float(t) for t in np.round(np.arange(0.5, 4.01, 0.25), 2))


def best_threshold(families, seeds=TRAIN) -> tuple[float, float]:
    """The init_threshold whose labels alone (solver 'threshold', the defaults' features) have
    the least mean error (1 - AA, SA where a family has no movers) over the families, on the
    training seeds: (threshold, that mean error)."""
    from dynslam_jax.tune import hard_labels, scene_windows

    base = Params(solver="threshold")
    groups = {f: scene_windows([f], list(seeds), base, every=2) for f in families}
    best, best_err = THRESHOLDS[0], math.inf
    for thr in THRESHOLDS:
        p = base.replace(init_threshold=thr)
        errs = []
        for f in families:
            truth = np.concatenate([g.truth.ravel() for g in groups[f]])
            pred = np.concatenate([np.where(g.valid, hard_labels(g, p), -1).ravel() for g in groups[f]])
            sc = score(truth, pred)
            errs.append(1 - (sc.sa if math.isnan(sc.aa) else sc.aa))
        if np.mean(errs) < best_err:
            best, best_err = thr, float(np.mean(errs))
    return best, best_err


def configurations(threshold: float | None = None) -> list[tuple[str, Params]]:
    """(row name, Params): the defaults; what the energy adds (its start alone, the best single
    threshold, each term alone and together); the pose step; the paper; the chain from the
    paper to the defaults."""
    d = Params(map_labels=False)  # every row scores the window labels only: no map pass (it leaves them unchanged)
    rows = [("dynslam-jax defaults", d),
            ("threshold start alone (solver threshold)", d.replace(solver="threshold"))]
    if threshold is not None:
        rows.append((f"best single threshold on the same features ({threshold:g}, training seeds)",
                     d.replace(solver="threshold", init_threshold=threshold)))
    rows += [
        ("paper's pairwise term alone", d.replace(field_weight=0.0, smooth_weight=0.0)),
        ("  pairwise + field", d.replace(smooth_weight=0.0)),
        ("  pairwise + coherence", d.replace(field_weight=0.0)),
        ("  field + coherence, no pairwise term", d.replace(pair_weight=0.0)),
        ("  all three, pairwise not normalised", d.replace(pair_normalise=False)),
        ("defaults with the log's odometry poses", d.replace(pose_refinement="odometry")),
        ("defaults + the estimated time offset", d.replace(find_time_offset=True)),
        ("defaults without delta growing with the turn", d.replace(delta_per_turn=0.0)),
        ("defaults with the mean as evidence", d.replace(evidence="mean")),
        ("defaults with in-window alignment (align_iterations=2)", d.replace(align_iterations=2)),
    ]
    chain = [
        ("paper + projective association", dict(association="projective")),
        ("  + centered windows", dict(window_placement="centered")),
        ("  + displacement static rule", dict(static_group="displacement")),
        ("  + unmatched static", dict(unmatched="static")),
        ("  + solver seeded", dict(solver="seeded")),
        ("  + scan-to-scan poses", dict(pose_refinement="scan_to_scan")),
        ("  + robust evidence and propensity (median, cap)", dict(evidence="median", propensity_cap=d.propensity_cap)),
        ("  + normalised pairwise term", dict(pair_normalise=True)),
        ("  + tuned values: delta, field, coherence (= defaults)",
         {n: getattr(d, n) for n in ("delta0_m", "delta_per_m", "delta_per_range", "delta_per_turn", "gate_radius_m",
                                     "sigma_min", "init_threshold", "pair_weight", "field_weight", "field_cap",
                                     "smooth_weight", "smooth_radius_m", "smooth_per_range", "smooth_contrast")}),
    ]
    rows.append(("paper-faithful (Params.paper())", Params.paper()))
    changes: dict = {}
    for name, step in chain:
        changes = {**changes, **step}
        rows.append((name, Params.paper(**changes)))
    # The chain must end exactly at the defaults, or the ablation does not explain them.
    if rows[-1][1] != d:
        diff = {k: v for k, v in d.to_dict().items() if rows[-1][1].to_dict()[k] != v}
        raise AssertionError(f"the ablation chain does not end at the defaults; still differs in {diff}")
    return rows


def dufomap_grid(quick: bool) -> list[DufomapParams]:
    """DUFOMap settings tried on the tuning scene (min_removed is applied to each run's shares)."""
    thin = (-0.1, 0.0, 0.1)
    tall = tuple(float(z) for z in np.round(np.arange(-0.5, 0.51, 0.1), 2))
    taller = tuple(float(z) for z in np.round(np.arange(-1.0, 1.01, 0.1), 2))
    if quick:
        return [DufomapParams(resolution_m=0.05, d_s_m=0.2, d_p=1, heights_m=tall, one_origin=True)]
    grid = []
    for res, d_s, d_p, heights, one in itertools.product(
            (0.05, 0.1), (0.1, 0.2), (0, 1, 2), (thin, tall, taller), (False, True)):
        grid.append(DufomapParams(resolution_m=res, d_s_m=d_s, d_p=d_p, heights_m=heights, one_origin=one))
    return grid


MIN_REMOVED = (0.0, 0.5)  # a beam is dynamic if more than this share of its copies is removed


def tune_dufomap(quick: bool) -> tuple[DufomapParams, float, int, float]:
    """(best settings, its AA, grid size, seconds) on the tuning scene, by AA."""
    scene = make_scene(*TUNE_SCENE)
    best, best_aa, n, t0 = None, -1.0, 0, time.perf_counter()
    for p in dufomap_grid(quick):
        share = dufomap_removed_share(scene.log, p)
        for mr in MIN_REMOVED:
            n += 1
            labels = np.where(scene.log.valid, (share > mr).astype(np.int8), np.int8(-1))
            aa = score(scene.truth, labels).aa
            if not math.isnan(aa) and aa > best_aa:
                best, best_aa = p._replace(min_removed=mr), aa
    return best, best_aa, n, time.perf_counter() - t0


def dufomap_labels_from(log, p: DufomapParams) -> np.ndarray:
    share = dufomap_removed_share(log, p)
    return np.where(log.valid, (share > p.min_removed).astype(np.int8), np.int8(-1))


def fmt(v: float) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3f}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="seed 11 only and a one-point DUFOMap grid (smoke run)")
    ap.add_argument("--no-real", action="store_true", help="skip the real logs")
    ap.add_argument("--figure-only", action="store_true", help="redraw the figure from the results file")
    args = ap.parse_args(argv)
    if args.figure_only:
        figure_from_results()
        return
    seeds = HELD_BACK[:1] if args.quick else HELD_BACK
    families = list(SCENES)
    t_start = time.perf_counter()

    # chosen on the families the defaults were tuned on (the furnished pair stays unseen by both)
    thr, thr_err = best_threshold(list(TRAIN_SCENES), TRAIN[:1] if args.quick else TRAIN)
    print(f"best single threshold on the training seeds: {thr:g} (mean error {thr_err:.4f})", flush=True)
    methods: list[tuple[str, object]] = [(name, p) for name, p in configurations(thr)]
    notes = []
    if dufomap_available():
        best, best_aa, n_grid, t_grid = tune_dufomap(args.quick)
        print(f"DUFOMap tuned on {TUNE_SCENE[0]} seed {TUNE_SCENE[1]}: {n_grid} settings in {t_grid:.0f} s; "
              f"best AA {best_aa:.3f} with {best}")
        notes.append(f"DUFOMap settings (grid of {n_grid} on {TUNE_SCENE[0]} seed {TUNE_SCENE[1]}, AA {best_aa:.3f} "
                     f"there): resolution {best.resolution_m} m, d_s {best.d_s_m} m, d_p {best.d_p}, "
                     f"heights {best.heights_m[0]}..{best.heights_m[-1]} m ({len(best.heights_m)} copies), "
                     f"{'one cloud per scan seen from z = 0' if best.one_origin else 'one cloud per height'}, "
                     f"dynamic if more than {best.min_removed:.0%} of copies removed")
        methods.append(("DUFOMap (tuned on office seed 1)", best))
    else:
        msg = "DUFOMap is not installed (pip install dufomap, or the 'peers' extra): its row is skipped"
        print(msg)
        notes.append(msg)
    methods.append(("naive (no neighbour within 0.2 m in most of the next 5 scans)", "naive"))

    def run(method, log):
        if isinstance(method, Params):
            return classify_log(log, method).labels
        if isinstance(method, DufomapParams):
            return dufomap_labels_from(log, method)
        return naive_labels(log, radius_m=0.2, next_scans=5)

    warm = make_scene(*TUNE_SCENE).log
    for _, m in methods:
        run(m, warm)

    truths = {f: [] for f in families}
    preds = {name: {f: [] for f in families} for name, _ in methods}
    seconds = {name: 0.0 for name, _ in methods}
    n_scenes = 0
    for fam in families:
        for seed in seeds:
            scene = make_scene(fam, seed)
            truths[fam].append(scene.truth.ravel())  # scenes of one family may differ in beams
            n_scenes += 1
            for name, m in methods:
                t0 = time.perf_counter()
                labels = run(m, scene.log)
                seconds[name] += time.perf_counter() - t0
                preds[name][fam].append(labels.ravel())
        print(f"{fam}: done ({time.perf_counter() - t_start:.0f} s)", flush=True)

    scores = {name: {f: score(np.concatenate(truths[f]), np.concatenate(preds[name][f])) for f in families}
              for name, _ in methods}

    static = {f for f in families if static_family(truths[f])}
    lines = [f"Held-back seeds {', '.join(map(str, seeds))} of every family, odometry poses; beams pooled per family.",
             "", "AA per family (SA for the families without movers); the mean error 1 - AA over the families with "
             "movers, over those the defaults were tuned on (dynslam_jax.tune.TRAIN_SCENES) and over all of them "
             "(with the unseen furnished); seconds per scene (120-200 scans).", ""]
    header = ("| method | " + " | ".join(f"{f} (SA)" if f in static else f for f in families)
              + " | mean error, movers | mean error, movers incl. unseen | s / scene |")
    lines += [header, "|" + "---|" * (len(families) + 4)]
    for name, _ in methods:
        cells = [fmt(headline(scores[name][f])) for f in families]
        err = np.mean([1 - scores[name][f].aa for f in families if f not in static and f in TRAIN_SCENES])
        err_all = np.mean([1 - scores[name][f].aa for f in families if f not in static])
        lines.append(f"| {name.strip()} | " + " | ".join(cells) + f" | {err:.4f} | {err_all:.4f} | "
                     f"{seconds[name] / n_scenes:.2f} |")
    lines += ["", "SA / DA / F1 per family.", ""]
    lines += ["| method | " + " | ".join(families) + " |", "|" + "---|" * (len(families) + 1)]
    for name, _ in methods:
        cells = [f"{fmt(s.sa)} / {fmt(s.da)} / {fmt(s.f1)}" for s in (scores[name][f] for f in families)]
        lines.append(f"| {name.strip()} | " + " | ".join(cells) + " |")
    lines += [""] + [f"- {n}" for n in notes]

    if not args.no_real:
        lines += ["", "Real logs (no labels): share of valid beams labelled dynamic.", "",
                  "| log | paper-faithful | defaults |", "|---|---|---|"]
        rd_labels = {}
        for log_name in ("robotdata1.log", "run_1.log"):
            log = read_log(DATA / log_name)
            shares = []
            for is_default, p in ((False, Params.paper()), (True, Params(map_labels=False))):
                lab = classify_log(log, p).labels
                shares.append((lab == 1).sum() / max(int(log.valid.sum()), 1))
                if log_name == "robotdata1.log":
                    rd_labels[is_default] = (log, lab)
            lines.append(f"| {log_name} | {shares[0]:.1%} | {shares[1]:.1%} |")
        stretch = real_before_after(rd_labels[False][0], rd_labels[False][1], rd_labels[True][1])
        lines += ["", f"Picture: robotdata1.log scans {stretch.start}-{stretch.stop - 1} "
                  f"({REAL_FIGURE.relative_to(ROOT)})."]

    figure(families, {name: [headline(scores[name][f]) for f in families] for name, _ in methods}, static)
    lines += ["", f"Total run time {time.perf_counter() - t_start:.0f} s."]
    text = "\n".join(lines)
    print(text)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text("# compare_peers\n\n`PYTHONPATH=. python experiments/compare_peers.py"
                       + (" --quick" if args.quick else "") + "`\n\n" + text + "\n\n" + provenance() + "\n")


def busiest_stretch(labels: np.ndarray, length: int = 30) -> slice:
    """The ``length`` scans with the most beams labelled dynamic (where a person walks)."""
    per_scan = (labels == 1).sum(axis=1)
    window = np.convolve(per_scan, np.ones(length), mode="valid")
    start = int(np.argmax(window))
    return slice(start, start + length)


def real_before_after(log, paper: np.ndarray, defaults: np.ndarray) -> slice:
    """Both labellings of robotdata1's busiest stretch (by the defaults) side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stretch = busiest_stretch(defaults)
    with tempfile.TemporaryDirectory() as tmp:
        a = plot_labels(log, paper, Path(tmp) / "paper.png", title="paper-faithful", scans=stretch)
        b = plot_labels(log, defaults, Path(tmp) / "defaults.png", title="defaults", scans=stretch)
        images = [plt.imread(a), plt.imread(b)]
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5))
    for ax, img in zip(axes, images):
        ax.imshow(img)
        ax.axis("off")
    fig.suptitle(f"robotdata1.log scans {stretch.start}-{stretch.stop - 1}: before (paper) and after (defaults)")
    fig.tight_layout()
    REAL_FIGURE.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(REAL_FIGURE, dpi=110)
    plt.close(fig)
    return stretch


FIGURE_ROWS = ("dynslam-jax defaults", "threshold start alone", "best single threshold", "paper's pairwise term alone",
               "paper-faithful", "DUFOMap", "naive")


def figure(families, values: dict[str, list[float]], static) -> None:
    """Bars of the headline score (AA; SA without movers) per family for the FIGURE_ROWS."""
    bar_figure(FIGURE, families, {n.strip(): v for n, v in values.items() if n.strip().startswith(FIGURE_ROWS)},
               static, line=0.95, ylabel="AA (SA for the families without movers)",
               title="Per-beam accuracy on held-back scenes, odometry poses", cmap="tab20", ncol=4)


def bar_figure(path: Path, families, values: dict[str, list[float]], static, *, line: float, ylabel: str, title: str,
               cmap: str, ncol: int) -> None:
    """One group of bars per family (a bar per row of ``values``; NaN drawn as 0), a dashed line
    at ``line``, the legend below; the families in ``static`` marked (SA)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(15, 6))
    width = 0.8 / len(values)
    x = np.arange(len(families))
    colours = plt.get_cmap(cmap)
    for i, (name, row) in enumerate(values.items()):
        vals = [0.0 if math.isnan(v) else v for v in row]
        ax.bar(x - 0.4 + (i + 0.5) * width, vals, width, label=name, color=colours(i))
    ax.axhline(line, color="k", lw=0.8, ls="--")
    ax.set_xticks(x, [f"{f} (SA)" if f in static else f for f in families], rotation=20, ha="right")
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 1.02)
    ax.set_title(title)
    ax.legend(fontsize=8, ncol=ncol, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def figure_from_results() -> None:
    """Redraw the figure from the AA table of RESULTS (no scoring)."""
    lines = [ln for ln in RESULTS.read_text().splitlines() if ln.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    families = [h.removesuffix(" (SA)") for h in header[1:]
                if h not in ("mean error, movers", "mean error, movers incl. unseen", "s / scene")]
    static = {h.removesuffix(" (SA)") for h in header if h.endswith(" (SA)")}
    values = {}
    for ln in lines[2:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        if len(cells) != len(header):
            break  # the next table
        values[cells[0]] = [float(c) for c in cells[1:1 + len(families)]]
    figure(families, values, static)


if __name__ == "__main__":
    main()

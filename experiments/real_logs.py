"""Label-free evidence on real logs: pseudo-labels from the whole log, turn bias, isolated beams.

    PYTHONPATH=. python experiments/real_logs.py                 # every log in ../shared/data
    PYTHONPATH=. python experiments/real_logs.py my.log other.log
    PYTHONPATH=. python experiments/real_logs.py --no-trust      # skip the simulated trust check

For each log (``DYNSLAM_DATA`` or ../shared/data, or the paths given): laser poses from ICP over
every return (``evidence.icp_poses``), pseudo-labels of the endpoints within 8 m
(``evidence.pseudo_labels``: seen through by scans 5-60 s away -> pseudo-dynamic, hit again and
again -> pseudo-static), then for each configuration: the share of returns labelled dynamic,
pseudo-AA (sqrt of the shares of pseudo-static beams labelled static and of pseudo-dynamic
beams labelled dynamic), the share of near beams labelled dynamic that are pseudo-dynamic
("confirmed"), the turn bias (dynamic share in the tenth of the scans that turn fastest / in the
rest), the turn bias of the errors (the same for pseudo-static beams labelled dynamic) beside
the log's own (its pseudo-dynamic beams) and of the catches (pseudo-dynamic beams labelled dynamic,
fast-turning tenth / rest), the share of dynamic beams with no dynamic neighbour beam, the share of
the near dynamic (and static) beams at a depth jump (``evidence.depth_jumps``: edges, thin objects,
mixed pixels), and median ranges. Per log, the share of its pseudo-dynamic beams that *moved within their own window* (their
window evidence, ``pipeline.window_evidence`` under the defaults, above ``init_threshold``): the
rest stood still for the whole window and are beyond any labelling by such windows, which bounds
pseudo-DA (and, where it is small, the confirmed share).

Trust check (simulated scenes, truth known): the pseudo-labels' precision (pseudo-dynamic beams
truly dynamic, pseudo-static truly static) and coverage, with the true poses and with the same
ICP poses, on held-back seed 11 of every family with movers; and the pseudo-AA of the defaults
beside their true AA.

Map labels, half-log cross-check (evidence the classifier did not see): the map labels of the even
scans of a log (``classify_log`` on the even scans alone) against the pseudo-labels the odd scans alone
give those endpoints (``evidence.cross_labels``, the same rule, ICP poses): precision (near beams with a
map label 1 that the odd half sees through, among those it judges) and recall (the odd half's
pseudo-dynamic beams labelled 1), and the same for the window labels of the even scans. Neither the
rays nor the algorithm of that evidence are the classifier's: its poses (ICP over every return, not
the map poses), its cells of 10 cm, and the odd scans only.

Pictures: the three stretches of 30 scans with the most near beams labelled dynamic by the
defaults, in the ICP frame: static grey, dynamic red, pseudo-dynamic outlined in blue
(experiments/figures/real_<log>.png). Table: experiments/results/real_logs.md.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

from dynslam_jax import Params, classify_log, read_log
from dynslam_jax.evidence import EvidenceParams, cross_labels, every_other, evidence_scores, icp_poses, pseudo_labels
from dynslam_jax.metrics import score
from dynslam_jax.pipeline import window_evidence
from dynslam_jax.sim import SCENES, make_scene
from provenance import provenance  # noqa: E402 (experiments/ is on the path)

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("DYNSLAM_DATA", ROOT.parent / "shared" / "data"))
FIGURES = ROOT / "experiments" / "figures"
RESULTS = ROOT / "experiments" / "results" / "real_logs.md"
STRETCH = 30


def configurations() -> list[tuple[str, Params]]:
    d = Params()
    return [
        ("defaults", d),
        ("defaults, odometry poses (no scan-to-scan)", d.replace(pose_refinement="odometry")),
        ("defaults + estimated time offset", d.replace(find_time_offset=True)),
        ("defaults, odometry poses + estimated time offset", d.replace(pose_refinement="odometry",
                                                                      find_time_offset=True)),
        ("threshold start alone", d.replace(solver="threshold")),
        ("paper-faithful", Params.paper()),
    ]


def fmt(v: float, digits: int = 3) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def busiest(labels: np.ndarray, near: np.ndarray, k: int = 3, length: int = STRETCH) -> list[slice]:
    """The ``k`` non-overlapping stretches of ``length`` scans with the most near dynamic beams."""
    per = ((labels == 1) & near).sum(axis=1).astype(np.float64)
    win = np.convolve(per, np.ones(length), mode="valid")
    out = []
    for _ in range(k):
        if not len(win) or win.max() <= 0:
            break
        s = int(np.argmax(win))
        out.append(slice(s, s + length))
        win[max(0, s - length + 1): s + length] = -1.0
    return out


def picture(name: str, log, poses, labels, ev, stretches, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ang = poses[:, 2:3] + log.beam_angles_rad[None, :]
    r = np.where(log.valid, log.ranges_m, np.nan)
    x, y = poses[:, 0:1] + r * np.cos(ang), poses[:, 1:2] + r * np.sin(ang)
    fig, axes = plt.subplots(1, len(stretches), figsize=(6.5 * len(stretches), 6.5), squeeze=False)
    for ax, s in zip(axes[0], stretches):
        near, lab, pl = ev.near[s], labels[s], ev.labels[s]
        X, Y = x[s], y[s]
        m = near & (lab == 0)
        ax.scatter(X[m], Y[m], s=2, c="0.65", lw=0, label="static")
        m = near & (lab == 1)
        ax.scatter(X[m], Y[m], s=7, c="red", lw=0, label="dynamic")
        m = near & (pl == 1)
        ax.scatter(X[m], Y[m], s=36, facecolors="none", edgecolors="tab:blue", lw=0.6, label="pseudo-dynamic")
        ax.plot(poses[s, 0], poses[s, 1], "k-", lw=1.2, label="laser path")
        ax.set_aspect("equal")
        ax.set_title(f"{name} scans {s.start}-{s.stop - 1}")
    handles, names = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=4, frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def trust_check(families, seed: int) -> list[str]:
    """Precision and coverage of the pseudo-labels against the truth on simulated scenes."""
    lines = ["| scene (seed %d) | poses | pseudo-dynamic: truly dynamic | pseudo-static: truly static | "
             "dynamic beams pseudo-dynamic | static beams pseudo-static | defaults: true AA | defaults: pseudo-AA |" % seed,
             "|---|---|---|---|---|---|---|---|"]
    for fam in families:
        sc = make_scene(fam, seed)
        labels = classify_log(sc.log, Params()).labels
        true_aa = score(sc.truth, labels).aa
        for pose_name, poses in (("true", sc.true_poses), ("ICP", icp_poses(sc.log))):
            ev = pseudo_labels(sc.log, poses)
            t = sc.truth
            near = ev.near & (t >= 0)
            pd, ps = (ev.labels == 1) & near, (ev.labels == 0) & near
            prec_d = float((t[pd] == 1).mean()) if pd.any() else float("nan")
            prec_s = float((t[ps] == 0).mean()) if ps.any() else float("nan")
            cov_d = float(pd[near & (t == 1)].mean()) if (near & (t == 1)).any() else float("nan")
            cov_s = float(ps[near & (t == 0)].mean())
            paa = evidence_scores(sc.log, labels, ev).pseudo_aa
            lines.append(f"| {fam} | {pose_name} | {fmt(prec_d)} ({int(pd.sum())}) | {fmt(prec_s, 4)} | {fmt(cov_d)} | "
                         f"{fmt(cov_s)} | {fmt(true_aa)} | {fmt(paa)} |")
        print(f"  trust: {fam} done", flush=True)
    return lines


def half_log_check(path: Path, settings: EvidenceParams) -> list[str]:
    """Rows of the half-log cross-check (module docstring) for one log."""
    log = read_log(path)
    poses = icp_poses(log)
    even, odd = every_other(log, 0), every_other(log, 1)
    ev = cross_labels(even, poses[0::2], odd, poses[1::2], settings)
    res = classify_log(even, Params())
    judged = ev.near & (ev.labels >= 0)
    pd = ev.labels == 1
    rows = []
    for name, lab in (("map labels (defaults)", res.map_labels), ("window labels (defaults)", res.labels)):
        one = (lab == 1) & judged
        precision = float(pd[one].mean()) if one.any() else float("nan")
        recall = float((lab[pd & judged] == 1).mean()) if (pd & judged).any() else float("nan")
        share = float((lab == 1).sum() / max(int(even.valid.sum()), 1))
        rows.append(f"| {path.name} | {name} | {share:.2%} | {fmt(precision)} | {fmt(recall)} | "
                    f"{int((pd & judged).sum())} / {int(judged.sum())} |")
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("logs", nargs="*", type=Path, help="logs to examine (default: every .log in the data directory)")
    ap.add_argument("--no-trust", action="store_true", help="skip the check of the pseudo-labels on simulated scenes")
    args = ap.parse_args(argv)
    logs = args.logs or sorted(DATA.glob("*.log"))
    t0 = time.perf_counter()
    settings = EvidenceParams()
    lines = [f"Pseudo-labels: endpoints within {settings.near_m:g} m; cells of {settings.cell_m:g} m; other scans "
             f"{settings.min_gap_s:g}-{settings.max_gap_s:g} s (stamp units) away; poses from ICP over every return.", "",
             "| log | configuration | dynamic share | pseudo-AA | pseudo SA / DA | confirmed (near dynamic that is "
             "pseudo-dynamic) | turn bias | turn bias of the errors | turn bias of the catches | isolated dynamic | "
             "at a depth jump: dynamic / static | median range dynamic / static [m] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for path in logs:
        log = read_log(path)
        poses = icp_poses(log)
        ev = pseudo_labels(log, poses, settings)
        n_pd, n_near = int((ev.labels == 1).sum()), int(ev.near.sum())
        we = window_evidence(log, Params())
        moved = we.player & (we.evidence > Params().init_threshold)
        for cname, params in configurations():
            labels = classify_log(log, params).labels
            s = evidence_scores(log, labels, ev, moved)
            lines.append(f"| {path.name} | {cname} | {s.dynamic_share:.2%} | {fmt(s.pseudo_aa)} | {fmt(s.pseudo_sa)} / "
                         f"{fmt(s.pseudo_da)} | {fmt(s.dynamic_confirmed)} ({s.n_dynamic_near} beams) | "
                         f"{fmt(s.turn_bias, 2)} | {fmt(s.turn_bias_static, 2)} | {fmt(s.turn_bias_recall, 2)} | "
                         f"{fmt(s.isolated_share, 2)} | {fmt(s.jump_share, 2)} / {fmt(s.jump_share_static, 2)} | "
                         f"{fmt(s.median_range_dynamic_m, 1)} / "
                         f"{fmt(s.median_range_static_m, 1)} |")
            if cname == "defaults":
                stretches = busiest(labels, ev.near)
                picture(path.stem, log, poses, labels, ev, stretches, FIGURES / f"real_{path.stem}.png")
        s = evidence_scores(log, labels, ev, moved)
        lines.append(f"| {path.name} | (pseudo-labels) | {n_pd} pseudo-dynamic, {int((ev.labels == 0).sum())} "
                     f"pseudo-static of {n_near} near beams; the log's own turn bias (pseudo-dynamic) "
                     f"{fmt(s.turn_bias_log, 2)}; pseudo-dynamic that moved within their window "
                     f"{fmt(s.moving_share)} | | | | | | | | | |")
        print(f"{path.name}: done ({time.perf_counter() - t0:.0f} s)", flush=True)
    lines += ["", "Map labels of the even scans against what the odd scans alone see (half-log cross-check):", "",
              "| log | labelling of the even scans | share labelled 1 | precision (seen through by the odd half) | "
              "recall (of the odd half's pseudo-dynamic) | pseudo-dynamic / judged near beams |", "|---|---|---|---|---|---|"]
    for path in logs:
        lines += half_log_check(path, settings)
        print(f"{path.name}: half-log check done ({time.perf_counter() - t0:.0f} s)", flush=True)
    if not args.no_trust:
        movers = [f for f in SCENES if not f.endswith("_static") and f != "corridor"]
        lines += ["", "How far the pseudo-labels can be trusted (simulated scenes, truth known):", ""]
        lines += trust_check(movers, 11)
    lines += ["", f"Total {time.perf_counter() - t0:.0f} s."]
    text = "\n".join(lines)
    print(text)
    if not args.logs:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text("# real_logs\n\n`PYTHONPATH=. python experiments/real_logs.py`\n\n" + text + "\n\n" + provenance() + "\n")


if __name__ == "__main__":
    main()

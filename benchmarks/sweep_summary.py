"""The summary tables of docs/sweeps.md, from the sweeps' results.parquet files.

Usage::

    .venv/bin/python benchmarks/sweep_summary.py NOISE_DIR [PROCESS_NOISE_DIR [PLACEMENT_DIR]]

where each DIR is the ``--out`` of ``uavcine sweep examples/sweep-noise.yaml`` (and of
``examples/sweep-process-noise.yaml``, ``examples/sweep-placement.yaml``). Prints Markdown:
the mean-cell AUC / AP table, the pooled AUC per noise sigma, the F-measures per shot, the
per-sigma F, the calibration, and (if given) the process-noise and placement tables. The
numbers come from :func:`uavcine.report.sweep.summarize` (pooled histograms, macro-averaged
precision and recall as in the paper's Mean row) and the per-cell rows.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavcine.experiments.metrics import roc_auc_from_counts
from uavcine.report.sweep import load_rows, pooled, summarize


def _f(v: float | None, d: int = 3) -> str:
    return "n/a" if v is None else f"{v:.{d}f}"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _rmse(rows: Sequence[Mapping[str, Any]]) -> float:
    return float(np.sqrt(np.mean([r["pred_rmse_m"] ** 2 for r in rows])))


def _fp(b: Mapping[str, Any], rule: str) -> str:
    s = b[rule]
    return f"{_f(s['f1'])} ({_f(s['precision'])} / {_f(s['recall'])})"


def noise(out: Path) -> None:
    res = out / "results.parquet"
    rows = load_rows(res)
    s = summarize(rows)
    est, shots, sigmas = s["estimators"], s["shots"], s["noise_sigma"]
    print(f"## {res}: {len(rows)} cells, SHA-256 {_sha(res)}\n")

    print("### ROC AUC and AP, mean over the cells\n")
    head = ["estimator"]
    for sh in shots:
        head += [f"{sh} AUC P / f/fmax", f"{sh} AP P"]
    head += ["all AUC P", "RMSE of p* [m]"]
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for e in est:
        cells = [e]
        for sh in shots:
            b = s["by_shot"][e][sh]
            cells += [
                f"{_f(b['mean_cell_auc_prob'])} / {_f(b['mean_cell_auc_ratio'])}",
                _f(b["mean_cell_ap_prob"]),
            ]
        o = s["overall"][e]
        cells += [_f(o["mean_cell_auc_prob"]), _f(o["pred_rmse_m"])]
        print("| " + " | ".join(cells) + " |")

    print("\n### Pooled ROC AUC of P(failure) per noise sigma\n")
    print("| sigma [m] | shot | failure rate | " + " | ".join(est) + " |")
    print("|---|---|---|" + "---|" * len(est))
    no_fail = []
    for sig in sigmas:
        for sh in shots:
            blocks = [s["by_sigma_shot"][e][f"{sig:g}"][sh] for e in est]
            rate = blocks[0]["failure_rate"]
            if not rate:
                no_fail.append(f"{sh} {sig:g}")
                continue
            aucs = " | ".join(_f(b["auc_prob"]) for b in blocks)
            print(f"| {sig:g} | {sh} | {rate:.4f} | {aucs} |")
    print(f"\n(no failure at all: {', '.join(no_fail) or 'none'})")

    print("\n### F-measure (precision / recall) per shot, macro over the cells\n")
    print("| estimator, rule | " + " | ".join(shots) + " | all |")
    print("|---|" + "---|" * (len(shots) + 1))
    for e in est:
        for rule, name in (("eq1", "Eq (1)"), ("prob", "P > 0.5")):
            cells = [_fp(s["by_shot"][e][sh], rule) for sh in shots]
            cells.append(_fp(s["overall"][e], rule))
            print(f"| {e}, {name} | " + " | ".join(cells) + " |")

    print("\n### Per sigma: F of P > 0.5 / F of Eq (1)\n")
    print("| sigma | shot | failure rate | " + " | ".join(est) + " |")
    print("|---|---|---|" + "---|" * len(est))
    for sig in sigmas:
        for sh in shots:
            blocks = [s["by_sigma_shot"][e][f"{sig:g}"][sh] for e in est]
            cells = [f"{_f(b['prob']['f1'])} / {_f(b['eq1']['f1'])}" for b in blocks]
            rate = blocks[0]["failure_rate"]
            print(f"| {sig:g} | {sh} | {rate:.4f} | " + " | ".join(cells) + " |")

    print("\n### Calibration: mean P(failure) over all frames vs the failure rate\n")
    frames = sum(r["frames"] for r in rows if r["estimator"] == est[0])
    fails = sum(r["failures"] for r in rows if r["estimator"] == est[0])
    print(f"observed failure rate: {fails / frames:.3f}")
    for e in est:
        o = s["overall"][e]
        print(f"{e}: mean P {o['mean_p_fail']:.3f}, RMSE {o['pred_rmse_m']:.3f} m")

    print("\n### Ranges over the cells with failures (sigma x shot, pooled over motions)\n")
    for e in est:
        aucs, aps = [], []
        for sig in sigmas:
            for sh in shots:
                b = s["by_sigma_shot"][e][f"{sig:g}"][sh]
                if b["failure_rate"]:
                    aucs.append(b["auc_prob"])
                    aps.append(b["ap_prob"])
        print(
            f"{e}: pooled AUC {min(aucs):.3f}-{max(aucs):.3f}, "
            f"pooled AP {min(aps):.3f}-{max(aps):.3f}"
        )


def process_noise(out: Path) -> None:
    res = out / "results.parquet"
    rows = load_rows(res)
    s = summarize(rows)
    print(f"\n## {res}: {len(rows)} cells, SHA-256 {_sha(res)}\n")
    print("pooled ROC AUC / F of P > 0.5; RMSE of the prediction at sigma 0.3 m\n")
    cols = [(0.1, "CU"), (0.3, "LS"), (0.3, "CU")]
    print(
        "| estimator | kind, q | "
        + " | ".join(f"{sh}, {sig:g} m" for sig, sh in cols)
        + " | RMSE at 0.3 m [m] |"
    )
    print("|---|---|" + "---|" * (len(cols) + 1))
    specs = {r["estimator"]: json.loads(r["estimator_spec"]) for r in rows}
    order = sorted(specs, key=lambda e: (specs[e]["kind"], specs[e]["process_noise"]))
    for e in order:
        spec = f"{specs[e]['kind']} {specs[e]['process_noise']:g}"
        cells = []
        for sig, sh in cols:
            b = s["by_sigma_shot"][e][f"{sig:g}"][sh]
            cells.append(f"{_f(b['auc_prob'])} / {_f(b['prob']['f1'])}")
        rm = _rmse([r for r in rows if r["estimator"] == e and r["noise_sigma"] == 0.3])
        print(f"| {e} | {spec} | " + " | ".join(cells) + f" | {rm:.3f} |")


def placement(out: Path) -> None:
    res = out / "results.parquet"
    rows = load_rows(res)
    print(f"\n## {res}: {len(rows)} cells, SHA-256 {_sha(res)}\n")
    est = summarize(rows)["estimators"]
    print("failure rate [%] pooled over motions (min-max over motions); pooled AUC of P\n")
    print("| sigma | shot | estimator | placement | failure rate % | per motion % | AUC P |")
    print("|---|---|---|---|---|---|---|")
    for sig in sorted({r["noise_sigma"] for r in rows}):
        for sh in ("LS", "CU"):
            for e in est:
                for pl in ("ulm", "estimator"):
                    sel = [
                        r
                        for r in rows
                        if r["noise_sigma"] == sig
                        and r["shot"] == sh
                        and r["estimator"] == e
                        and r["placement"] == pl
                    ]
                    if not sel:
                        continue
                    rate = sum(r["failures"] for r in sel) / sum(r["frames"] for r in sel)
                    per = [100 * r["failures"] / r["frames"] for r in sel]
                    pp, pn = pooled(sel, "prob")
                    auc = roc_auc_from_counts(pp, pn)
                    print(
                        f"| {sig:g} | {sh} | {e} | {pl} | {100 * rate:.1f} | "
                        f"{min(per):.1f}-{max(per):.1f} | {_f(auc)} |"
                    )


def main(argv: Sequence[str]) -> None:
    if not 1 <= len(argv) <= 3:
        sys.exit(__doc__)
    noise(Path(argv[0]))
    if len(argv) > 1:
        process_noise(Path(argv[1]))
    if len(argv) > 2:
        placement(Path(argv[2]))


if __name__ == "__main__":
    main(sys.argv[1:])

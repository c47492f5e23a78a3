"""Does the FNN compensate an uncertain model? The shipped studies ``fnn-ablation-<arm>`` and
their table and figure (issue 21).

Run: ``python benchmarks/fnn_ablation.py`` (125 trials of 10 s per arm, resumable; about 5
minutes per arm on 2 workers, the paper's case in its groove about 20) or ``--summarize`` to
read the finished studies in ``runs/fnn-ablation-<arm>/`` without running anything. Prints,
per arm and law, the median and worst tool-point RMS error [mm] and normal-force RMS error [N]
over the trials that held contact, how many held it (0 s out of contact) and how many stopped,
and the ratio of ``fnn-smc-sampled``'s median tool RMS to its ablation's (the goal: ≤ 0.8 on
every arm, at no worse force RMS); ``--figure PATH`` also draws the tool RMS of every trial (PNG).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np
import pandas as pd

from hybridctl.studies import Execution, load_study, run_study
from hybridctl.studies.results import load_results

ARMS = ("ur5", "panda", "z1", "paper")
LAWS = ("fnn-smc-sampled", "smc-sampled", "hybrid-rc", "parallel-cs", "impedance")


def table(rows: pd.DataFrame) -> tuple[list[list[str]], dict[str, float]]:
    """The lines of one arm's table and the FNN's ratios (tool, force) to its ablation."""
    lines, medians = [], {}
    for law in LAWS:
        trials = rows[rows["controller.name"] == law]
        ok = trials[trials["status"] == "ok"]
        held = ok[ok["out_of_contact"] == 0.0]
        tool, force = 1e3 * held["tool_error_rms"], held["force_error_rms"]
        medians[law] = (float(np.median(tool)), float(np.median(force))) if len(held) else None
        cells = [f"{tool.median():.3f}", f"{tool.max():.3f}", f"{force.median():.4f}",
                 f"{force.max():.4f}"] if len(held) else ["—"] * 4  # fmt: skip
        lines.append([law, *cells, f"{len(held)}/{len(trials)}", str(len(trials) - len(ok))])
    fnn, ablation = medians["fnn-smc-sampled"], medians["smc-sampled"]
    ratios = {"tool": np.nan, "force": np.nan}
    if fnn and ablation:
        ratios = {"tool": fnn[0] / ablation[0], "force": fnn[1] / ablation[1]}
    return lines, ratios


def figure(results: dict[str, pd.DataFrame], path: Path) -> None:
    """Tool-point RMS [mm] of every trial, one panel per arm, one column of points per law."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.8), squeeze=False)
    for axis, (arm, rows) in zip(axes[0], results.items(), strict=True):
        for i, law in enumerate(LAWS):
            ok = rows[(rows["controller.name"] == law) & (rows["status"] == "ok")]
            values = 1e3 * ok["tool_error_rms"].to_numpy()
            held = ok["out_of_contact"].to_numpy() == 0.0
            jitter = i + np.linspace(-0.15, 0.15, len(values)) if len(values) else []
            axis.scatter(np.asarray(jitter)[held], values[held], s=9, color="C0")
            axis.scatter(np.asarray(jitter)[~held], values[~held], s=9, color="C3", marker="x")
            if held.any():
                axis.hlines(np.median(values[held]), i - 0.3, i + 0.3, color="k")
        axis.set_yscale("log")
        axis.set_xticks(range(len(LAWS)), LAWS, rotation=35, ha="right", fontsize=8)
        axis.set_title(f"{arm}: tool RMS, t ≥ 1 s", fontsize=9)
        axis.set_ylabel("tool-point RMS error [mm]")
    fig.suptitle(
        "fnn-ablation: 25 worlds per arm (masses ×U(0.7, 1.3) per link, friction ×0.5–2, "
        "±2 mm surface (the paper's groove: unmoved), realistic sensors); black: median, red ×: "
        "lost contact",
        fontsize=8,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--arms", default=",".join(ARMS), help="which arms' studies")
    parser.add_argument("--out", default="runs", help="folder of the studies' folders")
    parser.add_argument("--workers", type=int, default=2, help="Dask worker processes")
    parser.add_argument("--summarize", action="store_true", help="read, do not run")
    parser.add_argument("--figure", type=Path, help="also draw the trials' tool RMS (PNG)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    results = {}
    for arm in args.arms.split(","):
        folder = Path(args.out) / f"fnn-ablation-{arm}"
        if not args.summarize:
            study = load_study(f"fnn-ablation-{arm}")
            run_study(study, folder, resume=True, execution=Execution(workers=args.workers))
        results[arm] = load_results(folder)
    headings = ["law", "tool RMS median [mm]", "worst [mm]", "force RMS median [N]",
                "worst [N]", "held contact", "stopped"]  # fmt: skip
    for arm, rows in results.items():
        lines, ratios = table(rows)
        print(f"### {arm}\n")
        print("| " + " | ".join(headings) + " |\n|" + "---|" * len(headings))
        print("\n".join("| " + " | ".join(cells) + " |" for cells in lines))
        print(
            f"\nfnn-smc-sampled / smc-sampled, medians: tool {ratios['tool']:.2f}, "
            f"force {ratios['force']:.2f}\n"
        )
    if args.figure:
        figure(results, args.figure)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()

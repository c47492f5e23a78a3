"""A study of the paper's case: its four controllers at two steps, on a 2-worker Dask cluster."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from _common import parser

from hybridctl.studies import Axis, Execution, Study, run_study, summarize
from hybridctl.studies.results import ResultStore


def main() -> None:
    options = parser(__doc__, duration=2.0)
    options.add_argument("--workers", type=int, default=2, help="Dask worker processes (2)")
    args = options.parse_args()  # --no-viewer: a study opens no viewer
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    study = Study(
        "paper-controllers-example",
        "paper",
        axes=(
            Axis("controller.name", values=("fnn-smc", "fnn-smc-bl", "smc", "computed-torque")),
            Axis("simulation.dt", values=(1e-4, 2e-4)),  # s
        ),
        fixed={"simulation.t_end": args.duration},  # s
        description="the paper's law, its boundary-layer variant and the baselines at two steps",
    )
    out = Path(args.out or f"runs/{study.name}")
    outcome = run_study(study, out, execution=Execution(workers=args.workers), resume=True)
    summary = summarize(outcome.out, outcome.table)
    table = outcome.table
    ok = table[table["status"] == "ok"]
    claims = []
    for column, about in ResultStore(out).claims().items():
        verdicts = [bool(v) for v in ok[f"{column}_holds"].dropna()]
        claims.append(
            {
                "name": about["name"],
                "claimed": about["claimed"],
                "holds": all(verdicts) if verdicts else None,
                "held": sum(verdicts),
                "of": len(verdicts),
            }
        )
    metrics = {
        "study": study.name,
        "trials": len(table),
        "statuses": outcome.counts(),
        "steps": int(table["steps"].sum()),
        "claims": claims,
        "report": str(summary.report),
    }
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2), encoding="utf-8")
    columns = ["controller.name", "simulation.dt", "status", "joint_error_max", "force_error_rms"]
    print(table[columns].to_string(index=False))
    print(f"\n{len(table)} trials in {out / 'trials.parquet'}; report {summary.report}")


if __name__ == "__main__":
    main()

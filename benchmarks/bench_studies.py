"""Parallel efficiency of a study on Dask, and the overhead a study adds to each trial.

Run: ``python benchmarks/bench_studies.py [--trials 24] [--t-end 1.0] [--workers 2]``. The
same trials (the paper's case, ``fnn-smc`` and ``smc`` at several steps near dt = 1e-4, t_end
seconds each, claims included) run twice, after every process has run one trial of each law
(so that no figure includes loading the compiled inner loop):

- ``serial``: one process calls :func:`hybridctl.studies.trial.run_trial` on each in turn;
- ``study``: :func:`hybridctl.studies.run_study` on a LocalCluster of ``workers`` processes
  (validation, Dask scheduling and transfer, Parquet parts and the consolidated table included);
- ``process pool``: the same trials on a plain ``ProcessPoolExecutor`` of ``workers``
  processes, the machine's own ceiling for running them in parallel (two vCPUs of a shared host
  rarely give twice the speed of one).

Printed: both wall times; the parallel efficiency T_serial / (workers · T_study) (target
≥ 0.85); the study's overhead per trial, (workers · T_study − Σ trial wall times) / trials, the
time the workers spend on a trial beyond running it (target ≤ 50 ms); and what a trial's own
wall time is made of (building the scenario, simulating, the metrics, the claims table, and all
of it beyond its steps: its wall time − steps × the marginal step cost of ``bench_steps.py``),
and the machine's load average (other processes on the same cores lower the efficiency).
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from hybridctl.studies import Axis, Execution, Study, dask_client, run_study
from hybridctl.studies.runner import plan
from hybridctl.studies.trial import TrialTask, run_trial

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_steps import marginal_step


def benchmark_study(trials: int, t_end: float) -> Study:
    """``trials`` trials of the paper's case: two laws × steps spread over [1e-4, 1.5e-4] s."""
    steps = tuple(float(dt) for dt in np.linspace(1e-4, 1.5e-4, max(1, trials // 2)))
    return Study(
        "bench",
        "paper",
        axes=(
            Axis("controller.name", values=("fnn-smc", "smc")),
            Axis("simulation.dt", values=steps),
        ),
        fixed={"simulation.t_end": t_end},
    )


def warm_up() -> float:
    """Run one short trial of each law (loads the compiled inner loop of this process)."""
    start = time.perf_counter()
    warm = Study(
        "warm",
        "paper",
        axes=(Axis("controller.name", values=("fnn-smc", "smc")),),
        fixed={"simulation.t_end": 0.25},
    )
    for task in plan(warm).tasks:
        run_trial(task)
    return time.perf_counter() - start


def _status(task: TrialTask) -> str:
    return str(run_trial(task).row["status"])


def main() -> None:
    options = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    options.add_argument("--trials", type=int, default=24, help="trials (24)")
    options.add_argument(
        "--t-end", type=float, default=1.0, help="simulated time per trial [s] (1.0)"
    )
    options.add_argument("--workers", type=int, default=2, help="LocalCluster workers (2)")
    args = options.parse_args()

    study = benchmark_study(args.trials, args.t_end)
    tasks = plan(study).tasks
    n = len(tasks)
    print(f"{n} trials of the paper's case, t_end = {args.t_end:g} s, dt ≈ 1e-4 s, claims included")

    load = os.getloadavg()[0]
    warm_up()
    start = time.perf_counter()
    serial_rows = [run_trial(task).row for task in tasks]
    serial = time.perf_counter() - start
    assert all(row["status"] == "ok" for row in serial_rows), "a serial trial failed"

    with dask_client(workers=args.workers) as client:
        client.run(warm_up)
        workers = len(client.scheduler_info()["workers"])
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            outcome = run_study(study, out, execution=Execution(client=client), progress=False)
            parallel = time.perf_counter() - start
    table = outcome.table
    assert len(table) == n and (table["status"] == "ok").all(), "a study trial failed"

    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=context, initializer=warm_up) as pool:
        list(pool.map(_status, tasks[:workers]))  # every process started and warm
        start = time.perf_counter()
        statuses = list(pool.map(_status, tasks))
        pooled = time.perf_counter() - start
    assert statuses == ["ok"] * n, "a pooled trial failed"

    efficiency = serial / (workers * parallel)
    busy = float(table["wall_time_s"].sum())
    overhead = (workers * parallel - busy) / n
    print(f"serial, one process     {serial:8.2f} s   ({serial / n * 1e3:6.1f} ms per trial)")
    print(f"study, {workers} workers       {parallel:8.2f} s")
    print(f"process pool, {workers} procs  {pooled:8.2f} s")
    print(f"parallel efficiency     {efficiency:8.2f}     (target ≥ 0.85)")
    print(
        f"  the machine's ceiling {serial / (workers * pooled):8.2f}     (the plain process "
        f"pool); the study reaches {pooled / parallel:.0%} of it"
    )
    print(f"overhead per trial      {overhead * 1e3:8.1f} ms  (target ≤ 50 ms)")
    print(
        f"load average {load:.2f} before, {os.getloadavg()[0]:.2f} after, on {os.cpu_count()} "
        "cores (other processes share them: efficiency falls when the load exceeds 0)"
    )
    print("a trial's own wall time (median over the study's trials):")
    for column, label in (
        ("build_s", "build the scenario"),
        ("sim_time_s", "simulate"),
        ("metrics_s", "comparison metrics"),
        ("claims_s", "claims table"),
        ("wall_time_s", "in all"),
    ):
        print(f"  {label:<22}{float(table[column].median()) * 1e3:8.1f} ms")
    logging.disable(logging.WARNING)  # the paper's start logs its rank loss on every run
    step_us = marginal_step("paper")
    beyond = table["wall_time_s"] - table["steps"] * step_us * 1e-6
    print(
        f"  beyond its steps      {float(beyond.median()) * 1e3:8.1f} ms  (in all − steps × "
        f"{step_us:.1f} µs, the marginal step of bench_steps.py; target ≤ 200 ms)"
    )


if __name__ == "__main__":
    main()

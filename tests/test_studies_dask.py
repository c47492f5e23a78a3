"""Studies and tuning on a real 2-worker Dask LocalCluster: rows, resume, a killed worker."""

from __future__ import annotations

import os

import optuna
import psutil
import pytest

from hybridctl import SimulationResult
from hybridctl.scenarios import build_scenario, load_spec
from hybridctl.studies import (
    Axis,
    Execution,
    Study,
    dask_client,
    load_results,
    load_tuning,
    run_study,
    run_tuning,
)

# Short trials of the paper's case: 0.25 s of simulated time at dt = 1 ms (0.3 s at 0.1 ms for
# the killed-worker test, long enough for a trial to be in flight when its worker dies).
SHORT = {"simulation.t_end": 0.25}


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=2) as cluster_client:
        yield cluster_client


def _six_trials(name: str) -> Study:
    return Study(
        name,
        "paper",
        axes=(
            Axis("simulation.sensor", values=("ideal", "sampled")),
            Axis("simulation.dt", values=(1e-3, 5e-4, 2.5e-4)),
        ),
        fixed=SHORT,
    )


def test_a_six_trial_study_writes_six_rows_with_their_parameters(client, tmp_path):
    outcome = run_study(
        _six_trials("six"),
        tmp_path,
        execution=Execution(client=client),
        keep_logs=True,
        progress=False,
    )
    table = load_results(tmp_path)
    assert outcome.ran == 6 and len(table) == 6 and table["trial_id"].is_unique
    assert list(zip(table["simulation.sensor"], table["simulation.dt"], strict=True)) == [
        (sensor, dt) for sensor in ("ideal", "sampled") for dt in (1e-3, 5e-4, 2.5e-4)
    ]
    assert (tmp_path / "trials.parquet").is_file()
    ok = table[table["simulation.sensor"] == "ideal"]
    assert list(ok["status"]) == ["ok"] * 3
    assert (ok["steps"] == [251, 501, 1001]).all()
    assert (ok["phi_max"] < 1e-8).all() and (ok["claim_dynamics_residual_holds"]).all()
    assert ok["worker"].str.startswith("tcp://").all()
    # The sampled sensor closes the paper's force loop (A_λ = 10) one sample late: it diverges,
    # and each row says when and why.
    diverged = table[table["simulation.sensor"] == "sampled"]
    assert list(diverged["status"]) == ["diverged"] * 3
    assert diverged["message"].str.contains("sampled sensor").all()
    assert (diverged["diverged_at_s"] < 0.25).all()
    # Full logs only of the runs that finished, readable as results.
    first = ok["trial_id"].iloc[0]
    assert len(SimulationResult.load(tmp_path / "logs" / first)) == 251
    assert not (tmp_path / "logs" / diverged["trial_id"].iloc[0]).exists()


def test_resuming_after_an_interruption_adds_only_the_missing_rows(client, tmp_path):
    study = _six_trials("resume")
    seen = []

    def interrupt_after_two(row):
        seen.append(row["trial_id"])
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(
            study,
            tmp_path,
            execution=Execution(client=client),
            progress=False,
            on_row=interrupt_after_two,
        )
    first = load_results(tmp_path)
    assert sorted(first["trial_id"]) == sorted(seen)
    with pytest.raises(Exception, match="--resume"):
        run_study(study, tmp_path, execution=Execution(client=client), progress=False)
    outcome = run_study(
        study, tmp_path, execution=Execution(client=client), progress=False, resume=True
    )
    assert (outcome.ran, outcome.skipped) == (4, 2)
    table = load_results(tmp_path)
    assert len(table) == 6 and table["trial_id"].is_unique
    assert list(table["position"]) == list(range(6))
    kept = table.set_index("trial_id").loc[first["trial_id"], "wall_time_s"]
    assert list(kept) == list(first["wall_time_s"])  # not run again
    again = run_study(
        study, tmp_path, execution=Execution(client=client), progress=False, resume=True
    )
    assert again.ran == 0 and len(again.table) == 6


def test_a_worker_killed_mid_study_loses_no_trial(client, tmp_path):
    study = Study(
        "killed",
        "paper",
        axes=(
            Axis("controller.name", values=("fnn-smc", "smc")),
            Axis("simulation.dt", values=(1e-4, 1.25e-4, 1.5e-4)),
        ),
        fixed={"simulation.t_end": 0.3},
    )
    pids = client.run(os.getpid)
    killed = []

    def kill_a_busy_worker(row):
        if killed:
            return
        busy = [address for address, keys in client.processing().items() if keys]
        if busy and busy[0] in pids:
            psutil.Process(pids[busy[0]]).kill()
            killed.append(busy[0])

    outcome = run_study(
        study,
        tmp_path,
        execution=Execution(client=client),
        progress=False,
        on_row=kill_a_busy_worker,
    )
    assert killed, "no trial was in flight to kill"
    table = load_results(tmp_path)
    assert len(table) == 6 and table["trial_id"].is_unique and outcome.ran == 6
    assert list(table["status"]) == ["ok"] * 6


def test_a_four_trial_tune_resumes_from_its_sqlite_file(client, tmp_path):
    path = tmp_path / "tune.toml"
    path.write_text(
        """
[study]
name = "tiny-tune"
scenario = "ur5-plane"
samples = 2
[study.set]
"simulation.t_end" = 0.05
"claims.t_from" = 0.02
[study.axes]
"reference.force" = { distribution = "uniform", low = 5.0, high = 15.0 }
[tune]
trials = 4
aggregate = "worst"
[tune.objective]
force_error_rms = 1.0
tool_error_rms = 1000.0
[tune.parameters]
"controller.omega" = { low = 20.0, high = 60.0, log = true }
"controller.gamma" = { low = 100.0, high = 2000.0, log = true }
"""
    )
    tuning = load_tuning(path)
    out = tmp_path / "out"
    first = run_tuning(tuning, out, trials=2, execution=Execution(client=client), progress=False)
    assert (first.complete, first.ran) == (2, 2)
    assert first.storage == f"sqlite:///{(out / 'tune.db').resolve()}"
    before = optuna.load_study(study_name="tiny-tune", storage=first.storage).trials
    second = run_tuning(tuning, out, execution=Execution(client=client), progress=False)
    assert (second.complete, second.ran) == (4, 2)
    after = optuna.load_study(study_name="tiny-tune", storage=second.storage).trials
    assert [t.state.name for t in after] == ["COMPLETE"] * 4
    assert [(t.params, t.value) for t in after[:2]] == [(t.params, t.value) for t in before]
    assert second.best_value == min(t.value for t in after)
    rows = load_results(out)
    assert len(rows) == 8 and sorted(set(rows["tune_trial"])) == [0, 1, 2, 3]
    # The best gains, as a scenario file that `hybridctl run` takes.
    tuned = build_scenario(load_spec(second.best_scenario), t_end=0.01)
    assert tuned.name == "ur5-plane-tuned"
    gains = load_spec(second.best_scenario)["controller"]
    assert gains["omega"] == pytest.approx(second.best_params["controller.omega"])


def test_the_study_command_runs_a_study_file_on_its_own_cluster(tmp_path, capsys):
    import argparse

    from hybridctl.cli.studies import add_commands

    path = tmp_path / "s.toml"
    path.write_text(
        """
[study]
name = "cli"
scenario = "paper"
[study.set]
"simulation.t_end" = 0.25
"simulation.dt" = 1e-3
[study.axes]
"controller.name" = ["fnn-smc", "smc", "computed-torque"]
"""
    )
    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers(dest="command", required=True))
    out = tmp_path / "out"
    argv = ["study", str(path), "--out", str(out), "--workers", "1", "--trials", "2", "-q"]
    args = parser.parse_args(argv)
    assert args.handler(args) == 0
    printed = capsys.readouterr().out.strip()
    assert printed.count("\n") == 0 and printed.startswith("study cli: 2 trials run")
    assert (out / "report.md").is_file() and (out / "figures" / "controller.name.png").is_file()
    assert list(load_results(out)["controller.name"]) == ["fnn-smc", "smc"]


def test_the_local_cluster_s_workers_run_without_dask_s_profiler(client):
    # the profiler walks the trial thread's stack every 10 ms with the GIL held: 40 % slower
    def profiler_enabled() -> bool:
        import dask

        return bool(dask.config.get("distributed.worker.profile.enabled"))

    assert set(client.run(profiler_enabled).values()) == {False}
    client.restart()  # as the nanny restarts a worker that died
    assert set(client.run(profiler_enabled).values()) == {False}

"""Studies without a cluster: key paths, validation, sampling, metrics, TOML, summary, commands."""

from __future__ import annotations

import argparse
import math
import re

import numpy as np
import pandas as pd
import pytest
import tomllib

from hybridctl.cli.commands import main
from hybridctl.cli.studies import add_commands
from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec
from hybridctl.studies import (
    Axis,
    AxisError,
    Study,
    StudyError,
    load_results,
    load_study,
    log_uniform,
    normal,
    summarize,
    uniform,
    validate,
)
from hybridctl.studies.keys import BaseScenario, get_value, parse_path, set_value
from hybridctl.studies.metrics import METRICS, claim_column, torque_power_above
from hybridctl.studies.results import ResultStore
from hybridctl.studies.runner import plan
from hybridctl.studies.sampling import expand
from hybridctl.studies.spec import SHIPPED_STUDIES
from hybridctl.studies.trial import run_trial
from hybridctl.studies.tuning import load_tuning, validate_tuning
from hybridctl.toml_file import UnwritableToml, toml_text

TINY_UR5 = {"simulation.t_end": 0.05, "claims.t_from": 0.02}


# ----------------------------------------------------------------------------- key paths
def test_key_paths_parse_get_and_set_in_a_copy():
    assert parse_path("controller.k_d[2]") == ("controller", "k_d", 2)
    assert parse_path("constraint.surfaces[0].radius") == ("constraint", "surfaces", 0, "radius")
    spec = {"controller": {"k_d": [1.0, 2.0, 3.0]}}
    set_value(spec, "controller.k_d[1]", 5.0)
    set_value(spec, "world.arm.mass_scale", 1.1)  # missing tables are created
    assert spec == {"controller": {"k_d": [1.0, 5.0, 3.0]}, "world": {"arm": {"mass_scale": 1.1}}}
    assert get_value(spec, "controller.k_d[2]") == 3.0
    with pytest.raises(AxisError, match=r"controller\.k_d\[7\].*3 entries"):
        set_value(spec, "controller.k_d[7]", 1.0)
    with pytest.raises(AxisError, match="not a key"):
        parse_path("controller..k_d")


def test_an_unknown_key_path_is_refused_before_anything_runs_naming_the_path():
    study = Study("bad", "ur5-plane", axes=(Axis("controller.k_dd", values=(1.0, 2.0)),))
    with pytest.raises(AxisError, match=r"^controller\.k_dd: .*unknown key 'k_dd'") as caught:
        validate(study)
    assert caught.value.path == "controller.k_dd"
    assert "\n" not in str(caught.value)


def test_a_value_of_the_wrong_type_is_refused_naming_the_path(ur5_fnn_smc_file):
    study = Study("bad", "ur5-plane", axes=(Axis("controller.omega", values=("fast",)),))
    with pytest.raises(AxisError, match=r"^controller\.omega = 'fast': expected a finite number"):
        validate(study)
    paper_law = str(ur5_fnn_smc_file)
    lists = Study("bad", paper_law, axes=(Axis("controller.k_d", values=([1.0, 2.0],)),))
    with pytest.raises(AxisError, match=r"controller\.k_d: expects a list of 6 numbers"):
        validate(lists)


def test_the_paper_takes_its_builders_keys_only():
    base = BaseScenario.resolve("paper")
    assert set(base.paths() or ()) == {
        "controller.name",
        "plant.kind",
        "plant.stiffness",
        "simulation.sensor",
        "simulation.t_end",
        "simulation.dt",
    }
    assert base.value("simulation.dt") == 1e-4
    with pytest.raises(AxisError, match=r"reference\.force: .*built in Python and takes only"):
        validate(Study("bad", "paper", axes=(Axis("reference.force", values=(5.0,)),)))
    with pytest.raises(AxisError, match=r"controller\.name: = 'pid'.*unknown controller"):
        validate(Study("bad", "paper", axes=(Axis("controller.name", values=("pid",)),)))


def test_world_keys_wait_for_a_scenario_with_a_world_table():
    for scenario in ("paper", "ur5-plane"):
        base = BaseScenario.resolve(scenario)
        if base.supports_world:  # the world model has arrived: the keys are the schema's
            continue
        study = Study("w", scenario, axes=(Axis("world.arm.mass_scale", values=(0.9, 1.1)),))
        with pytest.raises(AxisError, match=r"^world\.arm\.mass_scale: .*no \[world\] table"):
            validate(study)


def test_study_settings_are_checked_when_the_study_is_made():
    with pytest.raises(StudyError, match="low < high"):
        Axis("reference.force", distribution=uniform(5.0, 1.0))
    with pytest.raises(StudyError, match="samples = 3 needs an axis with a distribution"):
        Study("s", "paper", axes=(Axis("simulation.dt", values=(1e-4,)),), samples=3)
    with pytest.raises(AxisError, match="both varied"):
        Study(
            "s",
            "paper",
            axes=(Axis("simulation.dt", values=(1e-4,)),),
            fixed={"simulation.dt": 1e-3},
        )
    with pytest.raises(StudyError, match="leaves nothing"):
        validate(Study("s", "paper", fixed={"simulation.t_end": 0.1}))  # paper's window: 0.2 s


def test_a_study_file_reads_dotted_and_nested_keys(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        """
[study]
name = "s"
scenario = "paper"
samples = 2
[study.set]
simulation.t_end = 0.3
[study.axes]
"controller.name" = ["fnn-smc", "smc"]
simulation.dt = { distribution = "log-uniform", low = 1e-4, high = 1e-3, seed = 7 }
"""
    )
    study = load_study(path)
    assert study.fixed == {"simulation.t_end": 0.3}
    assert [a.path for a in study.axes] == ["controller.name", "simulation.dt"]
    assert study.axes[1].distribution == log_uniform(1e-4, 1e-3, seed=7)
    assert study.trial_count() == 4
    path.write_text('[study]\nname = "s"\nscenario = "paper"\nrepeat = 2\n')
    with pytest.raises(StudyError, match="unknown key repeat in \\[study\\]"):
        load_study(path)


def test_every_shipped_study_is_valid_or_waits_for_the_world_model():
    assert {"paper-controllers", "paper-robustness", "ur5-tune"} <= set(SHIPPED_STUDIES)
    for name, path in SHIPPED_STUDIES.items():
        mapping = tomllib.loads(path.read_text())
        try:
            if "tune" in mapping:
                validate_tuning(load_tuning(path))
            else:
                validate(load_study(path))
        except AxisError as error:
            assert error.path.startswith("world."), (name, error)
    robustness = load_study("paper-robustness")
    assert robustness.trial_count() == 200
    assert {a.path for a in robustness.axes} >= {
        "world.arm.mass_scale",
        "world.surface.offset",
        "world.sensors.force.latency",
    }


# ------------------------------------------------------------------------------ sampling
def test_trials_are_reproducible_a_prefix_of_the_list_and_share_their_draws():
    study = Study(
        "s",
        "paper",
        axes=(
            Axis("controller.name", values=("fnn-smc", "smc")),
            Axis("simulation.dt", distribution=uniform(1e-4, 1e-3)),
            Axis("plant.stiffness", distribution=normal(1e6, 1e5, seed=3)),
        ),
        samples=3,
        repeats=2,
    )
    base = BaseScenario.resolve("paper")
    trials = expand(study, base)
    assert len(trials) == study.trial_count() == 12
    assert [t.trial_id for t in expand(study, base)] == [t.trial_id for t in trials]
    assert [t.trial_id for t in expand(study, base, 5)] == [t.trial_id for t in trials[:5]]
    assert len({t.trial_id for t in trials}) == 12
    for sample in range(3):  # each controller meets the same draws (common random numbers)
        draws = {
            (t.params["simulation.dt"], t.params["plant.stiffness"])
            for t in trials
            if t.sample == sample
        }
        assert len(draws) == 1
    dts = [t.params["simulation.dt"] for t in trials]
    assert all(1e-4 <= dt <= 1e-3 for dt in dts)
    assert len({t.seed for t in trials if t.sample == 0}) == 2  # one seed per repeat


# ------------------------------------------------------------------------------- metrics
def test_chattering_is_the_torque_power_above_50_hz():
    dt = 1e-4
    t = np.arange(20_000) * dt
    slow = 3.0 * np.sin(2 * np.pi * 5.0 * t)
    fast = 0.5 * np.sin(2 * np.pi * 200.0 * t)
    tau = np.column_stack([slow + fast, slow])
    assert torque_power_above(tau, dt) == pytest.approx(0.5**2 / 2, rel=1e-6)
    assert torque_power_above(slow, dt) == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(torque_power_above(tau, 0.02))  # the sampling cannot show 50 Hz
    assert claim_column("force error (windowed)") == "claim_force_error_windowed"


def test_a_diverging_trial_is_recorded_with_its_reason():
    study = Study("d", "paper", fixed={"simulation.t_end": 0.3, "simulation.dt": 0.05})
    (task,) = plan(study).tasks
    outcome = run_trial(task)
    assert outcome.row["status"] == "diverged"
    assert "diverged at t =" in outcome.row["message"]
    assert outcome.row["diverged_at_s"] >= 0
    assert all(math.isnan(outcome.row[m]) for m in METRICS)


def test_a_trial_measures_its_metrics_and_claims(ur5_fnn_smc_file):
    study = Study(
        "m",
        str(ur5_fnn_smc_file),
        fixed=TINY_UR5,
        axes=(Axis("controller.k_d", values=(1.5,), scale=True),),
    )
    (task,) = plan(study).tasks
    row = run_trial(task).row
    assert row["status"] == "ok", row["message"]
    assert row["controller.k_d:scale"] == 1.5
    assert all(np.isfinite(row[m]) for m in METRICS if m != "chattering")
    assert row["phi_max"] < 1e-6
    assert row["steps"] == 101
    assert row["claim_finite_holds"] is True
    assert row["wall_time_s"] >= row["sim_time_s"] > 0


# ---------------------------------------------------------------------------------- TOML
def test_toml_text_reads_back_as_the_same_scenario():
    for path in SCENARIO_FILES.values():
        spec = load_spec(path)
        assert tomllib.loads(toml_text(spec, "a header\non two lines")) == spec
    odd = {"a": [1e-6, float("inf")], "b": {"c d": {"e": 'Φ "q"'}}, "f": [{"g": 1}, {"g": 2}]}
    assert tomllib.loads(toml_text(odd)) == odd
    with pytest.raises(UnwritableToml, match=r"^a: None has no TOML form"):
        toml_text({"a": None})


# ------------------------------------------------------------------------ results, summary
def _rows(study: Study) -> list[dict]:
    rng = np.random.default_rng(1)
    rows = []
    for task in plan(study).tasks:
        row = {
            "trial_id": task.trial.trial_id,
            "position": task.trial.position,
            **task.trial.params,
        }
        row |= {
            "controller": task.trial.params["controller.name"],
            "message": "",
            "wall_time_s": 0.1,
        }
        row |= {"status": "ok" if task.trial.position % 5 else "diverged"}
        row |= {m: float(rng.uniform(0.1, 1.0)) for m in METRICS}
        rows.append(row)
    return rows


def test_results_are_appended_as_parts_and_summarised(tmp_path):
    study = Study(
        "sum",
        "paper",
        axes=(
            Axis("controller.name", values=("fnn-smc", "smc")),
            Axis("simulation.dt", distribution=log_uniform(1e-4, 1e-3)),
        ),
        samples=6,
        fixed={"simulation.t_end": 0.3},
    )
    base = BaseScenario.resolve("paper")
    store = ResultStore(tmp_path)
    store.open(study, base, resume=False, t_from=0.2)
    rows = _rows(study)
    store.append(rows[:5])
    store.append(rows[5:])
    table = load_results(tmp_path)
    assert list(table["trial_id"]) == [r["trial_id"] for r in rows]
    with pytest.raises(StudyError, match="--resume"):
        ResultStore(tmp_path).open(study, base, resume=False)
    other = Study("sum", "paper", fixed={"simulation.t_end": 0.4})
    with pytest.raises(StudyError, match="other settings"):
        ResultStore(tmp_path).open(other, base, resume=True)
    summary = summarize(tmp_path)
    text = summary.report.read_text()
    assert re.search(r"^\| force_error_rms +\| N +\|", text, re.M) and "## Failed trials" in text
    assert {p.name for p in summary.figures} == {"controller.name.png", "simulation.dt.png"}
    assert all(p.stat().st_size > 10_000 for p in summary.figures)


# ------------------------------------------------------------------------------ commands
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hybridctl")
    add_commands(parser.add_subparsers(dest="command", required=True))
    return parser


def test_the_commands_parse_and_list_the_shipped_studies(capsys):
    parser = _parser()
    args = parser.parse_args(
        [
            "study",
            "f.toml",
            "--trials",
            "3",
            "--out",
            "o",
            "--resume",
            "--scheduler",
            "tcp://h:8786",
        ]
    )
    assert (args.trials, args.out, args.resume, args.scheduler) == (3, "o", True, "tcp://h:8786")
    assert parser.parse_args(["tune", "f.toml", "--storage", "sqlite:///x.db"]).storage
    args = parser.parse_args(["studies"])
    assert args.handler(args) == 0
    listing = capsys.readouterr().out
    assert all(name in listing for name in SHIPPED_STUDIES)


def test_a_bad_study_file_is_one_line_and_a_nonzero_exit(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(
        '[study]\nname = "b"\nscenario = "paper"\n[study.axes]\n"reference.force" = [1.0]\n'
    )
    for command in ("study", "tune"):
        assert main([command, str(path), "--out", str(tmp_path / "out")]) == 2
        error = capsys.readouterr().err
        assert error.count("\n") == 1 and error.startswith("hybridctl: error: ")
    assert "reference.force" in _run_handler(["study", str(path)], capsys)
    assert "no study file" in _run_handler(["study", str(tmp_path / "missing.toml")], capsys)
    assert "no [tune] table" in _run_handler(["tune", "paper-controllers"], capsys)


def _run_handler(argv: list[str], capsys) -> str:
    assert main(argv) == 2
    return capsys.readouterr().err


def test_the_tuned_scenario_is_a_scenario_file(tmp_path, ur5_fnn_smc_file):
    from hybridctl.studies.tuning import _with_controller

    spec = load_spec(ur5_fnn_smc_file)
    assert _with_controller(spec, "smc")["controller"]["k1"] == spec["controller"]["k1"]
    assert _with_controller(spec, "computed-torque")["controller"] == {"name": "computed-torque"}
    build_scenario(tomllib.loads(toml_text(_with_controller(spec, "computed-torque"))), t_end=0.01)


def test_pandas_reads_the_consolidated_table(tmp_path):
    study = Study(
        "c",
        "paper",
        axes=(Axis("controller.name", values=("fnn-smc", "smc")),),
        fixed={"simulation.t_end": 0.3},
    )
    store = ResultStore(tmp_path)
    store.open(study, BaseScenario.resolve("paper"), resume=False)
    store.append([{"trial_id": "a", "position": 1, "status": "ok", "x": [1.0, 2.0]}])
    store.append([{"trial_id": "b", "position": 0, "status": "error", "y": True}])
    path = store.consolidate()
    table = pd.read_parquet(path)
    assert list(table["trial_id"]) == ["b", "a"] and list(table["x"][1]) == [1.0, 2.0]


def test_an_unreachable_scheduler_is_a_one_line_error(tmp_path, monkeypatch):
    from hybridctl.studies import Execution, run_study, runner

    monkeypatch.setattr(runner, "CONNECT_TIMEOUT", 0.5)
    study = Study("u", "paper", fixed={"simulation.t_end": 0.3})
    with pytest.raises(
        StudyError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:9"
    ):
        run_study(
            study, tmp_path, execution=Execution(scheduler="tcp://127.0.0.1:9"), progress=False
        )


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"workers": 0}, r"^the number of workers must be an integer ≥ 1; got 0$"),
        ({"workers": 2.0}, r"^the number of workers must be an integer ≥ 1; got 2\.0$"),
        ({"retries": -1}, r"^retries must be an integer ≥ 0; got -1$"),
        ({"retries": True}, r"^retries must be an integer ≥ 0; got True$"),
    ],
)
def test_an_execution_refuses_counts_that_are_not_whole_numbers(settings, message):
    from hybridctl.studies import Execution

    with pytest.raises(StudyError, match=message):
        Execution(**settings)


def test_a_tuning_checks_its_objective_and_writes_the_best_of_a_python_scenario(tmp_path):
    import optuna

    from hybridctl.studies.tuning import Parameter, Tuning, _write_best

    worlds = Study("pt", "paper", fixed={"simulation.t_end": 0.3})
    space = (Parameter("simulation.dt", 1e-4, 1e-3, log=True),)
    with pytest.raises(StudyError, match="'force_rms' is not a metric"):
        Tuning(worlds, space, {"force_rms": 1.0})
    with pytest.raises(AxisError, match="both tuned and set"):
        Tuning(worlds, (Parameter("simulation.t_end", 0.3, 0.5),), {"force_error_rms": 1.0})
    tuning = Tuning(worlds, space, {"force_error_rms": 1.0, "phi_max": 2.0}, aggregate="worst")
    rows = [{"status": "ok", "force_error_rms": 0.5, "phi_max": 0.1}, {"status": "diverged"}]
    assert tuning.world_value(rows[0]) == pytest.approx(0.7)
    assert tuning.value(rows) == tuning.penalty == 1e3
    study = optuna.create_study(study_name="pt")
    distribution = optuna.distributions.FloatDistribution(1e-4, 1e-3, log=True)
    study.add_trial(
        optuna.trial.create_trial(
            params={"simulation.dt": 2e-4}, distributions={"simulation.dt": distribution}, value=0.7
        )
    )
    store = ResultStore(tmp_path)
    outcome = _write_best(tuning, study, BaseScenario.resolve("paper"), store, "memory", 1, 0)
    assert outcome.best_scenario is None  # the paper is built in Python: no scenario file
    written = tomllib.loads(outcome.best_params_path.read_text())
    assert written["best"]["parameters"] == {"simulation.dt": 2e-4}


def test_an_integer_distribution_draws_each_count_of_its_range():
    from hybridctl.studies import Distribution

    rng = np.random.default_rng(0)
    counts = Distribution("integer", low=0, high=2)
    draws = [counts.sample(rng) for _ in range(300)]
    assert set(draws) == {0, 1, 2} and all(isinstance(d, int) for d in draws)
    with pytest.raises(StudyError, match="integer bounds"):
        Distribution("integer", low=0, high=2.5)


def test_a_local_cluster_starts_after_its_first_trial_is_warmed_up_here(monkeypatch):
    """:func:`hybridctl.studies.runner.connected`: the first trial's scenario takes its two
    steps in this process before a LocalCluster starts (where a cold cache compiles on both
    cores); not for a scheduler elsewhere or a client given, and a warm-up that fails is left
    to the trial."""
    from contextlib import contextmanager

    from hybridctl.scenarios import get_scenario
    from hybridctl.studies import runner

    events: list[str] = []

    @contextmanager
    def cluster(scheduler, workers):  # type: ignore[no-untyped-def]
        events.append("cluster")
        yield "client"

    class Scenario:
        def warm_up(self) -> None:
            events.append("warm-up")

    monkeypatch.setattr(runner, "dask_client", cluster)
    for execution, expected in [
        (runner.Execution(workers=1), ["warm-up", "cluster"]),
        (runner.Execution(scheduler="tcp://elsewhere:8786"), ["cluster"]),
        (runner.Execution(client="given"), []),
    ]:
        events.clear()
        with runner.connected(execution, Scenario):
            pass
        assert events == expected, execution

    def unbuildable() -> None:
        raise ValueError("a trial that does not build")

    events.clear()
    with runner.connected(runner.Execution(workers=1), unbuildable) as client:
        assert client == "client" and events == ["cluster"]

    paper = get_scenario("paper", t_end=0.5)
    steps = []
    monkeypatch.setattr(type(paper), "run", lambda self, **_: steps.append(self.t_end))
    paper.warm_up()
    assert steps == [2 * paper.dt]  # two steps, not the run

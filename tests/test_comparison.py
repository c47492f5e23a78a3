"""`hybridctl compare`: every controller on one case, one table, comparison.json/.md, a figure."""

from __future__ import annotations

import json

import pytest

from hybridctl import registry
from hybridctl.cli.commands import main


@pytest.mark.xdist_group("every-law")
def test_compare_writes_one_row_per_controller(tmp_path, capsys):
    out = tmp_path / "compare"
    assert main(["compare", "paper", "--t-end", "0.3", "--out", str(out)]) == 0
    data = json.loads((out / "comparison.json").read_text())
    assert [row["controller"] for row in data["rows"]] == list(registry.CONTROLLERS)
    for row in data["rows"]:
        assert row["stopped"] is None
        assert row["force_error_rms"] >= 0 and row["step_us"] > 0
    table = (out / "comparison.md").read_text()
    assert table.count("\n") == len(registry.CONTROLLERS) + 2
    assert (out / "comparison_force.png").stat().st_size > 10_000
    printed = capsys.readouterr()
    assert "cost/step" in printed.out
    total = len(registry.CONTROLLERS)
    for index, name in enumerate(registry.CONTROLLERS, 1):  # progress, one line as each starts
        assert f"compare: [{index}/{total}] {name}: preparing" in printed.err
        assert f"compare: [{index}/{total}] {name}: 0.3 s simulated in" in printed.err


def test_compare_on_mujoco_reports_the_runs_that_stop(tmp_path):
    out = tmp_path / "mujoco"
    main(["compare", "ur5-plane", "--plant", "mujoco", "--t-end", "0.2", "--out", str(out),
          "--controllers", "fnn-smc,computed-torque"])  # fmt: skip
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    assert [row["controller"] for row in rows] == ["fnn-smc", "computed-torque"]
    for row in rows:  # either measured, or stopped with the loop's explanation
        assert row["stopped"] is None or "diverged" in row["stopped"]


def test_compare_refuses_an_unknown_controller(tmp_path, capsys):
    code = main(["compare", "paper", "--controllers", "pid", "--out", str(tmp_path)])
    assert code == 2 and "unknown controller pid" in capsys.readouterr().err


def test_a_comparison_that_writes_its_runs_draws_them_all_with_one_set_of_drawers(
    tmp_path, monkeypatch
):
    from hybridctl.results import outputs
    from hybridctl.results.comparison import compare
    from hybridctl.scenarios import get_scenario

    started = []
    original = outputs.FigureDrawers.__init__

    def counted(self, context, count):  # type: ignore[no-untyped-def]
        started.append(count)
        original(self, context, count)

    monkeypatch.setattr(outputs.FigureDrawers, "__init__", counted)
    names = ["fnn-smc", "computed-torque"]
    rows = compare(
        lambda name: get_scenario("paper", t_end=0.02, controller=name),
        names,
        t_from=0.01,
        runs_into=tmp_path,
    )
    assert [row.controller for row in rows] == names
    assert started == [outputs.DRAWERS]  # pyplot loaded once, not once per run
    for name in names:
        assert (tmp_path / name / "fig3_force_tracking.png").stat().st_size > 10_000
    assert (tmp_path / "fnn-smc" / "fig4_learned_torque.png").is_file()

"""One registry of names: every named controller, plant and sensor works in the paper's case, in
a scenario file and on the command line, and `run --compare` runs each controller."""

from __future__ import annotations

import pytest

from hybridctl import InvalidParameterError, ScenarioError, registry
from hybridctl.cli.commands import main
from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec, paper_scenario


@pytest.mark.parametrize("name", list(registry.CONTROLLERS))
def test_every_controller_runs_in_the_paper_case_and_from_a_file(name):
    paper = paper_scenario(controller=name, t_end=0.01)
    assert paper.controller.name == name
    assert paper.run(progress=False).is_finite()
    scenario = build_scenario(load_spec(SCENARIO_FILES["ur5-plane"]), controller=name, t_end=0.01)
    assert scenario.controller.name == name
    assert scenario.run(progress=False).is_finite()


def test_fnn_smc_bl_is_the_paper_law_with_a_boundary_layer():
    gains = paper_scenario(controller="fnn-smc-bl", t_end=0.01).controller.gains
    assert (gains.switching, gains.boundary_layer) == ("boundary-layer", 0.05)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: registry.controller("pid", None, None), "unknown controller 'pid'"),
        (lambda: registry.sensor("laser"), "unknown sensor 'laser'"),
        (lambda: registry.plant("soft", None), "unknown plant 'soft'"),
    ],
)
def test_unknown_names_list_the_known_ones(call, message):
    """An unknown name is refused with the list of known ones."""
    with pytest.raises(InvalidParameterError, match=message):
        call()


def test_a_claims_window_after_the_end_is_refused_before_the_run():
    spec = load_spec(SCENARIO_FILES["ur5-plane"])
    spec["simulation"]["t_end"] = 0.5
    with pytest.raises(ScenarioError, match=r"\[claims\] t_from = 1.0 s must lie in \[0, t_end"):
        build_scenario(spec)


@pytest.mark.xdist_group("every-law")
def test_run_compare_runs_every_controller(tmp_path, capsys):
    code = main(["run", "ur5-plane", "--compare", "--t-end", "0.05", "--out", str(tmp_path)])
    assert code == 0
    table = capsys.readouterr().out
    for name in registry.CONTROLLERS:
        assert name in table
        assert (tmp_path / name / "metrics.json").is_file()

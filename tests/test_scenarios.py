"""Scenario files: every scenarios/*.toml runs (its short version) through the CLI and matches its reference;
the generic master equals scenarios.master.run_coupled; FMUs are rebuilt only when stale; a bad file gives a
ScenarioError that names the file and the key."""

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from fsm_core import BaseState, BeamSpec, CamProfile, discretise, simulate
from scenarios.cli import main
from scenarios.master import run_coupled
from scenarios.runner import ensure_fmu, run, run_network
from scenarios.scenario import ScenarioError, load

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.toml"))
PAPER = next(p for p in SCENARIOS if p.name == "paper_cam_follower.toml")


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    dest = tmp_path_factory.mktemp("dist")
    for model in ("FiniteSegmentBeam", "CamProfile"):
        ensure_fmu(model, dest)
    return dest


def test_the_scenarios_folder_has_the_required_files():
    assert {"paper_cam_follower.toml", "cam_cycloidal.toml"} <= {p.name for p in SCENARIOS}


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_runs_and_matches_its_reference(path, dist, tmp_path):
    assert main(["run", str(path), "--out", str(tmp_path), "--short", "--dist", str(dist)]) == 0
    scenario = load(path)
    folder = tmp_path / scenario.name
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["reference"]["passed"], summary["reference"]
    assert summary["reference"]["not_compared"] == []
    assert summary["steps"] == round(scenario.short_stop_time / scenario.step)
    with (folder / f"{scenario.name}.csv").open() as f:
        header = next(csv.reader(f))
    assert header[0] == "time [s]" and "beam.v_tip [m/s]" in header
    assert len(summary["plots"]) == len(scenario.plots)
    assert all((folder / name).stat().st_size > 0 for name in summary["plots"])
    assert set(summary["peaks"]) == set(scenario.record) and summary["wall_time_s_total"]["total"] > 0
    if path == PAPER:       # the rod at rest under 2 N is struck at 2 m/s: the continuum base force is EA/c * 2 m/s,
        sect = discretise(BeamSpec()).sectional      # and the first rigid segment, struck, overshoots it
        impact = sect.EA / np.sqrt(sect.EA / sect.rhoA) * 2.0
        assert summary["peaks"]["beam.F_base"]["min"] == pytest.approx(2.0)
        assert impact < summary["peaks"]["beam.F_base"]["max"] < 2.0 * impact
        assert summary["peaks"]["cam.v"]["max"] == pytest.approx(2.0)


@pytest.mark.parametrize("ordering", ["jacobi", "gauss-seidel"])
def test_generic_master_equals_run_coupled(dist, ordering):
    scenario = load(PAPER)
    scenario = type(scenario)(**{**scenario.__dict__, "ordering": ordering})
    paths = {"CamProfile": dist / "CamProfile.fmu", "FiniteSegmentBeam": dist / "FiniteSegmentBeam.fmu"}
    rows = run_network(scenario, paths, 5e-5)
    beam = scenario.fmus["beam"].parameters
    cam = scenario.fmus["cam"].parameters
    ref = run_coupled(paths["CamProfile"], paths["FiniteSegmentBeam"], 5e-5, scenario.step, cam, beam, ordering)
    for name in ("time", "cam.s", "cam.v", "beam.x_tip", "beam.v_tip", "beam.a_tip", "beam.F_base"):
        np.testing.assert_array_equal(rows[name], ref[name])


def test_csv_reference_from_an_independent_core_run(dist, tmp_path):
    """A reference file written by fsm_core.simulate with the paper's spec and cam law, spelled out here."""
    law = CamProfile()
    core = simulate(discretise(BeamSpec(n_segments=10, tip_force=2.0)),
                    lambda t: BaseState(float(law.at(t).s), float(law.at(t).v), float(law.at(t).a)), 1e-4, 1e-6,
                    rtol=1e-6, atol=1e-9)
    table = tmp_path / "ref.csv"
    np.savetxt(table, np.column_stack([core["t"], core["v_tip"], core["F_base"]]), delimiter=",",
               header="time [s],beam.v_tip [m/s],beam.F_base [N]", comments="")
    text = PAPER.read_text().replace('kind = "monolithic"', 'file = "ref.csv"\nvariables = ["beam.v_tip", '
                                                              '"beam.F_base"]').replace("2e-4", "1e-4")
    (tmp_path / "s.toml").write_text(text)
    summary = run(tmp_path / "s.toml", tmp_path / "out", short=True, dist=dist, plot=False)
    assert summary["reference"]["kind"] == "file" and summary["reference"]["passed"], summary["reference"]
    assert summary["reference"]["max_error"] < 1e-9


def test_fmus_are_rebuilt_only_when_stale(dist, tmp_path):
    for name in ("CamProfile", "FiniteSegmentBeam"):
        shutil.copy(dist / f"{name}.fmu", tmp_path / f"{name}.fmu")
    before = (tmp_path / "CamProfile.fmu").stat().st_mtime_ns
    assert ensure_fmu("CamProfile", tmp_path).stat().st_mtime_ns == before             # current: kept
    shutil.copy(dist / "CamProfile.fmu", tmp_path / "FiniteSegmentBeam.fmu")           # another FMU's GUID
    rebuilt = ensure_fmu("FiniteSegmentBeam", tmp_path)
    assert rebuilt.read_bytes() == (dist / "FiniteSegmentBeam.fmu").read_bytes()


# ---- validation ----------------------------------------------------------------------------------------------

BAD = {
    "unknown key": (("ordering = ", 'colour = "red"\nordering = '), "scenario.colour", "unknown key"),
    "unknown top-level table": (("[record]", "[solver]\nx = 1\n\n[record]"), "solver", "unknown key"),
    "wrong type": (("stop_time = 1e-3", 'stop_time = "1 ms"'), "scenario.stop_time", "a finite number > 0"),
    "wrong parameter type": (("n_segments = 10", "n_segments = 10.5"), "fmus.beam.parameters.n_segments",
                             "an integer"),
    "string for a number": (("tip_force = 2.0", 'tip_force = "2"'), "fmus.beam.parameters.tip_force", "a number"),
    "unknown parameter": (("tip_force = 2.0", "tip_forse = 2.0"), "fmus.beam.parameters.tip_forse",
                          "a parameter of FiniteSegmentBeam"),
    "unknown FMU": (('fmu = "CamProfile"', 'fmu = "Spring"'), "fmus.cam.fmu", "'FiniteSegmentBeam'"),
    "unknown variable": (('"beam.x_tip"', '"beam.x_tipp"'), "record.variables[2]", "a variable of FiniteSegmentBeam"),
    "unknown instance": (('"beam.x_tip"', '"rod.x_tip"'), "record.variables[2]", "an instance declared"),
    "variable recorded twice": (('"beam.x_tip"', '"beam.x_tip", "beam.x_tip"'), "record.variables[3]", "once"),
    "source not an output": (('from = "cam.s"', 'from = "beam.x_base"'), "connections[0].from", "an output"),
    "target not an input": (('to = "beam.x_base"', 'to = "cam.theta"'), "connections[0].to", "an input"),
    "plot of an unrecorded variable": (('y = ["beam.a_tip"]', 'y = ["beam.w_tip_y"]'), "plots[1].y[0]",
                                       "record.variables"),
    "step not dividing the stop time": (("step = 1e-6", "step = 3e-7"), "scenario.stop_time", "whole number"),
    "bad ordering": (('ordering = "jacobi"', 'ordering = "random"'), "scenario.ordering", "'gauss-seidel'"),
    "monolithic without its wiring": (('from = "cam.a"', 'from = "beam.a_tip"'), "reference.kind",
                                      "connections from the driver to beam's base inputs"),
    "gain on a Boolean": (('to = "beam.a_base"', 'to = "beam.a_base"\ngain = "2"'), "connections[2].gain",
                          "a finite number"),
    "variants of unequal length": (("[record]", '[variants]\n"beam.n_segments" = [5, 10]\n"beam.tip_force" = [1.0]\n'
                                   "[record]"), "variants.beam.tip_force", "a non-empty list of 2 values"),
    "variant of an unknown parameter": (("[record]", '[variants]\n"beam.segments" = [5]\n[record]'),
                                        "variants.beam.segments[0]", "a parameter of FiniteSegmentBeam"),
    "variant value of a wrong type": (("[record]", '[variants]\n"beam.n_segments" = [5.5]\n[record]'),
                                      "variants.beam.n_segments[0]", "an integer"),
    "window ending before it starts": (("[record]", '[[windows]]\nname = "w"\nstart = 2e-4\nstop = 1e-4\n[record]'),
                                       "windows[0].stop", "a time after start"),
    "missing reference file": (('kind = "monolithic"', 'file = "nowhere.csv"'), "reference.file", "an existing CSV"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_validation_error_names_file_and_key(case, tmp_path):
    (old, new), key, expected = BAD[case]
    text = PAPER.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ScenarioError) as err:
        load(path)
    message = str(err.value)
    assert str(path) in message and key in message and expected in message, message


def test_malformed_toml_names_file_and_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text(PAPER.read_text().replace("[record]", "[record"))
    with pytest.raises(ScenarioError, match="not valid TOML") as err:
        load(path)
    assert str(path) in str(err.value) and "line" in str(err.value)
    assert isinstance(err.value, ValueError)


def test_cli_reports_a_bad_file(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(PAPER.read_text().replace("stop_time = 1e-3", "stop_time = -1.0"))
    assert main(["run", str(path), "--out", str(tmp_path)]) == 2
    assert "scenario.stop_time" in capsys.readouterr().out

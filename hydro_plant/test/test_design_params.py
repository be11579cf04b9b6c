"""
`design_params:` (the set the designs use) and a scenario's files as text (`scenario_files`).

Issue 21: a scenario designs from another set than the plant runs on, and a bag carries the
scenario and its parameter files so it can be read anywhere.
"""
from __future__ import annotations

import dataclasses
import shutil

import pytest

from hydro_plant import parameters
from hydro_plant.scenario import SCENARIO_DIR, ScenarioError, parse, resolve
from hydro_plant.scenario_files import collect, rebuild

TACK = {"kind": "tack", "start_deg": 30, "end_deg": -30, "start_time": 0.5, "move_time": 8.0}


def heavier_set(tmp_path, name: str = "heavier") -> str:
    """Write keel_vo70 with a 1.5x inertia as a parameter file beside the scenario; its name."""
    text = (parameters.PARAMS_DIR / "keel_vo70.yaml").read_text()
    text = text.replace("inertia: {value: 1.05e5,", "inertia: {value: 1.575e5,")
    text = text.replace("name: keel_vo70", f"name: {name}")
    (tmp_path / f"{name}.yaml").write_text(text)
    return f"{name}.yaml"


def test_design_params_is_what_the_controllers_know_and_params_what_the_plant_is(tmp_path):
    ref = heavier_set(tmp_path)
    doc = {"params": "keel_vo70", "design_params": ref, "duration": 1.0, "trajectory": TACK,
           "truth": {"payload_factor": 1.3}}
    sc = parse(doc, base_dir=tmp_path)
    nominal = parameters.load("keel_vo70")
    assert sc.nominal.drives[0].inertia == 1.575e5                 # the design set's
    assert sc.nominal_inertias[0] == 1.575e5                       # M0 of eq. 22-24 from it
    # the truth: keel_vo70 with the payload factor, not the design set scaled
    assert sc.truth.drives[0] == parameters.scaled(nominal, payload_factor=1.3)
    assert sc.with_truth(payload_factor=1.0).truth.drives[0] == nominal
    assert sc.plant_nominal.drives[0] == nominal
    # without the key nothing changes: the design is the plant's set
    plain = parse({k: v for k, v in doc.items() if k != "design_params"})
    assert plain.plant is None and plain.nominal.drives[0] == nominal


@pytest.mark.parametrize("design, message", [
    ("crane_knuckle_boom", "design from a set of the same machine"),
    ("no_such_set", "no parameter set named 'no_such_set'"),
    (3, "'design_params' must be a parameter set or arm name or path"),
])
def test_a_design_set_that_cannot_be_used_is_refused_naming_it(design, message):
    doc = {"params": "keel_vo70", "design_params": design, "duration": 1.0, "trajectory": TACK}
    with pytest.raises(ScenarioError if not isinstance(design, str) or "crane" in design
                       else parameters.ParameterError, match=message):
        parse(doc)


@pytest.mark.parametrize("name", ["mismatch", "multi_axis", "offshore"])
def test_a_scenario_rebuilds_from_its_embedded_text_alone(name, tmp_path):
    """The keel, the crane (an arm and its drive sets) and the sea, as the files they are."""
    files = collect(SCENARIO_DIR / f"{name}.yaml")
    assert files["scenario"] == (SCENARIO_DIR / f"{name}.yaml").read_text()
    original = resolve(name)
    rebuilt = rebuild(files, name)
    for field in ("nominal", "truth", "trajectory", "heel", "impacts", "sea", "duration"):
        assert getattr(rebuilt, field) == getattr(original, field), field
    assert rebuilt.source == "embedded"


def test_the_files_of_a_scenario_elsewhere_travel_with_it(tmp_path):
    """design_params beside the scenario: collected, then read with the originals gone."""
    here = tmp_path / "here"
    here.mkdir()
    ref = heavier_set(here, "my_keel")
    (here / "run.yaml").write_text(f"params: keel_vo70\ndesign_params: {ref}\nduration: 1.0\n"
                                   f"trajectory: {TACK}\n".replace("'", ""))
    files = collect(here / "run.yaml")
    assert sorted(files) == ["design_params", "params", "scenario"]
    before = resolve(here / "run.yaml")
    shutil.rmtree(here)
    after = rebuild(files, "run")
    assert after.nominal == before.nominal and after.truth == before.truth
    assert after.nominal.name == "my_keel"
    assert dataclasses.replace(after, source="", name="") == dataclasses.replace(
        before, source="", name="")

"""
Issue 21 end to end: the mismatched keel's recorded runs, identified from the bags, designed from.

Two lockstep runs of `identification.yaml` (payload x1.3, inertia x1.2, friction x3, noise on),
one tack each way, as `hydro launch --record` writes them: written offline by the recorder's
own writer from `hydro sim`'s loop (hydro_testing.offline_bag; that a recording over DDS holds
the same, to the byte, is `test_bags.py::test_a_recorded_suite_run_is_the_offline_bag...`, and
for the crane's three joints `test_crane_suite.py::test_the_crane_bag_holds_every_joint...`).
`hydro identify` reads their measurements only (it never opens `truth`), writes the set, and a
scenario with `design_params:` that set runs on the same keel.
"""
from __future__ import annotations

import json

import pytest

from hydro_testing import hydro
from hydro_testing.offline_bag import write_run_bag

pytestmark = pytest.mark.slow       # 12 s runs written to bags, then identified: 10-40 s each


def recorded(directory, scenario: str):
    """The bag of `hydro launch --scenario SCENARIO --record DIRECTORY` (the whole run)."""
    from hydro_plant.scenario import resolve

    write_run_bag(directory, scenario, resolve(scenario).duration)
    return directory


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("identify")
    return [recorded(root / name, scenario)
            for name, scenario in (("there", "identification"), ("back", "identification_back"))]


def test_identified_from_recorded_bags_within_the_issues_margins(bags, tmp_path):
    from hydro_controller.closed_loop import run
    from hydro_plant.scenario import parse, resolve
    from hydro_common.safe_yaml import load_yaml
    from hydro_plant.scenario import SCENARIO_DIR

    params, report = tmp_path / "identified.yaml", tmp_path / "identified.json"
    res = hydro("identify", *map(str, bags), "--out", str(params), "--json", str(report))
    assert res.returncode == 0, res.stderr
    assert "95 % CI" in res.stdout and "kN*m" in res.stdout
    estimates = json.loads(report.read_text())["joints"]["keel_cant"]["estimates"]
    truth = resolve("identification").truth.drives[0]
    assert estimates["gravity_moment"]["value"] == pytest.approx(truth.gravity_moment, rel=0.05)
    assert estimates["inertia"]["value"] == pytest.approx(truth.inertia, rel=0.10)
    for side in ("positive", "negative"):
        assert estimates[f"coulomb_friction_{side}"]["excited"]
        assert estimates[f"coulomb_friction_{side}"]["value"] == pytest.approx(
            getattr(truth, f"coulomb_friction_{side}"), rel=0.25)
    # the set loads where --params and design_params: load it, and the designs from it win
    doc = load_yaml(SCENARIO_DIR / "identification.yaml", "scenario")
    nominal = resolve("identification")
    designed = parse({**doc, "design_params": str(params)})
    rms = {(which, law): run(sc, law, "nec").metrics["rms_error_rad"]
           for which, sc in (("nominal", nominal), ("identified", designed))
           for law in ("exact_linearization", "nec")}
    assert rms["nominal", "exact_linearization"] > 3.0 * rms["identified", "exact_linearization"]
    assert rms["identified", "nec"] <= rms["nominal", "nec"]
    # the bilinear model of the identified set: --params takes the file
    assert hydro("bilinearize", "--params", str(params), "--identification-duration",
                 "2").returncode == 0


def test_the_crane_identified_per_joint_from_its_bag(tmp_path):
    """`multi_axis`'s recorded run: its masses and each joint's drive, read from the bag."""
    from hydro_plant.scenario import resolve
    from hydro_plant.system import load

    bag, params, report = tmp_path / "crane", tmp_path / "arm.yaml", tmp_path / "arm.json"
    recorded(bag, "multi_axis")
    res = hydro("identify", str(bag), "--out", str(params), "--json", str(report))
    assert res.returncode == 0, res.stderr
    found = json.loads(report.read_text())
    truth = resolve("multi_axis").truth
    assert found["geometry"]["payload_mass"]["value"] == pytest.approx(
        truth.mechanics.geometry.payload_mass, rel=0.05)
    assert sorted(found["joints"]) == ["boom", "jib", "slew"]
    for joint in truth.joints:
        level = found["joints"][joint.name]["estimates"]["coulomb_friction_positive"]
        assert level["value"] == pytest.approx(joint.drive.coulomb_friction_positive, rel=0.25)
    arm = load(params)                                      # an arm file --params loads
    assert arm.mechanics.geometry.payload_mass == pytest.approx(
        found["geometry"]["payload_mass"]["value"], rel=1e-9)

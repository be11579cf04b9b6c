"""Scenario files: the documented keys load; unknown keys and bad values are refused by name."""
import math

import pytest
import yaml

from hydro_plant import scenario as S

BASE = {"params": "keel_vo70", "duration": 8.0, "control_period": 0.001,
        "trajectory": {"kind": "tack", "start_deg": 30, "end_deg": -30, "start_time": 0.5,
                       "move_time": 6.0},
        "truth": {"payload_factor": 1.3, "inertia_factor": 1.0, "friction_factor": 3.0,
                  "stribeck": True,
                  "hydro_damping_factor": 1.0},
        "heel": {"mean_deg": 0.0, "amplitude_deg": 2.0, "period": 8.0},
        "impacts": [{"time": 0.15, "torque": 40000.0, "duration": 0.05}],
        "noise": {"enabled": True, "seed": 1}}


def write(tmp_path, doc):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_the_documented_example_loads_with_its_meaning(tmp_path):
    sc = S.load(write(tmp_path, BASE))
    assert sc.steps == 8000 and sc.control_period == 0.001
    truth, nominal = sc.truth.drives[0], sc.nominal.drives[0]
    assert sc.axes == 1 and sc.joint_names == ["keel_cant"]
    assert truth.keel_mass == pytest.approx(1.3 * nominal.keel_mass)
    assert truth.coulomb_friction_positive == pytest.approx(3 * nominal.coulomb_friction_positive)
    assert sc.heel == (0.0, pytest.approx(math.radians(2.0)), 8.0, 0.0)
    assert sc.impacts == [(0.15, 40000.0, 0.05, S.DEFAULT_IMPACT_RISE)]
    assert sc.observer["design"] == "lqe" and sc.controller["reference"] == "generator"


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(durations=3), "unknown key(s) 'durations'"),
    (lambda d: d["truth"].update(payload=2), "unknown key(s) truth.payload"),
    (lambda d: d["truth"].update(payload_factor=-1),
     "'truth.payload_factor' = -1 is out of range"),
    (lambda d: d.pop("trajectory"), "missing key 'trajectory'"),
    (lambda d: d["impacts"][0].pop("torque"), "impacts[0] needs 'torque'"),
    (lambda d: d["impacts"][0].update(rise=0.04),
     "impacts[0].rise must be at most half the duration"),
    (lambda d: d["noise"].update(enabled="yes"), "'noise.enabled' must be true or false"),
    (lambda d: d.update(observer={"design": "psychic"}),
     "'observer.design' must be one of lqe, bandwidth"),
    (lambda d: d.update(params="keel_vo99"), "no parameter set named 'keel_vo99'"),
    (lambda d: d.update(control_period=0.5), "'control_period' = 0.5 is out of range"),
])
def test_bad_scenarios_are_refused_with_the_key_named(tmp_path, change, message):
    doc = yaml.safe_load(yaml.safe_dump(BASE))
    change(doc)
    with pytest.raises(S.ScenarioError) as err:
        S.load(write(tmp_path, doc))
    assert message in str(err.value)


def test_not_a_mapping_and_not_yaml(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text("- just\n- a list\n")
    with pytest.raises(S.ScenarioError, match="must be a YAML mapping"):
        S.load(p)
    p.write_text("duration: [\n")
    with pytest.raises(S.ScenarioError, match="not valid YAML"):
        S.load(p)


def test_the_uncertainty_section_gives_corners_and_the_lightest_corner_as_m0(tmp_path):
    doc = dict(BASE, uncertainty={"payload_factor": [0.5, 1.6], "inertia_factor": [0.6, 1.5],
                                  "friction_factor": [0.5, 3.0]})
    sc = S.load(write(tmp_path, doc))
    assert sc.uncertainty == {"payload_factor": (0.5, 1.6), "inertia_factor": (0.6, 1.5),
                              "friction_factor": (0.5, 3.0)}
    corners = sc.corners()
    assert len(corners) == 8
    inertias = [system.drives[0].inertia for _, system in corners]
    # the design rule: M0 = nominal_inertia_ratio (default 1.5) x the lightest corner's J
    # (payload 0.5, inertia 0.6), below the nominal J
    lightest = next(system for f, system in corners
                    if f["payload_factor"] == 0.5 and f["inertia_factor"] == 0.6)
    assert lightest.drives[0].inertia == pytest.approx(min(inertias))
    ratio = sc.controller["nominal_inertia_ratio"]
    assert ratio == 1.5
    assert sc.nominal_inertias[0] == pytest.approx(ratio * lightest.drives[0].inertia)
    assert sc.nominal_inertias[0] < sc.nominal.drives[0].inertia
    # no section: M0 is the nominal J, as before
    assert S.load(write(tmp_path, BASE)).nominal_inertias[0] == sc.nominal.drives[0].inertia


@pytest.mark.parametrize("section, message", [
    ({"payload": [1, 2]}, "unknown key(s) uncertainty.payload"),
    ({"payload_factor": 1.2}, "'uncertainty.payload_factor' must be [low, high]"),
    ({"payload_factor": [1.6, 0.5]}, "low must be <= high"),
    ({"friction_factor": [0.5, 99]}, "'uncertainty.friction_factor' = 99 is out of range"),
    ([0.5, 1.6], "'uncertainty' must be a mapping"),
])
def test_a_bad_uncertainty_section_is_refused_by_name(tmp_path, section, message):
    with pytest.raises(S.ScenarioError) as err:
        S.load(write(tmp_path, dict(BASE, uncertainty=section)))
    assert message in str(err.value)


def test_a_law_tuning_applies_to_that_law_only(tmp_path):
    doc = dict(BASE, tuning={"nec": {"controller_bandwidth": 7.5, "disturbance_intensity": 1e10,
                                     "pressure_integral_bandwidth": 1.0}})
    sc = S.load(write(tmp_path, doc))
    nec, other = sc.for_law("nec"), sc.for_law("exact_linearization_integral")
    assert nec.controller["controller_bandwidth"] == 7.5
    assert nec.controller["pressure_integral_bandwidth"] == 1.0
    assert nec.observer["disturbance_intensity"] == 1e10
    assert nec.tuning == {} and nec.for_law("nec") == nec          # applied once
    assert other is sc and other.controller["controller_bandwidth"] == 6.0
    assert sc.observer["disturbance_intensity"] == 1e9


@pytest.mark.parametrize("section, message", [
    ({"nec": {"bandwidth": 3.0}}, "unknown key(s) tuning.nec.bandwidth"),
    ({"nec": {"controller_bandwidth": 900.0}},
     "'tuning.nec.controller_bandwidth' = 900 is out of range"),
    ({"nec": 6.0}, "'tuning' must map law names to mappings"),
])
def test_a_bad_tuning_section_is_refused_by_name(tmp_path, section, message):
    with pytest.raises(S.ScenarioError) as err:
        S.load(write(tmp_path, dict(BASE, tuning=section)))
    assert message in str(err.value)


def test_the_crane_declares_payload_and_friction_only(tmp_path):
    crane = yaml.safe_load((S.SCENARIO_DIR / "multi_axis.yaml").read_text())
    with pytest.raises(S.ScenarioError, match="allowed for this system: payload_factor, "
                                              "friction_factor"):
        S.load(write(tmp_path, dict(crane, uncertainty={"inertia_factor": [0.8, 1.2]})))

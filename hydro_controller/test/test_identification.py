"""
Identification from a closed-loop run's measurements (issue 21), offline: no bag, no truth read.

The runs are the offline closed loop on the mismatched keel of `identification.yaml` (payload x1.3,
inertia x1.2 on top, friction x3 with its Stribeck peak, noise on), seen through `on_step`: what
a recording holds. The identified set must find the truth within the issue's margins (gravity
moment 5 %, inertia 10 %, Coulomb level 25 %), and designs from it must beat designs from the
nominal set on that keel.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from hydro_controller.closed_loop import run
from hydro_plant.identification import joint as ident
from hydro_plant.identification.arm import arm_document, check_arm_document, identify_arm
from hydro_plant.identification.identified_params import parameter_document, parameter_yaml
from hydro_plant.parameters import PARAMS_DIR, parse as parse_params
from hydro_common.safe_yaml import load_yaml
from hydro_plant.scenario import SCENARIO_DIR, parse, resolve
from hydro_plant.system import ARMS_DIR


def record(scenario, law: str = "nec") -> ident.JointRecording:
    """Run the closed loop and keep what its sensors gave (angle ... heel), as a bag would."""
    rows = []

    def on_step(t, measured, heel, volts):
        m = measured[0]
        rows.append((t, m.angle, m.speed, m.pressure_a, m.pressure_b, m.spool, volts[0], heel))
    run(scenario, law, "nec", on_step=on_step)
    return ident.JointRecording(*np.array(rows).T)


@pytest.fixture(scope="module")
def keel():
    return resolve("identification")


@pytest.fixture(scope="module")
def tacks(keel):
    """Record one tack each way under NEC."""
    back = resolve("identification_back")               # the same keel tacking the other way
    assert back.truth == keel.truth and back.trajectory != keel.trajectory
    return [record(keel), record(back)]


@pytest.fixture(scope="module")
def both_ways(keel, tacks):
    """Identify from one tack each way: every friction level excited."""
    return ident.identify_joint(tacks, keel.nominal.drives[0])


def test_the_identified_keel_is_the_truth_within_the_issues_margins(keel, both_ways):
    truth = keel.truth.drives[0]
    e = both_ways.estimates
    assert e["gravity_moment"].value == pytest.approx(truth.gravity_moment, rel=0.05)
    assert e["inertia"].value == pytest.approx(truth.inertia, rel=0.10)
    for side in ("positive", "negative"):
        level = e[f"coulomb_friction_{side}"]
        assert level.excited
        assert level.value == pytest.approx(getattr(truth, f"coulomb_friction_{side}"), rel=0.25)
    # and far from the nominal the controllers were designed with (the run did inform them)
    nominal = keel.nominal.drives[0]
    assert abs(e["gravity_moment"].value / nominal.gravity_moment - 1) > 0.2
    assert abs(e["inertia"].value / nominal.inertia - 1) > 0.3
    assert abs(e["coulomb_friction_negative"].value / nominal.coulomb_friction_negative - 1) > 1.0
    # the chambers: the valve and the oil are the nominal's in this keel; found within 1 % / 10 %
    assert e["valve_flow_coefficient"].value == pytest.approx(
        ident.land_coefficient(truth), rel=0.01)
    assert e["oil_bulk_modulus"].value == pytest.approx(truth.oil_bulk_modulus, rel=0.10)
    assert e["internal_leakage"].value == pytest.approx(truth.internal_leakage, rel=0.5)
    # every interval is a real one, narrower than the value for what was excited
    for name, est in e.items():
        if est.excited:
            assert 0.0 < est.ci95 < abs(est.value), name


def test_a_parameter_the_run_did_not_excite_keeps_the_nominal_value_with_a_warning(keel, tacks):
    """A tack one way never moves the other way: its Coulomb level is not identified."""
    one_way = ident.identify_joint(tacks[0], keel.nominal.drives[0])
    positive = one_way.estimates["coulomb_friction_positive"]
    assert not positive.excited and math.isnan(positive.ci95)
    assert positive.value == keel.nominal.drives[0].coulomb_friction_positive
    assert any("coulomb_friction_positive not excited" in w for w in one_way.warnings)
    # what the tack did excite is still found
    assert one_way.estimates["coulomb_friction_negative"].value == pytest.approx(
        keel.truth.drives[0].coulomb_friction_negative, rel=0.25)


def test_a_hold_is_refused_with_a_clear_message_not_numbers(keel, tacks):
    hold = keel.with_truth()
    hold.trajectory = {"keel_cant": {"kind": "step", "start_deg": 10.0, "end_deg": 10.0}}
    with pytest.raises(ident.ExcitationError) as refused:
        ident.identify_joint(record(hold), keel.nominal.drives[0])
    message = str(refused.value)
    assert "does not excite the keel" in message and "inertia" in message
    assert "not a hold" in message and "rad/s^2" in message
    with pytest.raises(ident.ExcitationError, match="needs at least 2 s"):
        short = tacks[0]
        cut = slice(0, 500)
        ident.identify_joint(ident.JointRecording(*(getattr(short, f)[cut] for f in (
            "time", "angle", "speed", "pressure_a", "pressure_b", "spool", "valve_volts",
            "heel"))), keel.nominal.drives[0])


def test_the_identified_set_is_a_parameter_file_of_the_schema(keel, both_ways, tmp_path):
    nominal = keel.nominal.drives[0]
    doc = parameter_document(nominal, both_ways, "run.bag",
                             load_yaml(PARAMS_DIR / "keel_vo70.yaml", "params"))
    path = tmp_path / "identified.yaml"
    path.write_text(parameter_yaml(doc))
    loaded = parse_params(load_yaml(path, "params"), name="identified")
    assert loaded.gravity_moment == pytest.approx(both_ways.estimates["gravity_moment"].value,
                                                  rel=1e-9)
    assert loaded.inertia == pytest.approx(both_ways.estimates["inertia"].value, rel=1e-9)
    assert loaded.displacement == nominal.displacement          # geometry: the nominal's
    entries = load_yaml(path, "params")["parameters"]
    assert entries["inertia"]["source"].startswith("identified from run.bag, ")
    assert "+/-" in entries["inertia"]["source"] and "excitation:" in entries["inertia"]["source"]
    assert entries["displacement"]["source"].startswith("nominal keel_vo70: ")
    assert entries["hydro_damping"]["source"].startswith("nominal keel_vo70")


@pytest.mark.slow
def test_designs_from_the_identified_set_beat_designs_from_the_nominal_on_that_keel(
        keel, both_ways, tmp_path):
    """Exact linearisation at least 3x better, NEC at least as good (the issue's claim)."""
    doc = parameter_document(keel.nominal.drives[0], both_ways, "two tacks")
    (tmp_path / "identified.yaml").write_text(parameter_yaml(doc))
    scenario = load_yaml(SCENARIO_DIR / "identification.yaml", "scenario")
    designed = parse({**scenario, "design_params": "identified.yaml"}, base_dir=tmp_path)
    assert designed.truth.drives[0] == keel.truth.drives[0]        # the same keel
    rms = {(which, law): run(sc, law, "nec").metrics["rms_error_rad"]
           for which, sc in (("nominal", keel), ("identified", designed))
           for law in ("exact_linearization", "nec")}
    assert rms["nominal", "exact_linearization"] > 3.0 * rms["identified", "exact_linearization"]
    assert rms["identified", "nec"] <= rms["nominal", "nec"]


def test_samples_a_recorder_lost_cut_the_series_instead_of_bending_it(keel, tacks, both_ways):
    """
    A recorder under load loses steps (2.3 % of the commands in a bag of the suite).

    Single steps are filled in, a long gap cuts the series: across it the derivatives would be
    wrong.
    """
    rng = np.random.default_rng(3)
    runs = tacks
    fields = ("time", "angle", "speed", "pressure_a", "pressure_b", "spool", "valve_volts", "heel")
    holed = []
    for rec in runs:
        keep = rng.random(len(rec.time)) > 0.025                  # 2.5 % of the steps lost
        keep[800:1100] = False              # and 0.3 s at once, while the keel accelerates
        holed.append(ident.JointRecording(*(getattr(rec, f)[keep] for f in fields)))
    again = ident.identify_joint(holed, keel.nominal.drives[0])
    for name in ("gravity_moment", "inertia", "coulomb_friction_negative"):
        assert again.estimates[name].value == pytest.approx(both_ways.estimates[name].value,
                                                            rel=0.03), name


@pytest.fixture(scope="module")
def crane():
    """Identify the crane of `multi_axis` (payload x1.5, friction x3) from a run under NEC."""
    scenario = resolve("multi_axis")
    rows = []

    def on_step(t, measured, heel, volts):
        rows.append([(t, m.angle, m.speed, m.pressure_a, m.pressure_b, m.spool, v, heel)
                     for m, v in zip(measured, volts)])
    run(scenario, "nec", "nec", on_step=on_step)
    samples = np.array(rows)                                   # (steps, joints, 8)
    recordings = [ident.JointRecording(*samples[:, j, :].T) for j in range(scenario.axes)]
    return scenario, identify_arm([recordings], scenario.nominal)


@pytest.mark.slow
def test_the_crane_per_joint_its_masses_and_each_drive(crane, tmp_path):
    scenario, arm = crane
    truth = scenario.truth.mechanics.geometry
    assert arm.geometry["payload_mass"].value == pytest.approx(truth.payload_mass, rel=0.05)
    assert arm.geometry["boom_mass"].value == pytest.approx(truth.boom_mass, rel=0.05)
    # the slew column (2 t*m^2 against ~90 t*m^2 of booms) is not informed: kept, warned
    assert not arm.geometry["slew_inertia"].excited
    assert any("slew_inertia not excited" in w for w in arm.warnings)
    for joint, drive in zip(arm.joints, scenario.truth.drives):
        # every joint moves one way only: that way's Coulomb level, within the issue's 25 %
        level = joint.estimates["coulomb_friction_positive"]
        assert level.excited and level.value == pytest.approx(drive.coulomb_friction_positive,
                                                              rel=0.25), joint.joint
        assert not joint.estimates["coulomb_friction_negative"].excited
        assert joint.estimates["valve_flow_coefficient"].value == pytest.approx(
            ident.land_coefficient(drive), rel=0.01)
    # written as an arm file; designs from it on that crane
    doc = arm_document(scenario.nominal, arm, "crane run",
                       load_yaml(ARMS_DIR / "crane_knuckle_boom.yaml", "arm"))
    check_arm_document(doc)
    (tmp_path / "arm.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    designed = parse({**load_yaml(SCENARIO_DIR / "multi_axis.yaml", "scenario"),
                      "design_params": "arm.yaml"}, base_dir=tmp_path)
    assert designed.nominal.mechanics.geometry.payload_mass == pytest.approx(
        truth.payload_mass, rel=0.05)
    rms = {(which, law): run(sc, law, "nec").metrics["rms_position_error_m"]
           for which, sc in (("nominal", scenario), ("identified", designed))
           for law in ("exact_linearization", "nec")}
    assert rms["nominal", "exact_linearization"] > 3.0 * rms["identified", "exact_linearization"]
    assert rms["identified", "nec"] <= rms["nominal", "nec"]

"""Parameter files: the shipped sets load, and every kind of bad input is refused by name."""
import copy

import pytest
import yaml

from hydro_plant import parameters as P


def shipped_document(name="keel_vo70"):
    return yaml.safe_load((P.PARAMS_DIR / f"{name}.yaml").read_text())


@pytest.mark.parametrize("name", ["keel_vo70", "bench_rig"])
def test_shipped_sets_load_with_every_key_sourced(name):
    params = P.load(name)
    doc = shipped_document(name)
    keys = set(doc["parameters"])
    assert keys - set(P.HYDRODYNAMICS) == set(P.SCHEMA)
    # the keel in the sea: all or none (keel_vo70 has them, the bench rig is not in the water)
    in_the_sea = name == "keel_vo70"
    assert (keys & set(P.HYDRODYNAMICS)) == (set(P.HYDRODYNAMICS) if in_the_sea else set())
    assert params.has_hydrodynamics == in_the_sea
    assert all(str(e["source"]).strip() for e in doc["parameters"].values())
    assert params.name == name


def test_default_keel_has_the_scale_of_a_70ft_yacht():
    p = P.load("keel_vo70")
    import math
    gravity_at_40 = p.gravity_moment * math.sin(math.radians(40))
    # DESIGN §1: 150-200 kN m at 40 deg
    assert 150e3 <= gravity_at_40 <= 200e3
    assert 6000 <= p.keel_mass <= 8000 and 3.0 <= p.cg_distance <= 4.0
    # the drive can hold the keel at 40 deg
    assert p.displacement * p.supply_pressure > 1.3 * gravity_at_40


def write(tmp_path, doc):
    path = tmp_path / "set.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d["parameters"].update(bulb_mass={"value": 1.0, "unit": "kg", "source": "x"}),
     "unknown parameter(s) 'bulb_mass'"),
    (lambda d: d["parameters"].pop("inertia"), "missing parameter(s) 'inertia'"),
    (lambda d: d["parameters"]["keel_mass"].update(value=-7000.0),
     "'keel_mass' = -7000 kg is out of range [1, 100000] kg"),
    (lambda d: d["parameters"]["spool_damping_ratio"].update(value=7.0),
     "'spool_damping_ratio' = 7 1 is out of range"),
    (lambda d: d["parameters"]["supply_pressure"].update(unit="bar"),
     "'supply_pressure' has unit 'bar'; expected 'Pa'"),
    (lambda d: d["parameters"]["displacement"].update(source=""),
     "'displacement' has no 'source'"),
    (lambda d: d["parameters"]["gravity"].update(value="lots"),
     "'gravity' must be a number in m/s^2"),
    (lambda d: d["parameters"]["relief_pressure"].update(value=2.0e7),
     "'relief_pressure' must exceed 'supply_pressure'"),
    (lambda d: d["parameters"]["chamber_volume_a"].update(value=0.005),
     "'chamber_volume_a' is too small"),
])
def test_bad_parameter_files_are_refused_naming_the_key(tmp_path, mutate, message):
    doc = copy.deepcopy(shipped_document())
    mutate(doc)
    with pytest.raises(P.ParameterError) as err:
        P.load(write(tmp_path, doc))
    assert message in str(err.value)


def test_invalid_yaml_and_unknown_names_are_clear_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("parameters: {keel_mass: [1, 2\n")
    with pytest.raises(P.ParameterError, match="not valid YAML"):
        P.load(bad)
    with pytest.raises(P.ParameterError,
                       match="no parameter set named 'keel_vo71'; shipped: bench_rig, keel_vo70"):
        P.load("keel_vo71")


def test_mismatch_scaling_changes_what_it_says():
    p = P.load("keel_vo70")
    t = P.scaled(p, payload_factor=1.5, friction_factor=2.0, stribeck=False)
    assert t.keel_mass == pytest.approx(1.5 * p.keel_mass)
    assert t.inertia == pytest.approx(p.inertia + 0.5 * p.keel_mass * p.cg_distance ** 2)
    assert t.coulomb_friction_positive == pytest.approx(2 * p.coulomb_friction_positive)
    assert t.static_friction == pytest.approx(t.coulomb_friction_positive)   # no Stribeck peak
